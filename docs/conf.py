"""Sphinx configuration for the ltvgeo documentation."""

import os
import sys

sys.path.insert(0, os.path.abspath(".."))

import ltvgeo  # noqa: E402

project = "ltvgeo"
author = "the ltvgeo developers"
copyright = "2026, the ltvgeo developers"
release = ltvgeo.__version__
version = release

extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.intersphinx",
    "sphinx.ext.mathjax",
    "sphinx.ext.doctest",
    "numpydoc",
]

autosummary_generate = True
autodoc_default_options = {"inherited-members": False}
numpydoc_show_class_members = False
numpydoc_show_inherited_class_members = False
numpydoc_class_members_toctree = False
numpydoc_validation_checks = set()

intersphinx_mapping = {
    "python": ("https://docs.python.org/3", None),
    "numpy": ("https://numpy.org/doc/stable/", None),
    "scipy": ("https://docs.scipy.org/doc/scipy/", None),
    "control": ("https://python-control.readthedocs.io/en/latest/", None),
    "matplotlib": ("https://matplotlib.org/stable/", None),
}
# Build machines here have no network, so the inventories cannot be fetched:
# cross-links to numpy/scipy/python-control/matplotlib are enabled only when
# LTVGEO_DOCS_INTERSPHINX=1 (e.g. on a documentation host).
if os.environ.get("LTVGEO_DOCS_INTERSPHINX") != "1":
    intersphinx_mapping = {}

templates_path = []
exclude_patterns = ["_build", "api/generated/*.examples"]
html_theme = "furo"
html_title = f"ltvgeo {release}"

doctest_global_setup = (
    "import numpy as np\nimport ltvgeo\nfrom ltvgeo import *\n"
    "from ltvgeo.testing import *\n"
)
