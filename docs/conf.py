"""Sphinx configuration of the ferl_ctrl documentation."""

import ferl_ctrl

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
]
autosummary_generate = True
autosummary_imported_members = False
autodoc_default_options = {"members": True, "show-inheritance": True, "ignore-module-all": True}
numpydoc_show_class_members = False
numpydoc_validation_checks = set()
templates_path = []
exclude_patterns = ["_build", "generated/*.tmp"]
html_theme = "alabaster"
suppress_warnings = ["autosummary.import_cycle"]
