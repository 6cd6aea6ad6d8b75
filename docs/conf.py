"""Sphinx configuration for the ltvgeo documentation."""

import os
import sys

sys.path.insert(0, os.path.abspath(".."))

from sphinx_gallery.sorting import ExplicitOrder  # noqa: E402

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
    "sphinx_gallery.gen_gallery",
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

# Executed tutorials and how-to guides (sphinx-gallery): every
# ``examples/tutorial_*.py`` and ``examples/howto/howto_*.py`` script runs
# during the build and its figures are embedded; an exception in a script
# fails the build. sphinx-gallery was chosen over notebook tools because the
# examples are plain scripts that also run with ``python examples/...``, from
# pytest and from the command line, and diff cleanly in review.
#
# LTVGEO_FAST=1 (set by .ci/run) makes the scripts use shorter horizons and
# coarser tolerances; each script still runs its whole pipeline.
sphinx_gallery_conf = {
    "examples_dirs": ["../examples"],
    "gallery_dirs": ["tutorials"],
    "filename_pattern": r"/(tutorial|howto)_|/compare_linearizations",
    # plain helper scripts and the user test file are not gallery pages
    "ignore_pattern": r"(byo_cart_pendulum|test_\w+|conftest|__init__)\.py$",
    # reading order; new scripts not listed here go last
    "within_subsection_order": ExplicitOrder([
        "tutorial_pendulum3d.py", "tutorial_spherical_pendulum.py",
        "tutorial_quadrotor_load.py", "tutorial_byo_system.py",
        "tutorial_python_control.py", "howto_check_controllability.py",
        "howto_save_load_gains.py", "howto_robustness_sweep.py",
        "tutorial_robustness.py", "compare_linearizations.py", "*"]),
    "download_all_examples": False,
    "remove_config_comments": True,
    "reset_modules": ("matplotlib",),
    "min_reported_time": 1,
    "abort_on_example_error": False,  # run them all, then fail listing each
    "only_warn_on_example_error": False,
    "capture_repr": ("_repr_html_", "__repr__"),
}

templates_path = []
exclude_patterns = ["_build", "api/generated/*.examples", "tutorials/*.ipynb",
                    "tutorials/**/*.ipynb", "tutorials/*.py", "tutorials/**/*.py",
                    "tutorials/*.zip"]
html_theme = "furo"
html_title = f"ltvgeo {release}"

doctest_global_setup = (
    "import numpy as np\nimport ltvgeo\nfrom ltvgeo import *\n"
    "from ltvgeo.testing import *\n"
)
