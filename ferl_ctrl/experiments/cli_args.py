"""The argument parser of the ``ferl`` command and of the experiments' own mains.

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
