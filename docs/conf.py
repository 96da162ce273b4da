"""Sphinx configuration of hopper-pin's documentation.

The API reference's pages are written here from each subpackage's ``__all__`` before the build
(``api/``), the command-line reference comes from the ``hopper`` parser (``_ext/hopper_cli.py``),
and the tutorials are run by sphinx-gallery, so none of the three can drift from the code.
The results pages under ``results/`` are generated from their JSON by ``generate.py``
(``tests/test_docs.py`` checks that they are current).
"""

from __future__ import annotations

import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE / "_ext"))
sys.path.insert(0, str(HERE))

import api_pages  # noqa: E402

import hopper_pin  # noqa: E402

project = "hopper-pin"
author = "the hopper-pin authors"
copyright = "the hopper-pin authors, BSD-3-Clause"
release = hopper_pin.__version__
version = release

extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.mathjax",
    "numpydoc",
    "myst_parser",
    "sphinx_gallery.gen_gallery",
    "hopper_cli",
]

templates_path = ["_templates"]
source_suffix = {".rst": "restructuredtext", ".md": "markdown"}
exclude_patterns = ["_build", "_templates", "tutorials/README.txt"]
myst_enable_extensions = ["dollarmath", "colon_fence", "deflist"]
myst_heading_anchors = 3
smartquotes = False

# internal references must resolve; external names (numpy, scipy, typing, ...) are not documented here
nitpicky = True
nitpick_ignore_regex = [(r"py:.*", r"^(?!hopper_pin\.).*")]
suppress_warnings = ["config.cache"]

autosummary_generate = True
autodoc_default_options = {"members": True, "undoc-members": False, "show-inheritance": False}
autodoc_typehints = "none"
autodoc_member_order = "bysource"
numpydoc_show_class_members = False
numpydoc_xref_param_type = False
numpydoc_validation_checks: set[str] = set()

html_theme = "pydata_sphinx_theme"
html_title = f"hopper-pin {release}"
html_static_path = ["_static"]
html_theme_options = {
    "navigation_with_keys": False,
    "show_toc_level": 2,
    "footer_start": ["copyright"],
    "footer_end": ["sphinx-version"],
}
html_show_sourcelink = False

sphinx_gallery_conf = {
    "examples_dirs": ["tutorials"],
    "gallery_dirs": ["auto_tutorials"],
    "filename_pattern": r"/plot_",
    "within_subsection_order": "FileNameSortKey",
    "download_all_examples": False,
    "remove_config_comments": True,
    "matplotlib_animations": False,
    "show_memory": False,
    "min_reported_time": 1,
}

api_pages.write(HERE / "api")
