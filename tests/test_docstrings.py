"""Meta-test in python-control's manner: every public callable documents every parameter.

numpydoc sections are parsed here (names before `` : `` at the section's indentation);
a dataclass (or a class whose constructor arguments are its attributes) may list them
under ``Attributes``.  ``**kwargs`` that only exist to refuse unknown keywords with a typed
error need no entry.  Exceptions are exempt.
"""

import dataclasses
import inspect
import re

import pytest

import ferl_ctrl as fc
import ferl_ctrl.rl as rl

SECTIONS = ("Parameters", "Attributes", "Other Parameters")
ENDS = ("Returns", "Yields", "Raises", "Examples", "Notes", "See Also", "Methods",
        "References", "Warnings") + SECTIONS


def _public():
    out = []
    for mod in (fc, rl):
        for name in mod.__all__:
            obj = getattr(mod, name)
            if inspect.isclass(obj) and issubclass(obj, BaseException):
                continue
            if inspect.isfunction(obj) or inspect.isclass(obj):
                out.append(pytest.param(obj, id=f"{mod.__name__}.{name}"))
    return out


def _documented(doc):
    """Names listed in the Parameters/Attributes sections of a numpydoc docstring."""
    names, lines, i = set(), doc.splitlines(), 0
    while i < len(lines):
        head = lines[i].strip()
        under = lines[i + 1].strip() if i + 1 < len(lines) else ""
        if head in SECTIONS and set(under) == {"-"}:
            indent = len(lines[i]) - len(lines[i].lstrip())
            i += 2
            while i < len(lines):
                line = lines[i]
                nxt = lines[i + 1].strip() if i + 1 < len(lines) else ""
                if line.strip() in ENDS and set(nxt) == {"-"}:
                    break
                if line.strip() and len(line) - len(line.lstrip()) == indent:
                    spec = line.split(" : ")[0].strip()
                    names.update(n.strip().lstrip("*") for n in spec.split(","))
                i += 1
            continue
        i += 1
    return names


def _parameters(obj):
    target = obj.__init__ if inspect.isclass(obj) else obj
    try:
        sig = inspect.signature(target)
    except (TypeError, ValueError):
        return []
    return [p for p in sig.parameters.values()
            if p.name not in ("self", "cls") and p.kind not in (p.VAR_POSITIONAL, p.VAR_KEYWORD)]


def _field_docs(cls):
    """Dataclass fields documented by an attribute docstring right after them in the source."""
    try:
        src = inspect.getsource(cls)
    except (OSError, TypeError):
        return set()
    return set(re.findall(r"^\s+(\w+)\s*:[^\n]*\n\s+\"\"\"", src, re.M))


@pytest.mark.parametrize("obj", _public())
def test_every_parameter_is_documented(obj):
    doc = inspect.getdoc(obj) or ""
    assert doc.strip(), f"{obj.__qualname__} has no docstring"
    if inspect.isclass(obj) and obj.__init__ is not object.__init__:
        doc += "\n" + (inspect.getdoc(obj.__init__) or "")
    names = _documented(doc)
    if dataclasses.is_dataclass(obj):
        names |= _field_docs(obj)
    missing = [p.name for p in _parameters(obj) if p.name not in names]
    assert not missing, f"{obj.__qualname__}: parameters {missing} are not documented"


def test_the_parser_reads_numpydoc():
    doc = inspect.getdoc(fc.create_controller_iosystem)
    assert {"ctrl", "plant", "dt", "estimate_labels"} <= _documented(doc)
    assert "Returns" not in _documented(doc)
