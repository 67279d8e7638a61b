"""Sphinx configuration of the granular-fpb documentation.

Build: ``pip install '.[docs]' && python -m sphinx -W -b html docs docs/_build/html``.
Before each build the API pages are written from the packages (``_ext/apigen.py``) and the
validation and benchmark pages from the stored report summary (``_ext/results.py``); the
gallery's examples (``examples/plot_*.py``) are run by sphinx-gallery."""

from __future__ import annotations

import os
import sys
from pathlib import Path

# The examples' small dense solves (Lyapunov equations, matrix exponentials) run as fast on one
# BLAS thread, and two threads on shared cores stall each other: beside the test suite's
# background report, the build took more than 30 minutes instead of 3. Set before numpy is
# first imported (by the packages, below).
for _var in ("OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE / "_ext"))

import apigen  # noqa: E402
import results  # noqa: E402

from kinetic._version import __version__  # noqa: E402

project = "granular-fpb"
author = "the granular-fpb developers"
copyright = "2026, the granular-fpb developers"  # noqa: A001
version = release = __version__

extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.mathjax",
    "sphinx.ext.viewcode",
    "myst_parser",
    "sphinx_gallery.gen_gallery",
    "sphinx-mathjax-offline",       # MathJax 3 copied into the site: the math renders offline
    "docstrings",
]
source_suffix = {".rst": "restructuredtext", ".md": "markdown"}
exclude_patterns = ["_build", "examples/*.py", "examples/README.txt"]
myst_enable_extensions = ["dollarmath"]
mathjax_path = "mathjax/tex-chtml.js"      # the bundled copy (sphinx-mathjax-offline)
myst_heading_anchors = 3

html_theme = "pydata_sphinx_theme"
html_title = f"granular-fpb {version}"
html_theme_options = {"navigation_depth": 2, "show_toc_level": 2,
                      "header_links_before_dropdown": 6}
html_static_path = ["_static"]
html_css_files = ["report.css"]

autodoc_member_order = "bysource"
autodoc_typehints = "none"      # the signatures carry them; the text gives units

sphinx_gallery_conf = {
    "examples_dirs": "examples",
    "gallery_dirs": "auto_examples",
    "filename_pattern": r"/plot_",
    "download_all_examples": False,
    "reset_modules": ("matplotlib",),
    "abort_on_example_error": True,
    "plot_gallery": "True",
    "reset_argv": "example_args.reset_argv",
}

apigen.write(HERE / "api")
results.write(HERE)
