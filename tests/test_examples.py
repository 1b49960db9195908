"""The example gallery's conventions (the docs build executes the examples themselves)."""

import ast
import pathlib
import re
import sys

import numpy as np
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


# --- the figures themselves (the examples run here as the docs build runs them) ------------

def _run_example(name, tmp_path, monkeypatch):
    """Run examples/<name> with the Agg backend; return the pyplot figures it left open."""
    import runpy

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    plt.close("all")
    monkeypatch.setenv("FERL_EXAMPLES_OUT", str(tmp_path))
    monkeypatch.setenv("OMP_NUM_THREADS", "1")
    runpy.run_path(str(ROOT / "examples" / name), run_name="__main__")
    figures = [plt.figure(n) for n in plt.get_fignums()]
    yield figures
    plt.close("all")


def _data_lines(ax):
    """The plotted curves of ``ax`` (not the axhline / axvline guides)."""
    return [ln for ln in ax.get_lines()
            if np.size(ln.get_xdata()) > 2 and ln.get_transform() == ax.transData]


@pytest.fixture(scope="module")
def module_tmp(tmp_path_factory):
    return tmp_path_factory.mktemp("examples")


@pytest.fixture(scope="module")
def compare_figures(module_tmp):
    with pytest.MonkeyPatch.context() as mp:
        yield from _run_example("plot_compare_controllers.py", module_tmp, mp)


@pytest.fixture(scope="module")
def loop_figures(module_tmp):
    with pytest.MonkeyPatch.context() as mp:
        yield from _run_example("plot_loop_analysis.py", module_tmp, mp)


@pytest.fixture(scope="module")
def gainsched_figures(module_tmp):
    with pytest.MonkeyPatch.context() as mp:
        yield from _run_example("plot_gainsched_lqr.py", module_tmp, mp)


@pytest.fixture(scope="module")
def failure_map_figures(module_tmp):
    with pytest.MonkeyPatch.context() as mp:
        yield from _run_example("plot_failure_map.py", module_tmp, mp)


def test_compare_controllers_angles_are_unwrapped(compare_figures):
    """No curve of the angle row jumps by 2 pi between samples (np.unwrap along time)."""
    (fig,) = compare_figures
    theta_axes = [ax for ax in fig.axes if ax.get_ylabel().startswith("theta")]
    assert len(theta_axes) == 2
    for ax in theta_axes:
        lines = _data_lines(ax)
        assert len(lines) == 4, [ln.get_label() for ln in lines]
        for ln in lines:
            jumps = np.abs(np.diff(np.asarray(ln.get_ydata(), float)))
            assert jumps.max() < np.pi, (ax.get_title(), ln.get_label(), jumps.max())
    swing = theta_axes[0]
    assert swing.get_lines()[0].get_ydata()[0] == pytest.approx(np.pi)


def test_compare_controllers_torque_is_the_applied_one(compare_figures):
    (fig,) = compare_figures
    torque_axes = [ax for ax in fig.axes if "torque" in ax.get_ylabel()]
    assert len(torque_axes) == 2
    for ax in torque_axes:
        assert "saturated" in ax.get_ylabel()
        for ln in _data_lines(ax):
            assert np.abs(ln.get_ydata()).max() <= 50.0 + 1e-9, ln.get_label()


def test_loop_bode_is_in_db_with_margins(loop_figures):
    bode = next(f for f in loop_figures if "Bode" in f.get_suptitle())
    ax_mag, ax_phase = bode.axes[:2]
    assert "dB" in ax_mag.get_ylabel() and ax_mag.get_yscale() == "linear"
    assert ax_mag.get_xscale() == "log"
    # python-control's margin marks: dotted 0 dB and -180 deg lines, a solid phase margin bar
    assert any(ln.get_linestyle() == ":" and np.allclose(ln.get_ydata(), 0.0)
               for ln in ax_mag.get_lines())
    assert any(ln.get_linestyle() == ":" and np.allclose(ln.get_ydata(), -180.0)
               for ln in ax_phase.get_lines())
    bars = [ln for ln in ax_phase.get_lines() if ln.get_linestyle() == "-"
            and np.size(ln.get_xdata()) == 2 and ln.get_xdata()[0] == ln.get_xdata()[1]]
    assert bars and np.ptp(bars[0].get_ydata()) == pytest.approx(66.7, abs=5.0)
    # the lower gain margin (phase crossover at omega = 0) is marked and in the heading
    gm_bars = [ln for ln in ax_mag.get_lines() if np.size(ln.get_xdata()) == 2
               and ln.get_xdata()[0] == ln.get_xdata()[1] and ln.get_ydata()[0] == 0.0]
    assert gm_bars and gm_bars[0].get_ydata()[1] > 0.0
    title = ax_mag.get_title()
    assert "Gm = -" in title and "dB" in title and "inf" not in title and "Pm = " in title


def test_loop_maps_state_the_grid(loop_figures):
    maps = loop_figures[-1]
    titles = [ax.get_title() for ax in maps.axes if ax.get_title()]
    assert len(titles) == 3 and all("12 x 12 grid" in t for t in titles), titles
    z_plane = maps.axes[0]
    assert z_plane.get_aspect() == 1.0


def test_gainsched_torque_is_saturated_or_labelled(gainsched_figures):
    """A command beyond the plant's 50 N m is drawn only with a label saying so."""
    (fig,) = gainsched_figures
    torque_axes = [ax for ax in fig.axes if "torque" in ax.get_ylabel()]
    assert len(torque_axes) == 3
    labels = []
    for ax in torque_axes:
        for ln in _data_lines(ax):
            labels.append(ln.get_label())
            if np.abs(ln.get_ydata()).max() > 50.0 + 1e-9:
                assert "unsaturated" in ln.get_label(), ln.get_label()
            else:
                assert "applied" in ln.get_label(), ln.get_label()
    # the heavy, long plant: the LQR's -70 N m command is shown, labelled
    assert any("unsaturated" in lab for lab in labels)


def test_failure_map_titles_state_the_grid(failure_map_figures):
    (fig,) = failure_map_figures
    titles = [ax.get_title() for ax in fig.axes if ax.get_title()]
    assert len(titles) == 2
    for title in titles:
        assert "20 x 20 grid" in title and "% failed" in title and "of 400" in title, title


def test_quickstart_failure_rate_is_the_committed_one():
    """The quick start's FERL rate on the 40 x 40 grid is the committed failures-c10 JSON's,
    and it says that the gallery's failure map is on another grid."""
    import json

    rec = json.loads((ROOT / "docs/results/pendulum-c10/failures.json").read_text())
    text = (ROOT / "docs/guide/quickstart.rst").read_text()
    grid, rate = rec["config"]["grid"], 100 * rec["failure_rates"]["ferl"][0]
    assert f"{rate:.2f} %" in text and f"{grid} x {grid} grid" in text
    failure_map = (ROOT / "examples/plot_failure_map.py").read_text()
    n = int(re.search(r"default_space\.grid\((\d+)\)", failure_map).group(1))
    assert f"{n} x {n} grid" in text and f"{n} x {n} grid" in failure_map


def _is_colorbar(ax):
    return ax.get_label() == "<colorbar>" or hasattr(ax, "_colorbar")


def _has_data(ax):
    return bool(_data_lines(ax) or ax.collections or ax.images)


@pytest.mark.slow
@pytest.mark.parametrize("path", PLOTS, ids=lambda p: p.name)
def test_every_gallery_figure_reads(path, tmp_path, monkeypatch):
    """Every figure of the gallery: labelled axes (or sharing a labelled one), angles plotted
    continuous (no jump of pi or more between samples), torques within the plant's 50 N m
    unless labelled unsaturated."""
    for figures in _run_example(path.name, tmp_path, monkeypatch):
        assert figures, f"{path.name} draws no figure"
        for fig in figures:
            for ax in fig.axes:
                if _is_colorbar(ax) or not _has_data(ax) or hasattr(ax, "get_zlabel"):
                    continue
                where = f"{path.name}: axes {ax.get_title()!r}"
                for axis, shared in (("x", ax.get_shared_x_axes()), ("y", ax.get_shared_y_axes())):
                    labels = [getattr(a, f"get_{axis}label")() for a in shared.get_siblings(ax)]
                    assert any(labels), f"{where} has no {axis} label"
                ylabel = ax.get_ylabel()
                if "theta" in ylabel or "θ" in ylabel:
                    for ln in _data_lines(ax):
                        y = np.asarray(ln.get_ydata(), float)
                        assert np.nanmax(np.abs(np.diff(y))) < np.pi, (where, ln.get_label())
                if "torque" in ylabel or ylabel.startswith("u ("):
                    for ln in _data_lines(ax):
                        if "unsaturated" not in ln.get_label():
                            assert np.nanmax(np.abs(ln.get_ydata())) <= 50.0 + 1e-9, \
                                (where, ln.get_label())
