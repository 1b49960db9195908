"""The "Your own plant" guide page (docs/guide/own_plant.rst): its ``>>>`` lines run as a
doctest with their shown output, as tests/test_doctests.py runs the quick start."""

import doctest
import pathlib

PAGE = pathlib.Path(__file__).resolve().parents[1] / "docs" / "guide" / "own_plant.rst"


def test_own_plant_page_doctests():
    result = doctest.testfile(str(PAGE), module_relative=False, verbose=False,
                              optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE)
    assert result.attempted > 0 and result.failed == 0, (
        f"{result.failed} of {result.attempted} examples failed in docs/guide/own_plant.rst")
