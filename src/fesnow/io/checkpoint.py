"""Checkpoints: named arrays plus JSON metadata in one HDF5 file, written atomically.

``arrays`` may nest: ``{"state": {"u": u, "v": v}, "mass": m}`` is stored as datasets
``/state/u``, ``/state/v``, ``/mass``; a key containing ``/`` (``"state/u"``) means the same.
Datasets are stored uncompressed with their exact dtype, so float64 (NaN payloads and -0.0
included) round-trips bitwise. ``meta`` is stored as JSON text in the root attribute ``meta``
(numpy scalars/arrays converted to Python values; tuples come back as lists).

Integrity (format version 2): the root attribute ``sha256`` is the SHA-256 digest over the meta text
and, in name order, each array's name, dtype, shape and bytes (FIPS 180-4). :func:`load_checkpoint`
recomputes it and refuses a file whose data changed (a flipped bit, a truncated or foreign file) with
:class:`CheckpointError` naming the file. Version-1 files (no digest) are read unverified.
"""

from __future__ import annotations

import re

import hashlib
import json
import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import h5py
import numpy as np

from .atomic import atomic_path, to_json

__all__ = ["save_checkpoint", "load_checkpoint", "CHECKPOINT_FORMAT_VERSION", "CheckpointError"]

CHECKPOINT_FORMAT_VERSION = 2


class CheckpointError(ValueError):
    """A checkpoint or end-state file that cannot be used (unreadable, corrupt, foreign, newer)."""


def _digest(meta_text: str, flat: Mapping[str, np.ndarray]) -> str:
    h = hashlib.sha256(meta_text.encode("utf-8"))
    for name in sorted(flat):
        a = np.ascontiguousarray(flat[name])
        h.update(f"\0{name}\0{a.dtype.str}\0{a.shape}\0".encode())
        h.update(a.tobytes() if a.dtype.kind != "b" else a.view(np.uint8).tobytes())
    return h.hexdigest()


def _flatten(arrays: Mapping[str, Any], prefix: str = "") -> dict[str, np.ndarray]:
    out: dict[str, np.ndarray] = {}
    for k, v in arrays.items():
        if not isinstance(k, str) or not k.strip("/"):
            raise ValueError(f"invalid checkpoint array name {k!r}")
        parts = [p for p in k.split("/") if p]
        if any(p in (".", "..") for p in parts):
            raise ValueError(f"invalid checkpoint array name {k!r}")
        name = prefix + "/".join(parts)
        if isinstance(v, Mapping):
            sub = _flatten(v, name + "/")
            for s in sub:
                if s in out:
                    raise ValueError(f"checkpoint array {s!r} given twice")
            out.update(sub)
            continue
        a = np.asarray(v)
        if a.dtype.kind in "OUSV":
            raise TypeError(
                f"checkpoint array {name!r}: dtype {a.dtype} not supported (numeric/bool only; put "
                "strings in meta)"
            )
        if name in out:
            raise ValueError(f"checkpoint array {name!r} given twice")
        out[name] = a
    return out


def save_checkpoint(
    path: str | os.PathLike, arrays: Mapping[str, Any], meta: Mapping[str, Any] | None = None
) -> None:
    """Write ``arrays`` (nested dicts allowed) and ``meta`` (JSON-serialisable) to ``path``
    atomically: a crash leaves the previous checkpoint intact."""
    flat = _flatten(arrays)
    names = sorted(flat)
    for i in range(len(names) - 1):  # "a" and "a/b" cannot both be arrays
        if names[i + 1].startswith(names[i] + "/"):
            raise ValueError(f"checkpoint name {names[i]!r} is both an array and a group")
    meta_text = to_json(dict(meta or {}), indent=None)  # fail before touching the file
    with atomic_path(path) as tmp:
        with h5py.File(tmp, "w") as f:
            f.attrs["format"] = "fesnow-checkpoint"
            f.attrs["format_version"] = CHECKPOINT_FORMAT_VERSION
            f.attrs["meta"] = meta_text
            f.attrs["sha256"] = _digest(meta_text, flat)
            for name in names:
                f.create_dataset(name, data=flat[name])


def load_checkpoint(
    path: str | os.PathLike, flat: bool = False
) -> tuple[dict[str, Any], dict[str, Any]]:
    """Read a checkpoint: ``(arrays, meta)``.

    ``arrays`` mirrors the nesting given to :func:`save_checkpoint` (nested dicts), or with
    ``flat=True`` is ``{"state/u": ..., ...}``. 0-d datasets come back as 0-d arrays.
    """
    p = Path(path)
    if p.is_dir():
        raise CheckpointError(f"cannot read checkpoint {p}: it is a directory")
    try:
        f = h5py.File(p, "r")
    except OSError as e:
        raise CheckpointError(f"cannot read checkpoint {p}: not a readable HDF5 file (truncated, empty or "
                              f"corrupt: {e})") from None
    try:
        with f:
            if f.attrs.get("format") != "fesnow-checkpoint":
                raise CheckpointError(f"{p} is not a fesnow checkpoint")
            version = int(f.attrs["format_version"])
            if version > CHECKPOINT_FORMAT_VERSION:
                raise CheckpointError(
                    f"{p}: checkpoint format version {version} is newer than this fesnow "
                    f"({CHECKPOINT_FORMAT_VERSION})"
                )
            meta_text = f.attrs["meta"]
            if isinstance(meta_text, bytes):
                meta_text = meta_text.decode("utf-8")
            meta = json.loads(meta_text)
            want = f.attrs.get("sha256")
            out: dict[str, Any] = {}

            def visit(name, obj):
                if isinstance(obj, h5py.Dataset):
                    out[name] = obj[()] if obj.shape == () else obj[...]

            f.visititems(visit)
    except CheckpointError:
        raise
    except Exception as e:  # h5py's errors on damaged internals: OSError, KeyError, RuntimeError, ...
        raise CheckpointError(f"cannot read checkpoint {p}: corrupt file ({type(e).__name__}: {e})") from None
    if version >= 2:
        got = _digest(meta_text, {k: np.asarray(v) for k, v in out.items()})
        if want is None or (want.decode() if isinstance(want, bytes) else str(want)) != got:
            raise CheckpointError(f"checkpoint {p} is corrupt: its SHA-256 checksum does not match its data; "
                                  "refusing to use it")
    for k, v in out.items():
        if not isinstance(v, np.ndarray):
            out[k] = np.asarray(v)
    if flat:
        return out, meta
    nested: dict[str, Any] = {}
    for k in sorted(out):
        d = nested
        *groups, last = k.split("/")
        for g in groups:
            d = d.setdefault(g, {})
        d[last] = out[k]
    return nested, meta


def copy_saved(key: str, v: np.ndarray, saved: np.ndarray | None) -> None:
    """Copy a checkpoint's array ``saved`` into ``v`` in place. A checkpoint written before the contact
    pairs tracked sudden penetrations (contact.kernels._tracked_gap) lacks their ``track`` and has
    fewer columns in ``last``: those start at zero; one written before the shells kept point history
    lacks a history-free shell block's ``hist`` (its one unused row): it keeps its fresh value; a state
    saved without a ``[[stud_law]]`` or a ``[[cavity]]`` (one added at a restart) leaves the law's arrays
    fresh (no stud engaged; the cavity open) and the wheel's impulse sums of its group (listed last in
    ground_contacts) zero."""
    if saved is None:
        if key.endswith("/hist") and v.shape[1] == 1 and v.shape[-1] == 1:
            return
        if re.match(r"(stud|cavity)\d+_", key.split("/")[-2] if "/" in key else ""):
            return
        if not key.endswith("/track"):
            raise KeyError(f"checkpoint has no array {key!r}")
        v[...] = 0.0
    elif key.endswith("wheel/impulse_pairs") and saved.shape[0] < v.shape[0]:  # a ground term added (last)
        v[...] = 0.0
        v[:saved.shape[0]] = saved
    elif key.endswith("/last") and saved.shape[-1] < v.shape[-1]:
        v[...] = 0.0
        v[..., :saved.shape[-1]] = saved
    else:
        v[...] = saved
