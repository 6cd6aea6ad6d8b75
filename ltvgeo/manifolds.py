"""Deprecated: the spaces moved to :mod:`ltvgeo.spaces` (import from there)."""

from .spaces import ERROR_CONVENTIONS, S2, SO3, Component, Euclidean, ProductSpace  # noqa: F401

__all__ = ["Component", "Euclidean", "S2", "SO3", "ProductSpace", "ERROR_CONVENTIONS"]
