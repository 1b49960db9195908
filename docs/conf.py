"""Sphinx configuration of the ferl_ctrl documentation."""

import os
import pathlib
import sys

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
    "numpydoc",
    "sphinx_gallery.gen_gallery",
]
autosummary_generate = True
autosummary_imported_members = False
autodoc_default_options = {"members": True, "show-inheritance": True, "ignore-module-all": True}
numpydoc_show_class_members = False
numpydoc_validation_checks = set()
templates_path = []
exclude_patterns = ["_build", "generated/*.tmp", "auto_examples/*.ipynb",
                    "auto_examples/*.py", "auto_examples/*.zip"]
html_theme = "alabaster"
suppress_warnings = ["autosummary.import_cycle"]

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
