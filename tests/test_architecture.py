"""The import structure (docs/architecture.py, read from the source): no circle, the
library below the reproduction, the reader agrees with Python's own imports."""

import os
import subprocess
import sys

import pytest

sys.path.insert(0, os.path.join(os.path.dirname(os.path.dirname(__file__)), "docs"))
import architecture  # noqa: E402


@pytest.fixture(scope="module")
def graph():
    return architecture.imports()


def test_no_import_circle(graph):
    assert architecture.circles(graph) == []


def test_the_library_does_not_import_the_reproduction(graph):
    top = ("ferl_ctrl.experiments", "ferl_ctrl.cli")
    bad = {m: sorted(d for d in deps if d.startswith(top))
           for m, deps in graph.items() if not m.startswith(top) and m != "ferl_ctrl"}
    assert {m: d for m, d in bad.items() if d} == {}


def test_floors_order_every_import_outside_circles(graph):
    fl = architecture.floors(graph)
    in_circle = {m for c in architecture.circles(graph) for m in c}
    up = [(m, d) for m, deps in graph.items() for d in deps
          if fl[d] >= fl[m] and not (m in in_circle and d in in_circle)]
    assert up == []
    assert fl["ferl_ctrl.exceptions"] == 0 and fl["ferl_ctrl.cli"] >= fl["ferl_ctrl.ensemble"]


def test_circles_and_floors_on_a_small_graph():
    g = {"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}, "e": set()}
    assert architecture.circles(g) == [["a", "b", "c"]]
    fl = architecture.floors(g)
    assert fl["e"] == 0 and fl["a"] == fl["b"] == fl["c"] == 0 and fl["d"] == 1


def test_the_reader_sees_what_python_imports():
    """Oracle: the modules a fresh interpreter has loaded after importing ferl_ctrl.sim
    are among what the reader says sim reaches (its transitive imports)."""
    graph = architecture.imports()
    reach, todo = set(), ["ferl_ctrl.sim"]
    while todo:
        m = todo.pop()
        for d in graph[m]:
            if d not in reach:
                reach.add(d)
                todo.append(d)
    code = ("import sys, ferl_ctrl.sim; print('\\n'.join(m for m in sys.modules "
            "if m.startswith('ferl_ctrl')))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout.split()
    loaded = {m for m in out if m in graph} - {"ferl_ctrl.sim", "ferl_ctrl"}
    # importing ferl_ctrl.sim runs ferl_ctrl/__init__, which loads the flat API: so check
    # the other direction, sim's own reach is loaded
    assert reach - {"ferl_ctrl"} <= loaded | {"ferl_ctrl"}


def _private_imports(path, package):
    """(line, module, name) of every import in ``path`` of a private ferl_ctrl name: a
    module path with a ``_``-component or an imported name starting with ``_``.
    ``package`` is the dotted package of ``path``, for relative imports."""
    import ast

    out = []
    for node in ast.walk(ast.parse(open(path).read())):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[: len(package.split(".")) - node.level + 1]
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module or ""
            if not mod.startswith("ferl_ctrl"):
                continue
            for a in node.names:
                full = f"{mod}.{a.name}"
                if full.startswith("ferl_ctrl.experiments."):
                    continue            # the reproduction's own modules
                if any(p.startswith("_") and p != "__version__" for p in full.split(".")):
                    out.append((node.lineno, mod, a.name))
        elif isinstance(node, ast.Import):
            for a in node.names:
                if a.name.startswith("ferl_ctrl") and any(
                        p.startswith("_") for p in a.name.split(".")):
                    out.append((node.lineno, a.name, ""))
    return out


def test_the_reproduction_imports_no_private_name():
    root = os.path.join(os.path.dirname(os.path.dirname(__file__)), "ferl_ctrl")
    paths = [(os.path.join(root, "cli.py"), "ferl_ctrl")]
    exp = os.path.join(root, "experiments")
    paths += [(os.path.join(exp, f), "ferl_ctrl.experiments")
              for f in sorted(os.listdir(exp)) if f.endswith(".py")]
    bad = {os.path.basename(p): hits for p, pkg in paths
           if (hits := _private_imports(p, pkg))}
    assert bad == {}


def test_the_private_import_reader_sees_private_names(tmp_path):
    """Oracle for the reader above: a file with known private imports."""
    f = tmp_path / "m.py"
    f.write_text("from .. import _policy_io\nfrom ..rl.train import _make_policy\n"
                 "from ferl_ctrl.safeio import write_file\nfrom .trials import _dump\n"
                 "import ferl_ctrl._threads\nfrom .. import __version__\n")
    got = _private_imports(str(f), "ferl_ctrl.experiments")
    assert [(line, name) for line, _, name in got] == [(1, "_policy_io"), (2, "_make_policy"),
                                                        (5, "")]
