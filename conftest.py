"""Doctest namespace for the docstring examples (run with pytest)."""

import numpy as np
import pytest

import ltvgeo


@pytest.fixture(autouse=True)
def _doctest_namespace(doctest_namespace):
    doctest_namespace["np"] = np
    doctest_namespace["ltvgeo"] = ltvgeo
    for name in dir(ltvgeo):
        if not name.startswith("_"):
            doctest_namespace[name] = getattr(ltvgeo, name)
