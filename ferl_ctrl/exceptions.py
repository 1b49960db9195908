"""Typed errors raised by ferl_ctrl.

Every check on user input raises one of these, with a message that shows the
offending value and what is accepted.  They derive from the built-in exception a
caller would expect (``TypeError`` for a wrong kind of argument, ``ValueError``
for a wrong value or shape, ``ImportError`` for a missing optional package), so
``except ValueError`` keeps working.

Examples
--------
>>> import ferl_ctrl as fc
>>> try:
...     fc.ParameterSpace(l=(8.0, 6.0))
... except fc.FerlValueError as err:
...     print(type(err).__name__)
FerlValueError
"""

__all__ = [
    "FerlError",
    "FerlArgument",
    "FerlDimension",
    "FerlValueError",
    "FerlMissingDependency",
]


class FerlError(Exception):
    """Base class of every error raised by ferl_ctrl."""


class FerlArgument(FerlError, TypeError):
    """A wrong kind of argument, or an unknown keyword."""


class FerlDimension(FerlError, ValueError):
    """An array of the wrong shape, or mismatched names or sizes."""


class FerlValueError(FerlError, ValueError):
    """A value out of its accepted range (NaN, non-positive mass, ...)."""


class FerlMissingDependency(FerlError, ImportError):
    """An optional package is missing; the message names the extra to install."""


def require(module, extra):
    """Import an optional module or raise :class:`FerlMissingDependency`.

    Parameters
    ----------
    module : str
        Importable module name, e.g. ``"ray"``.
    extra : str
        The ``pip install "ferl_ctrl[extra]"`` extra that provides it.

    Returns
    -------
    module
        The imported module.
    """
    import importlib

    try:
        return importlib.import_module(module)
    except ImportError as err:  # pragma: no cover - depends on the environment
        raise FerlMissingDependency(
            f"{module!r} is required for this feature; install it with "
            f'pip install "ferl_ctrl[{extra}]"'
        ) from err
