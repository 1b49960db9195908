"""Run the numpydoc ``Examples`` of every module as doctests."""

import doctest
import importlib
import pkgutil

import pytest

import ferl_ctrl
import ferl_ctrl.models


def _modules():
    names = []
    for pkg in (ferl_ctrl, ferl_ctrl.models):
        names.append(pkg.__name__)
        for info in pkgutil.walk_packages(pkg.__path__, pkg.__name__ + "."):
            if info.name.startswith("ferl_ctrl.models.") and pkg is ferl_ctrl:
                continue
            names.append(info.name)
    return sorted(set(names))


@pytest.mark.parametrize("name", _modules())
def test_module_doctests(name):
    try:
        module = importlib.import_module(name)
    except ImportError as err:  # optional extras (ray, sb3, onnx) may be absent
        pytest.skip(f"{name}: {err}")
    result = doctest.testmod(module, optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE,
                             verbose=False)
    assert result.failed == 0, f"{result.failed} doctest(s) failed in {name}"


GUIDE_PAGES = ["quickstart.rst"]
"""Guide pages whose ``>>>`` lines run as doctests (their shown output is checked)."""


@pytest.mark.parametrize("page", GUIDE_PAGES)
def test_guide_page_doctests(page):
    import os

    path = os.path.join(os.path.dirname(__file__), "..", "docs", "guide", page)
    result = doctest.testfile(path, module_relative=False, verbose=False,
                              optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE)
    assert result.attempted > 0 and result.failed == 0, (
        f"{result.failed} of {result.attempted} examples failed in docs/guide/{page}")
