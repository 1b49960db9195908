"""The argument parser of the ``ferl`` command and the options built from config fields.

It sits under both (the command imports the experiments; the experiments build their
parsers from this class), so neither imports the other back.
"""

import argparse
import re

EXIT_USAGE = 2
"""Exit status of a usage error."""


def plain_text(text):
    """Convert reStructuredText to plain text for ``--help``.

    Roles (``:mod:`x```, ``:class:`~a.B```) become their target, ``literals`` and
    `interpreted text` lose their backquotes, and escaped characters their backslash.
    Every ``ferl`` sub-command uses it for the description taken from a docstring.

    Parameters
    ----------
    text : str
        reStructuredText, e.g. a module docstring.

    Returns
    -------
    str
        The same text without the markup, stripped.
    """
    text = re.sub(r":[\w:+-]+:`~?([^`<]*?)(?:\s*<[^`>]*>)?`", r"\1", text)
    text = re.sub(r"``(.+?)``", r"\1", text)
    text = re.sub(r"`([^`]+)`_{0,2}", r"\1", text)
    return re.sub(r"\\(.)", r"\1", text).strip()


class FerlArgumentParser(argparse.ArgumentParser):
    """An argument parser whose usage errors are one line: ``ferl: error: ...``.

    The line ends with a pointer to ``PROG --help``; the exit status is 2.  Every
    ``ferl`` sub-command (``ferl train`` too) should build its parser from this class.
    """

    def error(self, message):
        hint = f" (see '{self.prog} --help')"
        self.exit(EXIT_USAGE, f"ferl: error: {message}{hint}\n")


def field_docs(cls):
    """``{field: doc}`` of a dataclass: the string under each field in its source, on one line.

    Examples
    --------
    >>> from ferl_ctrl.experiments.pretrain import PretrainConfig
    >>> field_docs(PretrainConfig)["q"]
    'Fuzzifier of fuzzy c-means.'
    """
    import ast
    import inspect
    import textwrap

    body = ast.parse(textwrap.dedent(inspect.getsource(cls))).body[0].body
    return {a.target.id: " ".join(b.value.value.split()) for a, b in zip(body, body[1:])
            if isinstance(a, ast.AnnAssign) and isinstance(b, ast.Expr)
            and isinstance(b.value, ast.Constant) and isinstance(b.value.value, str)}


def _shown(value):
    """A default as the command line spells it (seeds ``0,1,2``, an empty tuple ``none``)."""
    if isinstance(value, tuple):
        return ",".join(map(str, value)) or "none"
    return f"{value:g}" if isinstance(value, float) else str(value)


def add_config_options(ap, cls, options):
    """Add one option per field of the dataclass ``cls`` named in ``options``.

    Parameters
    ----------
    ap : argparse.ArgumentParser
    cls : type
        A dataclass whose fields carry a doc string.
    options : dict
        ``{field: (flag, add_argument keywords)}``, in the order of the help.
        The option's ``dest`` is the field and its help the field's doc (plain
        text) with the field's default (a keyword ``note`` is added after it);
        ``type`` defaults to the default's type, a ``False`` default makes a
        switch.  An option not given is
        absent from the parsed namespace (``argparse.SUPPRESS``), so the
        config keeps its own default.

    Returns
    -------
    list of str
        The fields added (the keywords of ``cls`` to read from the namespace).
    """
    from dataclasses import MISSING, fields

    docs = field_docs(cls)
    defaults = {f.name: f.default for f in fields(cls) if f.default is not MISSING}
    for name, (flag, kw) in options.items():
        kw, default = dict(kw), defaults.get(name)
        note = kw.pop("note", "")
        if default is False:
            kw.setdefault("action", "store_true")
        elif "action" not in kw and default is not None:
            kw.setdefault("type", type(default))
        if "choices" not in kw and kw.get("action") != "store_true":
            kw.setdefault("metavar", flag.lstrip("-").upper().replace("-", "_"))
        doc = plain_text(docs[name]).rstrip(".").replace("%", "%%")
        shown = "" if default is None or isinstance(default, bool) else \
            f" (default {_shown(default)})"
        doc = doc if doc[:2].isupper() else doc[:1].lower() + doc[1:]
        ap.add_argument(flag, dest=name, default=argparse.SUPPRESS, **kw, help=doc + shown + note)
    return list(options)
