"""The forms of cell blocks and fields that :class:`fesnow.io.fields.FieldWriter` and
:func:`fesnow.io.vtu.write_vtu` take, and their XDMF vocabulary (cell codes, attribute and number types,
the Tensor6 order); ``fields.py`` describes the layout on disk."""
from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from xml.sax.saxutils import escape

import numpy as np

#: column permutation from fesnow Voigt (11,22,33,12,23,13) to XDMF Tensor6 (xx,xy,xz,yy,yz,zz)
VOIGT_TO_XDMF_TENSOR6 = np.array([0, 3, 5, 1, 4, 2])
#: inverse permutation (XDMF Tensor6 -> Voigt)
XDMF_TENSOR6_TO_VOIGT = np.argsort(VOIGT_TO_XDMF_TENSOR6)

#: cell type -> (nodes per cell, XDMF mixed code, XDMF single-type topology name)
CELL_TYPES: dict[str, tuple[int, int, str]] = {
    "vertex": (1, 1, "Polyvertex"),
    "line": (2, 2, "Polyline"),
    "triangle": (3, 4, "Triangle"),
    "quad": (4, 5, "Quadrilateral"),
    "tetra": (4, 6, "Tetrahedron"),
    "hexahedron": (8, 9, "Hexahedron"),
}


def _attribute_type(ncomp: int) -> str:
    return {1: "Scalar", 3: "Vector", 6: "Tensor6", 9: "Tensor"}.get(ncomp, "Matrix")


def _normalise_blocks(cells) -> list[tuple[str, np.ndarray, str]]:
    """dict {cell_type: conn} or sequence of (cell_type, conn[, name]) -> [(type, conn, name)]."""
    if isinstance(cells, Mapping):
        items = [(ct, conn, ct) for ct, conn in cells.items()]
    else:
        items = []
        for i, b in enumerate(cells):
            if len(b) == 3:
                items.append((b[0], b[1], b[2]))
            elif len(b) == 2:
                items.append((b[0], b[1], f"block{i}"))
            else:
                raise ValueError(f"cell block {i}: expected (cell_type, conn[, name]), got {b!r}")
    blocks = []
    names = set()
    for ct, conn, name in items:
        if ct not in CELL_TYPES:
            raise ValueError(
                f"cell type {ct!r} not supported for XDMF output (supported: {sorted(CELL_TYPES)})"
            )
        conn = np.asarray(conn)
        npc = CELL_TYPES[ct][0]
        if conn.ndim != 2 or conn.shape[1] != npc:
            raise ValueError(f"block {name!r}: {ct} connectivity must be (ne, {npc}), got {conn.shape}")
        if not np.issubdtype(conn.dtype, np.integer):
            raise ValueError(f"block {name!r}: connectivity must be integer, got {conn.dtype}")
        if name in names:
            raise ValueError(f"duplicate cell block name {name!r}")
        names.add(name)
        blocks.append((ct, conn.astype(np.int64), str(name)))
    if not blocks:
        raise ValueError("no cell blocks given")
    return blocks


def _mixed_topology(blocks) -> np.ndarray:
    parts = []
    for ct, conn, _ in blocks:
        npc, code, _ = CELL_TYPES[ct]
        ne = conn.shape[0]
        if ct == "line":  # XDMF 3 Mixed: a polyline gives its node count, a polyvertex is its one node
            head = np.column_stack([np.full(ne, code), np.full(ne, 2)])
        else:
            head = np.full((ne, 1), code)
        parts.append(np.hstack([head, conn]).ravel())
    return np.concatenate(parts).astype(np.int64)


def _cell_array(fname: str, value, names: list[str], sizes: list[int], dtype) -> np.ndarray:
    """Per-block cell data (dict by block name, list per block, or one array) -> (ne_total[, k])."""
    nb = len(names)
    offsets = np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64)
    n_cells = int(offsets[-1])
    if isinstance(value, Mapping):
        unknown = set(value) - set(names)
        if unknown:
            raise ValueError(
                f"cell field {fname!r}: unknown block(s) {sorted(unknown)} (blocks: {names})"
            )
        per = [value.get(n) for n in names]
    elif isinstance(value, np.ndarray):
        if value.shape[0] != n_cells:
            raise ValueError(
                f"cell field {fname!r}: array over all cells must have {n_cells} rows, "
                f"got {value.shape}"
            )
        return np.ascontiguousarray(value, dtype=dtype)
    elif isinstance(value, Sequence):
        if len(value) != nb:
            raise ValueError(f"cell field {fname!r}: list must have one entry per block ({nb})")
        per = list(value)
    else:
        raise TypeError(f"cell field {fname!r}: expected dict/list per block or an array")
    arrays = [None if v is None else np.asarray(v) for v in per]
    present = [a for a in arrays if a is not None]
    if not present:
        raise ValueError(f"cell field {fname!r}: no block has data")
    ncomp = {1 if a.ndim == 1 else int(np.prod(a.shape[1:])) for a in present}
    if len(ncomp) != 1:
        raise ValueError(f"cell field {fname!r}: blocks have different component counts {ncomp}")
    k = ncomp.pop()
    out = np.full((n_cells, k), np.nan, dtype=dtype)
    for i, a in enumerate(arrays):
        if a is None:
            continue
        if a.shape[0] != sizes[i]:
            raise ValueError(
                f"cell field {fname!r}, block {names[i]!r}: expected {sizes[i]} rows, "
                f"got {a.shape[0]}"
            )
        out[offsets[i] : offsets[i + 1]] = a.reshape(a.shape[0], k)
    return out[:, 0].copy() if k == 1 else out


@dataclass
class _Field:
    name: str
    center: str  # "Node" | "Cell"
    shape: tuple[int, ...]
    dtype: np.dtype
    h5path: str
    attr_type: str


@dataclass
class _Frame:
    index: int
    time: float
    fields: list[_Field] = field(default_factory=list)
    has_geometry: bool = False

    @property
    def filename(self) -> str:
        return f"frame_{self.index:06d}.h5"


def _number_type(dtype: np.dtype) -> tuple[str, int]:
    dtype = np.dtype(dtype)
    if dtype.kind == "f":
        return "Float", dtype.itemsize
    if dtype.kind == "i":
        return "Int", dtype.itemsize
    if dtype.kind == "u":
        return "UInt", dtype.itemsize
    raise TypeError(f"no XDMF number type for {dtype}")


def _data_item(shape, dtype, ref: str, indent: str) -> str:
    nt, prec = _number_type(dtype)
    dims = " ".join(str(int(s)) for s in shape)
    return (
        f'{indent}<DataItem Dimensions="{dims}" NumberType="{nt}" Precision="{prec}" '
        f'Format="HDF">{escape(ref)}</DataItem>\n'
    )
