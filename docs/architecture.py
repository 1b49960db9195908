"""The import structure of ferl_ctrl: modules, who imports whom, the floors and any circle.

Read from the source with :mod:`ast` (every ``import`` and ``from ... import``, also those
inside functions, which are imports all the same), so it needs nothing installed beyond
the standard library and, for the picture, matplotlib.  ``models/`` is installed as
``ferl_ctrl.models`` and read as such.

A module's *floor* is one more than the highest floor it imports (the bottom floor, 0,
imports no ferl_ctrl module); a *circle* is a set of modules that import each other
(a strongly connected component of more than one module), which has no floor order.

Usage::

    python docs/architecture.py              # prints floors and circles
    python docs/architecture.py --png docs/_static/architecture.png
"""

import argparse
import ast
import os
import sys
from collections import defaultdict

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
PACKAGES = {"ferl_ctrl": os.path.join(ROOT, "ferl_ctrl"),
            "ferl_ctrl.models": os.path.join(ROOT, "models")}


def modules():
    """{dotted module name: file path} of the package (``__init__`` files as packages)."""
    out = {}
    for prefix, folder in PACKAGES.items():
        for root, dirs, files in os.walk(folder):
            dirs[:] = sorted(d for d in dirs if not d.startswith((".", "__pycache__"))
                             and not (prefix == "ferl_ctrl" and root == folder and
                                      d == "models"))
            for f in sorted(files):
                if not f.endswith(".py"):
                    continue
                rel = os.path.relpath(os.path.join(root, f), folder)[:-3].split(os.sep)
                if rel[-1] == "__init__":
                    rel = rel[:-1]
                out[".".join([prefix] + rel)] = os.path.join(root, f)
    return out


def _resolve(name, level, current, is_package, known):
    """The ferl_ctrl module an import names (None: outside the package)."""
    if level:
        base = current.split(".") if is_package else current.split(".")[:-1]
        base = base[:len(base) - (level - 1)]
        name = ".".join(base + ([name] if name else []))
    while name and name not in known:
        name = name.rpartition(".")[0]
    return name or None


def imports():
    """{module: set of the package's modules it imports} (itself excluded)."""
    mods = modules()
    graph = {}
    for mod, path in mods.items():
        with open(path, encoding="utf-8") as fh:
            tree = ast.parse(fh.read(), path)
        is_pkg = path.endswith("__init__.py")
        deps = set()
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                for a in node.names:
                    deps.add(_resolve(a.name, 0, mod, is_pkg, mods))
            elif isinstance(node, ast.ImportFrom):
                target = _resolve(node.module or "", node.level, mod, is_pkg, mods)
                for a in node.names:            # `from . import x` may name a submodule
                    sub = f"{target}.{a.name}" if target else None
                    deps.add(sub if sub in mods else target)
        deps.discard(None)
        deps.discard(mod)
        # importing a package runs its __init__; a module inside the package it imports
        # from (``from . import x`` in ferl_ctrl/rl/y.py) is not an arrow to the package
        graph[mod] = {d for d in deps if not mod.startswith(d + ".")}
    return graph


def circles(graph):
    """Strongly connected components with more than one module (Tarjan), sorted."""
    index, low, stack, on, out = {}, {}, [], set(), []
    counter = [0]
    sys.setrecursionlimit(10000)

    def visit(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in sorted(graph[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return sorted(out)


def floors(graph):
    """{module: floor}; the modules of a circle share one floor."""
    comp_of = {}
    for i, c in enumerate(circles(graph)):
        for m in c:
            comp_of[m] = ("circle", i)
    node = {m: comp_of.get(m, m) for m in graph}
    members = defaultdict(list)
    for m, n in node.items():
        members[n].append(m)
    deps = {n: {node[d] for m in ms for d in graph[m]} - {n} for n, ms in members.items()}
    floor = {}

    def height(n):
        if n not in floor:
            floor[n] = 0                       # the condensation is a DAG: no recursion loop
            floor[n] = 1 + max((height(d) for d in deps[n]), default=-1)
        return floor[n]

    return {m: height(node[m]) for m in graph}


def lines(path):
    with open(path, encoding="utf-8") as fh:
        return sum(1 for _ in fh)


def draw(graph, png):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fl = floors(graph)
    mods = modules()
    by_floor = defaultdict(list)
    for m in sorted(graph):
        by_floor[fl[m]].append(m)
    width = max(len(v) for v in by_floor.values())
    fig, ax = plt.subplots(figsize=(min(4 + 1.9 * width, 30), 1.1 * (max(by_floor) + 2)))
    pos = {}
    for f, ms in by_floor.items():
        for i, m in enumerate(ms):
            pos[m] = (i - (len(ms) - 1) / 2, f)
    in_circle = {m for c in circles(graph) for m in c}
    for m, ds in graph.items():
        for d in ds:
            (x0, y0), (x1, y1) = pos[m], pos[d]
            back = y1 >= y0
            ax.annotate("", xy=(x1, y1 + 0.18), xytext=(x0, y0 - 0.18),
                        arrowprops=dict(arrowstyle="-|>", lw=0.5 if not back else 1.2,
                                        color="C3" if back else "0.75", alpha=0.8))
    for m, (x, y) in pos.items():
        short = m.replace("ferl_ctrl.", "")
        ax.text(x, y, f"{short}\n{lines(mods[m])}", ha="center", va="center", fontsize=7,
                bbox=dict(boxstyle="round", fc="#fde0dd" if m in in_circle else "#e8f0fe",
                          ec="C3" if m in in_circle else "0.5", lw=0.6))
    ax.set_yticks(range(max(by_floor) + 1))
    ax.set_ylabel("floor (0: imports no ferl_ctrl module)")
    ax.set_xticks([])
    ax.set_xlim(-width / 2 - 0.5, width / 2 + 0.5)
    ax.set_ylim(-0.7, max(by_floor) + 0.7)
    n_circ = len(circles(graph))
    ax.set_title(f"ferl_ctrl imports: {len(graph)} modules, {sum(map(len, graph.values()))} "
                 f"arrows, {n_circ} circle{'s' if n_circ != 1 else ''} (red: arrows that "
                 "do not run down)", fontsize=10)
    for s in ("top", "right", "bottom"):
        ax.spines[s].set_visible(False)
    fig.tight_layout()
    os.makedirs(os.path.dirname(png) or ".", exist_ok=True)
    fig.savefig(png, dpi=110)
    plt.close(fig)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--png", default=None, help="draw the floors and arrows here")
    args = ap.parse_args(argv)
    graph = imports()
    fl = floors(graph)
    for f in range(max(fl.values()) + 1):
        print(f"floor {f:2d}: " + ", ".join(m.replace("ferl_ctrl.", "") for m in sorted(graph)
                                             if fl[m] == f))
    for c in circles(graph):
        print("circle:", ", ".join(c))
    if args.png:
        draw(graph, args.png)


if __name__ == "__main__":
    main()
