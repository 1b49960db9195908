"""The example gallery's conventions (the docs build executes the examples themselves)."""

import ast
import pathlib
import re
import sys

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]
EXAMPLES = sorted((ROOT / "examples").glob("*.py"))
PLOTS = [p for p in EXAMPLES if p.name.startswith("plot_")]


def test_there_are_at_least_ten_gallery_examples():
    assert len(PLOTS) >= 10, [p.name for p in PLOTS]


@pytest.mark.parametrize("path", EXAMPLES, ids=lambda p: p.name)
def test_gallery_header(path):
    """A sphinx-gallery docstring: a title with its underline, then a paragraph."""
    doc = ast.get_docstring(ast.parse(path.read_text()), clean=False)
    assert doc is not None, f"{path.name} has no module docstring"
    lines = doc.strip("\n").splitlines()
    assert len(lines) >= 4, f"{path.name}: title, underline and a paragraph expected"
    assert re.fullmatch(r"=+", lines[1]) and len(lines[1]) >= len(lines[0]), \
        f"{path.name}: the title must be underlined with '=' at least as long as it"
    assert lines[2] == "" and lines[3].strip(), f"{path.name}: a paragraph must follow"


@pytest.mark.parametrize("path", PLOTS, ids=lambda p: p.name)
def test_plot_examples_have_prose_cells(path):
    assert "\n# %%\n" in path.read_text(), f"{path.name} has no '# %%' cell"


@pytest.mark.parametrize("path", EXAMPLES, ids=lambda p: p.name)
def test_one_output_folder(path):
    """Files are written under $FERL_EXAMPLES_OUT only (no other variable, no argv)."""
    text = path.read_text()
    assert "FERL_FIGURE_DIR" not in text and "sys.argv" not in text
    if re.search(r"\.savefig\(|\.save\(", text):
        assert 'os.environ.get("FERL_EXAMPLES_OUT", "out/examples")' in text, path.name


def test_old_variable_is_gone_from_the_docs():
    hits = [p for p in (ROOT / "docs").rglob("*.rst") if "_build" not in p.parts
            and "auto_examples" not in p.parts and "FERL_FIGURE_DIR" in p.read_text()]
    assert not hits, hits


def test_reading_order_names_existing_examples():
    sys.path.insert(0, str(ROOT / "docs"))
    try:
        import gallery_order
    finally:
        sys.path.remove(str(ROOT / "docs"))
    names = {p.name for p in EXAMPLES}
    assert set(gallery_order.ORDER) <= names, set(gallery_order.ORDER) - names
    key = gallery_order.ReadingOrder("examples")
    assert sorted(names, key=key)[: len(gallery_order.ORDER)] == gallery_order.ORDER
