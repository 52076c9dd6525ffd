"""Frozen dataclasses registered as JAX pytrees (laws, shapes, deformation maps)."""

from __future__ import annotations

import dataclasses

import jax

__all__ = ["pytree_dataclass"]


def pytree_dataclass(cls=None, *, static: tuple[str, ...] = ()):
    """Freeze a dataclass and register it as a pytree; ``static`` fields are metadata.

    Numeric fields become leaves, so a stack of objects with the same structure can be
    ``vmap``-ed and differentiated.
    """

    def wrap(c):
        c = dataclasses.dataclass(frozen=True)(c)
        names = [f.name for f in dataclasses.fields(c)]
        return jax.tree_util.register_dataclass(
            c, data_fields=[n for n in names if n not in static], meta_fields=list(static))

    return wrap if cls is None else wrap(cls)
