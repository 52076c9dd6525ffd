"""Checkpoints: a pytree of arrays (the whole coupled state) and a little JSON, in one ``.npz``.

The leaves are stored in flattening order as ``leaf_0000``, ``leaf_0001``, ... with
their key paths (``.fluid.u[0]``) in the metadata, so that a mismatch can be named.
A checkpoint is restored onto the tree structure of a freshly built state of the same
set-up (:func:`load_checkpoint`); shapes and dtypes must match leaf by leaf.

Writing is atomic (temporary file in the same folder, ``fsync``, ``os.replace``,
``fsync`` of the folder): a crash while writing leaves the previous checkpoint intact.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import jax
import numpy as np

from finray.errors import FinrayError

__all__ = ["CheckpointError", "save_checkpoint", "load_checkpoint", "read_checkpoint_meta"]

_META = "__meta__"


class CheckpointError(FinrayError):
    """A checkpoint that is missing, unreadable or does not fit the set-up."""


def _fsync_dir(folder: Path) -> None:
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:  # e.g. a platform without directory descriptors
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def save_checkpoint(path: Path, tree: Any, meta: dict | None = None) -> None:
    """Write the leaves of ``tree`` and ``meta`` (JSON-able) to ``path`` atomically."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    flat, _ = jax.tree_util.tree_flatten_with_path(tree)
    leaves = jax.device_get([leaf for _, leaf in flat])
    arrays = {f"leaf_{i:04d}": np.asarray(x) for i, x in enumerate(leaves)}
    info = dict(meta or {})
    info["leaves"] = [jax.tree_util.keystr(p) for p, _ in flat]
    arrays[_META] = np.array(json.dumps(info))
    tmp = path.with_name(f".{path.name}.tmp")
    try:
        with open(tmp, "wb") as f:
            np.savez(f, **arrays)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()
    _fsync_dir(path.parent)


def _open(path: Path):
    path = Path(path)
    if not path.exists():
        raise CheckpointError(f"no checkpoint {path}")
    try:
        return np.load(path, allow_pickle=False)
    except Exception as exc:  # a truncated or foreign file
        raise CheckpointError(f"cannot read checkpoint {path}: {exc}") from exc


def read_checkpoint_meta(path: Path) -> dict:
    """The JSON metadata of a checkpoint, without its arrays."""
    with _open(path) as z:
        return json.loads(str(z[_META]))


def load_checkpoint(path: Path, template: Any, shapes: bool = True) -> tuple[Any, dict]:
    """``(tree, meta)``: the stored leaves on ``template``'s tree structure.

    Raises :class:`CheckpointError` naming every leaf whose shape or dtype differs from
    the template's, or the difference in the number of leaves. ``shapes=False`` takes the
    stored shapes and dtypes as they are (records whose length grows with the run), checking
    only the number of leaves and their names.
    """
    flat, treedef = jax.tree_util.tree_flatten_with_path(template)
    names = [jax.tree_util.keystr(p) for p, _ in flat]
    with _open(path) as z:
        meta = json.loads(str(z[_META]))
        stored = meta.get("leaves", [])
        keys = sorted(k for k in z.files if k.startswith("leaf_"))
        if len(keys) != len(flat):
            raise CheckpointError(
                f"checkpoint {path} has {len(keys)} arrays, the set-up's state has {len(flat)}: "
                f"stored {stored}, expected {names}")
        leaves, diffs = [], []
        for i, (name, (_, ref)) in enumerate(zip(names, flat)):
            x = z[f"leaf_{i:04d}"]
            ref_shape, ref_dtype = tuple(np.shape(ref)), np.asarray(ref).dtype
            label = name if i >= len(stored) or stored[i] == name else f"{name} (stored as {stored[i]})"
            if shapes and (tuple(x.shape) != ref_shape or x.dtype != ref_dtype):
                diffs.append(f"{label}: {x.dtype}{list(x.shape)} in the checkpoint, "
                             f"{ref_dtype}{list(ref_shape)} in the set-up")
            if not shapes and i < len(stored) and stored[i] != name:
                diffs.append(f"{name} stored as {stored[i]}")
            leaves.append(x)
    if diffs:
        raise CheckpointError(f"checkpoint {path} does not fit the set-up: " + "; ".join(diffs))
    return jax.tree_util.tree_unflatten(treedef, [jax.numpy.asarray(x) for x in leaves]), meta
