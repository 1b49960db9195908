"""Sphinx configuration of the ferl_ctrl documentation."""

import importlib
import inspect
import os
import pathlib
import sys

from sphinx.errors import PycodeError
from sphinx.ext.autosummary.generate import find_autosummary_in_files
from sphinx.pycode import ModuleAnalyzer
from sphinx.util import logging

import ferl_ctrl

DOCS = pathlib.Path(__file__).resolve().parent
sys.path.insert(0, str(DOCS))                 # gallery_order.py (the gallery's reading order)

# Examples that save files write them into one folder; under the gallery build the figures
# are captured anyway, so they go to the ignored out/examples of the checkout.
os.environ.setdefault("FERL_EXAMPLES_OUT", str(DOCS.parent / "out" / "examples"))

project = "ferl_ctrl"
author = "ferl_ctrl developers"
copyright = "2026, ferl_ctrl developers"
release = ferl_ctrl.__version__

extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.mathjax",
    "sphinx.ext.viewcode",
    "sphinx.ext.intersphinx",
    "numpydoc",
    "sphinx_gallery.gen_gallery",
    "matplotlib.sphinxext.plot_directive",
]
plot_include_source = True
plot_html_show_source_link = False
plot_html_show_formats = False
plot_formats = [("png", 110)]
autosummary_generate = True
autosummary_imported_members = False
autodoc_default_options = {"members": True, "show-inheritance": True, "ignore-module-all": True}
numpydoc_show_class_members = False
numpydoc_validation_checks = set()
templates_path = ["_templates"]
exclude_patterns = ["_build", "_cli_generated.rst", "generated/*.tmp", "auto_examples/*.ipynb",
                    "auto_examples/*.py", "auto_examples/*.zip"]
html_theme = "alabaster"
suppress_warnings = ["autosummary.import_cycle"]
# ferl_ctrl.Plant / ferl_ctrl.plant and ferl_ctrl.rl.Task / ferl_ctrl.rl.task: distinct page
# names on case-insensitive file systems too.
autosummary_filename_map = {"ferl_ctrl.Plant": "ferl_ctrl.Plant-class",
                            "ferl_ctrl.rl.Task": "ferl_ctrl.rl.Task-class"}

# Intersphinx from inventories kept in docs/_inventories (the build has no network; see the
# README there): the Python 3.11 standard library and SciPy 1.10.1, linked to the pages of
# those versions.
intersphinx_mapping = {
    "python": ("https://docs.python.org/3.11/", "_inventories/python-3.11.inv"),
    "scipy": ("https://docs.scipy.org/doc/scipy-1.10.1/", "_inventories/scipy-1.10.1.inv"),
}
intersphinx_timeout = 1

# Nitpicky mode (-n): every cross-reference must resolve.  The inventories of numpy, torch,
# python-control, ... cannot be had here, so references to those packages' types (from
# signatures and numpydoc type fields) are ignored, as are the numpydoc type words (scipy's
# names newer than 1.10 too).  Only external names are listed: a wrong reference to a
# ferl_ctrl name still fails the build.
nitpick_ignore_regex = [
    ("py:.*", r"(numpy|np|scipy|torch|control|ct|casadi|ca|matplotlib|mpl|gymnasium|pandas"
              r"|filterpy|safetensors|onnx|onnxruntime|stable_baselines3|ray)(\..*)?"),
    ("py:.*", r"(argparse|pathlib|os|collections|concurrent|typing|dataclasses)\..*"),
    ("py:class", r"optional|array_like|array-like|callable|file object|path-like|string"),
]

# sphinx-gallery: examples/plot_*.py are executed and rendered with their figures into
# auto_examples/ (generated, git-ignored); other scripts in examples/ (the long training
# script) are shown but never run.
sphinx_gallery_conf = {
    "examples_dirs": "../examples",
    "gallery_dirs": "auto_examples",
    "filename_pattern": r"/plot_",
    "within_subsection_order": "gallery_order.ReadingOrder",
    "download_all_examples": False,
    "remove_config_comments": True,
    "capture_repr": (),                       # printed output only, no repr of the last line
    "matplotlib_animations": False,
    "image_scrapers": ("matplotlib",),
    "reset_modules": ("matplotlib",),
    "show_memory": False,
    "min_reported_time": 1,
}


# --- the API page covers the public names (docs/api.rst) --------------------------------
# api.rst lists the objects by hand, grouped by topic; the check below keeps it from going
# stale: every public name in ``__all__`` of these namespaces must be listed (under that
# name, or the same object under another listed name), and every listed name must be in its
# namespace's ``__all__``.  Modules have their own pages (modules.rst); the constants of
# the packages that re-export them (the plant models') are documented on the pages of the
# submodules that define them, so only the flat namespaces' data is checked.
API_NAMESPACES = ("ferl_ctrl", "ferl_ctrl.rl", "ferl_ctrl.baselines",
                  "ferl_ctrl.models.pendulum", "ferl_ctrl.models.slung_load")
_DATA_CHECKED = ("ferl_ctrl", "ferl_ctrl.rl")
_logger = logging.getLogger("ferl_ctrl.docs")


def _listed_objects():
    """{full name: object} of the objects (not modules) listed in api.rst."""
    listed = {}
    for entry in find_autosummary_in_files([str(DOCS / "api.rst")]):
        module, _, name = entry.name.rpartition(".")
        try:
            obj = getattr(importlib.import_module(module), name)
        except (ImportError, AttributeError):
            continue                          # a module, or a stale name (autosummary warns)
        if not inspect.ismodule(obj):
            listed[entry.name] = obj
    return listed


LISTED = _listed_objects()
_LISTED_IDS = {id(obj) for obj in LISTED.values()}


def _check_api_page(app):
    for ns_name in API_NAMESPACES:
        ns = importlib.import_module(ns_name)
        for name in ns.__all__:
            obj = getattr(ns, name)
            if inspect.ismodule(obj) or (not callable(obj) and ns_name not in _DATA_CHECKED):
                continue
            if f"{ns_name}.{name}" not in LISTED and id(obj) not in _LISTED_IDS:
                _logger.warning("docs/api.rst does not list %s.%s (in %s.__all__)",
                                ns_name, name, ns_name)
    for full in LISTED:
        ns_name, _, name = full.rpartition(".")
        if name not in getattr(importlib.import_module(ns_name), "__all__", ()):
            _logger.warning("docs/api.rst lists %s, which is not in %s.__all__", full, ns_name)


def _skip_listed(app, what, name, obj, skip, options):
    """Module pages leave out what api.rst documents (each object is documented once)."""
    if id(obj) in _LISTED_IDS and (inspect.isclass(obj) or inspect.isfunction(obj)
                                   or isinstance(obj, dict)):
        return True
    return None


def _reexported_data_doc(app, what, name, obj, options, lines):
    """A re-exported registry (``ferl_ctrl.OBSERVATIONS``) gets the docstring it has where
    it is defined: autodoc reads attribute docstrings from the documented module only, and
    otherwise shows the docstring of the type (``dict``)."""
    if what != "data":
        return
    short = name.rpartition(".")[2]
    for modname, module in sorted(sys.modules.items()):
        if modname.startswith("ferl_ctrl.") and getattr(module, short, None) is obj:
            try:
                docs = ModuleAnalyzer.for_module(modname).find_attr_docs()
            except PycodeError:
                continue
            if ("", short) in docs:
                lines[:] = docs[("", short)]
                return


# --- the command-line reference, generated from the argparse parsers --------------------
CLI_COMMANDS = [
    ("ferl", ["--help"]),
    ("ferl demo", ["demo", "--help"]),
    ("ferl train", ["train", "--help"]),
    ("ferl evaluate", ["evaluate", "--help"]),
    ("ferl reproduce", ["reproduce", "--help"]),
    ("ferl reproduce trials", ["reproduce", "trials", "--help"]),
    ("ferl reproduce select", ["reproduce", "select", "--help"]),
    ("ferl reproduce anatomy", ["reproduce", "anatomy", "--help"]),
]


def _help_text(argv):
    """What ``ferl ARGV`` prints for ``--help``, from the parser itself (no subprocess)."""
    import contextlib
    import io

    from ferl_ctrl import cli

    buf = io.StringIO()
    with contextlib.redirect_stdout(buf), contextlib.suppress(SystemExit):
        cli.main(argv)
    return buf.getvalue()


def _write_cli_page(app):
    lines = []
    for title, argv in CLI_COMMANDS:
        lines += [title, "-" * len(title), "", ".. code-block:: none", ""]
        lines += ["   " + ln if ln.strip() else "" for ln in _help_text(argv).splitlines()]
        lines.append("")
    out = os.path.join(app.srcdir, "_cli_generated.rst")
    text = "\n".join(lines) + "\n"
    if not os.path.exists(out) or open(out).read() != text:
        with open(out, "w") as fh:
            fh.write(text)


def _write_architecture(app):
    """The import picture and its floors (docs/architecture.py), for architecture.rst."""
    sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
    import architecture

    out = os.path.join(app.srcdir, "generated")
    os.makedirs(out, exist_ok=True)
    graph = architecture.imports()
    architecture.draw(graph, os.path.join(out, "architecture.png"))
    fl = architecture.floors(graph)
    rows = [f"* **floor {f}**: " + ", ".join(f"``{m.replace('ferl_ctrl.', '')}``"
                                              for m in sorted(graph) if fl[m] == f)
            for f in range(max(fl.values()) + 1)]
    circ = architecture.circles(graph)
    rows += ["", f"{len(graph)} modules, {sum(map(len, graph.values()))} imports, "
             f"{len(circ)} circle{'s' if len(circ) != 1 else ''}" +
             (": " + "; ".join(", ".join(f"``{m.replace('ferl_ctrl.', '')}``" for m in c)
                               for c in circ) if circ else "") + "."]
    text = "\n".join(rows) + "\n"
    path = os.path.join(out, "architecture.txt")
    if not os.path.exists(path) or open(path).read() != text:
        with open(path, "w") as fh:
            fh.write(text)


def setup(app):
    app.connect("builder-inited", _write_architecture)
    app.connect("builder-inited", _write_cli_page)
    app.connect("builder-inited", _check_api_page)
    app.connect("autodoc-skip-member", _skip_listed)
    app.connect("autodoc-process-docstring", _reexported_data_doc, priority=400)  # numpydoc: 500
