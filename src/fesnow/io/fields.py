"""Time series of mesh fields as XDMF 3 + HDF5 (opened by ParaView), written crash-safely.

Layout on disk for ``FieldWriter(out_dir, "fields", ...)``::

    out_dir/fields.xdmf                   the index, rewritten atomically after every frame
    out_dir/fields_fields/mesh.h5         written once: /points (nn,3) f8, /topology, /block_id,
                                          /blocks/<i>/connectivity (+ attrs cell_type, name)
    out_dir/fields_fields/frame_000000.h5 one file per frame, written through atomic_path:
                                          attrs time, index; /point/<name>, /cell/<name>,
                                          optionally /geometry (current coordinates)

XDMF layout (chosen because ParaView's XDMF readers, VTK's ``vtkXdmfReader`` and meshio's
``TimeSeriesReader`` all read it): one ``Grid CollectionType="Temporal"`` holding one
``Grid GridType="Uniform"`` per frame, each with ``<Time Value=...>``, the reference geometry
(``mesh.h5:/points``) or the frame's current coordinates, and one topology holding every cell
block. With a single cell type the topology is that type (``Hexahedron``...); with several it is
``TopologyType="Mixed"`` (XDMF cell codes: Polyline 2 (+ node count), Triangle 4,
Quadrilateral 5, Hexahedron 9). Cells are numbered block after block. Every frame carries the
integer cell attribute ``block_id`` (index into the block list; block names are in ``mesh.h5``
and in a comment of the ``.xdmf``) so ParaView's *Threshold* isolates a part (tread, snow...).

Fields
------
* ``point_data``: ``{name: (nn,) | (nn,3) | (nn,6) | (nn,9)}``. Pass the displacement as
  ``"displacement"`` so ParaView's *Warp By Vector* (on the reference geometry) shows the deformed
  shape. ``current_coords=True`` instead writes ``points + displacement`` as each frame's geometry
  (then do not warp again).
* ``cell_data``: ``{name: per_block}`` where ``per_block`` is a dict ``{block_name: (ne_b,) |
  (ne_b,k)}`` (block names: the cell-type keys when ``cells`` is a dict), a list aligned with the
  blocks (``None`` for a block without the field), or one array over all cells in block order.
  Blocks lacking a field are filled with NaN (cell fields are stored as floats).
* Attribute types by component count: 1 Scalar, 3 Vector, 6 Tensor6, 9 Tensor (row-major), any
  other k Matrix.
* **Tensor6 order.** fesnow passes symmetric tensors in Voigt order (11, 22, 33, 12, 23, 13). The
  XDMF ``Tensor6`` order is (xx, xy, xz, yy, yz, zz) — the order VTK's XDMF readers expand into a
  full 3x3 tensor — so the writer stores columns ``[0, 3, 5, 1, 4, 2]`` of the Voigt array.
  :func:`read_frame` undoes this. (For VTU files, :func:`write_vtu` keeps Voigt order: VTK's own
  6-component symmetric tensor order is XX, YY, ZZ, XY, YZ, XZ, which *is* fesnow's Voigt order.)

Crash safety and resume
-----------------------
A frame file appears under its final name only when complete; the ``.xdmf`` is replaced
atomically after each frame and only lists complete frames. :meth:`FieldWriter.reopen` rebuilds
the series from the frame files on disk (a frame finished just before a crash but not yet indexed
is recovered), drops frames after ``resume_time`` and continues the numbering.
"""

from __future__ import annotations

import os
import re
import warnings
from collections.abc import Mapping
from pathlib import Path
from typing import Any
from xml.sax.saxutils import escape, quoteattr

import h5py
import numpy as np

from .atomic import atomic_path, atomic_write_text
from .field_layout import (CELL_TYPES, VOIGT_TO_XDMF_TENSOR6, XDMF_TENSOR6_TO_VOIGT, _attribute_type, _cell_array,
                           _data_item, _Field, _Frame, _mixed_topology, _normalise_blocks)

__all__ = [
    "FieldWriter",
    "read_frame",
    "read_mesh_file",
    "VOIGT_TO_XDMF_TENSOR6",
    "XDMF_TENSOR6_TO_VOIGT",
    "CELL_TYPES",
]

_FRAME_RE = re.compile(r"^frame_(\d{6,})\.h5$")
_FORMAT_VERSION = 1


class FieldWriter:
    """Write a time series of point and cell fields as XDMF 3 + HDF5 (see module docstring).

    Parameters
    ----------
    out_dir, name:
        the index is ``out_dir/<name>.xdmf``, the data ``out_dir/<name>_fields/``.
    points:
        (nn, 3) reference coordinates (2-D points are padded with z = 0).
    cells:
        ``{cell_type: conn}`` or a sequence of ``(cell_type, conn[, name])`` (``ImportedMesh.blocks``
        fits), 0-based. Types: hexahedron, quad, triangle, line (and tetra).
    current_coords:
        also write ``points + point_data["displacement"]`` as each frame's geometry.
    dtype:
        storage type of the fields (float64 default; float32 halves the files). Geometry is
        always float64.
    compression:
        h5py compression for field datasets (``None``, ``"gzip"``, ``"lzf"``).

    A new writer removes the frame files of an earlier series with the same name; use
    :meth:`reopen` to continue one.
    """

    def __init__(
        self,
        out_dir: str | os.PathLike,
        name: str,
        points: np.ndarray,
        cells,
        *,
        current_coords: bool = False,
        dtype=np.float64,
        compression: str | None = None,
        _reopen: bool = False,
    ):
        self.out_dir = Path(out_dir)
        self.name = str(name)
        if not self.name or "/" in self.name or os.sep in self.name or ":" in self.name:
            raise ValueError(f"invalid series name {name!r}")
        self.xdmf_path = self.out_dir / f"{self.name}.xdmf"
        self.data_dir = self.out_dir / f"{self.name}_fields"
        self.mesh_path = self.data_dir / "mesh.h5"
        self.current_coords = bool(current_coords)
        self.dtype = np.dtype(dtype)
        if self.dtype.kind != "f":
            raise ValueError(f"dtype must be a float type, got {self.dtype}")
        self.compression = compression
        pts = np.asarray(points, dtype=np.float64)
        if pts.ndim != 2 or pts.shape[1] not in (2, 3):
            raise ValueError(f"points must be (nn, 3), got {pts.shape}")
        if pts.shape[1] == 2:
            pts = np.hstack([pts, np.zeros((pts.shape[0], 1))])
        self.points = np.ascontiguousarray(pts)
        self.blocks = _normalise_blocks(cells)
        nn = self.points.shape[0]
        for ct, conn, bname in self.blocks:
            if conn.size and (conn.min() < 0 or conn.max() >= nn):
                raise ValueError(f"block {bname!r}: connectivity refers to nodes outside 0..{nn - 1}")
        self.block_sizes = [conn.shape[0] for _, conn, _ in self.blocks]
        self.block_offsets = np.concatenate([[0], np.cumsum(self.block_sizes)]).astype(np.int64)
        self.n_cells = int(self.block_offsets[-1])
        # length of the XDMF Mixed topology array (Polyline cells carry a node count)
        self._topology_len = sum(
            conn.shape[0] * (conn.shape[1] + (2 if ct == "line" else 1)) for ct, conn, _ in self.blocks
        )
        self.frames: list[_Frame] = []
        self._closed = False
        if not _reopen:
            self.data_dir.mkdir(parents=True, exist_ok=True)
            for f in self.data_dir.iterdir():
                if _FRAME_RE.match(f.name):
                    f.unlink()
            self._write_mesh()
            self._write_xdmf()

    # ------------------------------------------------------------------ mesh
    @property
    def _single_type(self) -> str | None:
        types = {ct for ct, _, _ in self.blocks}
        return types.pop() if len(types) == 1 else None

    def _write_mesh(self) -> None:
        with atomic_path(self.mesh_path) as tmp:
            with h5py.File(tmp, "w") as f:
                f.attrs["format"] = "fesnow-fields"
                f.attrs["format_version"] = _FORMAT_VERSION
                f.attrs["current_coords"] = self.current_coords
                f.attrs["dtype"] = self.dtype.str
                f.attrs["compression"] = self.compression or ""
                f.create_dataset("points", data=self.points)
                st = self._single_type
                if st is None:
                    f.create_dataset("topology", data=_mixed_topology(self.blocks))
                else:
                    f.create_dataset("topology", data=np.concatenate([c for _, c, _ in self.blocks]))
                f.create_dataset(
                    "block_id",
                    data=np.repeat(np.arange(len(self.blocks), dtype=np.int32), self.block_sizes),
                )
                g = f.create_group("blocks")
                for i, (ct, conn, bname) in enumerate(self.blocks):
                    d = g.create_dataset(str(i), data=conn)
                    d.attrs["cell_type"] = ct
                    d.attrs["name"] = bname

    # ------------------------------------------------------------------ data
    def _cell_array(self, fname: str, value) -> np.ndarray:
        return _cell_array(fname, value, [b[2] for b in self.blocks], self.block_sizes, self.dtype)

    @staticmethod
    def _prepare(fname: str, a: np.ndarray, n: int, what: str, dtype) -> np.ndarray:
        a = np.asarray(a)
        if a.shape[0] != n:
            raise ValueError(f"{what} field {fname!r}: expected {n} rows, got shape {a.shape}")
        if a.ndim > 2:
            a = a.reshape(n, -1)
        if a.ndim == 2 and a.shape[1] == 1:
            a = a[:, 0]
        if a.ndim == 2 and a.shape[1] == 6:
            a = a[:, VOIGT_TO_XDMF_TENSOR6]
        return np.ascontiguousarray(a, dtype=dtype)

    def write(
        self,
        time: float,
        point_data: Mapping[str, np.ndarray] | None = None,
        cell_data: Mapping[str, Any] | None = None,
        *,
        coords: np.ndarray | None = None,
    ) -> Path:
        """Write one frame and update the index; returns the frame file path.

        ``time`` must not decrease; a frame at the same time as the last one replaces it.
        ``coords`` overrides the current coordinates written when ``current_coords=True``.
        """
        if self._closed:
            raise RuntimeError("FieldWriter is closed")
        time = float(time)
        if not np.isfinite(time):
            raise ValueError(f"frame time must be finite, got {time}")
        point_data = dict(point_data or {})
        cell_data = dict(cell_data or {})
        if "block_id" in cell_data:
            raise ValueError("'block_id' is a reserved cell field name")
        for k in (*point_data, *cell_data):
            if not isinstance(k, str) or not k or "/" in k:
                raise ValueError(f"invalid field name {k!r}")
        nn = self.points.shape[0]
        index = len(self.frames)
        if self.frames:
            last = self.frames[-1]
            tol = 1e-12 * max(1.0, abs(last.time))
            if time < last.time - tol:
                raise ValueError(f"frame time {time} is before the last frame's time {last.time}")
            if abs(time - last.time) <= tol:
                index = last.index  # replace it
        pdata = {k: self._prepare(k, v, nn, "point", self.dtype) for k, v in point_data.items()}
        cdata = {k: self._prepare(k, self._cell_array(k, v), self.n_cells, "cell", self.dtype)
                 for k, v in cell_data.items()}
        geom = None
        if self.current_coords or coords is not None:
            if coords is None:
                if "displacement" not in point_data:
                    raise ValueError("current_coords=True needs point_data['displacement'] or coords")
                u = np.asarray(point_data["displacement"], dtype=np.float64)
                if u.shape != self.points.shape:
                    raise ValueError(f"displacement must be (nn, 3), got {u.shape}")
                geom = self.points + u
            else:
                geom = np.asarray(coords, dtype=np.float64)
                if geom.shape != self.points.shape:
                    raise ValueError(f"coords must be {self.points.shape}, got {geom.shape}")
        frame = _Frame(index=index, time=time, has_geometry=geom is not None)
        path = self.data_dir / frame.filename
        kw = {"compression": self.compression} if self.compression else {}
        with atomic_path(path) as tmp:
            with h5py.File(tmp, "w") as f:
                f.attrs["time"] = time
                f.attrs["index"] = index
                f.attrs["tensor6_order"] = "xx,xy,xz,yy,yz,zz"
                if geom is not None:
                    f.create_dataset("geometry", data=geom)
                for center, group, data in (("Node", "point", pdata), ("Cell", "cell", cdata)):
                    for k, a in data.items():
                        d = f.create_dataset(f"{group}/{k}", data=a, **kw)
                        ncomp = 1 if a.ndim == 1 else a.shape[1]
                        d.attrs["attribute_type"] = _attribute_type(ncomp)
                        frame.fields.append(
                            _Field(k, center, a.shape, a.dtype, f"/{group}/{k}", _attribute_type(ncomp))
                        )
        if index < len(self.frames):
            self.frames[index] = frame
        else:
            self.frames.append(frame)
        self._write_xdmf()
        return path

    # ------------------------------------------------------------------ index
    def _write_xdmf(self) -> None:
        atomic_write_text(self.xdmf_path, self.xdmf_text())

    def xdmf_text(self) -> str:
        """The XDMF index for the frames written so far."""
        rel = f"{self.name}_fields"
        nn = self.points.shape[0]
        st = self._single_type
        topo_len = self._topology_len
        lines = [
            '<?xml version="1.0" encoding="utf-8"?>\n',
            '<Xdmf xmlns:xi="http://www.w3.org/2001/XInclude" Version="3.0">\n',
            "  <Domain>\n",
            "    <!-- fesnow FieldWriter; block_id: "
            + ", ".join(f"{i}={escape(b[2]).replace('--', '- -')}" for i, b in enumerate(self.blocks))
            + " -->\n",
            f'    <Grid Name={quoteattr(self.name)} GridType="Collection" CollectionType="Temporal">\n',
        ]
        for fr in self.frames:
            ff = f"{rel}/{fr.filename}"
            mesh = f"{rel}/mesh.h5"
            ind = "        "
            lines.append(f'      <Grid Name="frame_{fr.index:06d}" GridType="Uniform">\n')
            lines.append(f'        <Time Value="{fr.time!r}"/>\n')
            if st is None:
                lines.append(
                    f'        <Topology TopologyType="Mixed" NumberOfElements="{self.n_cells}">\n'
                )
                lines.append(_data_item((topo_len,), np.int64, f"{mesh}:/topology", ind + "  "))
            else:
                npc, _, tname = CELL_TYPES[st]
                extra = f' NodesPerElement="{npc}"' if st in ("line", "vertex") else ""
                lines.append(
                    f'        <Topology TopologyType="{tname}" NumberOfElements="{self.n_cells}"{extra}>\n'
                )
                lines.append(_data_item((self.n_cells, npc), np.int64, f"{mesh}:/topology", ind + "  "))
            lines.append("        </Topology>\n")
            lines.append('        <Geometry GeometryType="XYZ">\n')
            gref = f"{ff}:/geometry" if fr.has_geometry else f"{mesh}:/points"
            lines.append(_data_item((nn, 3), np.float64, gref, ind + "  "))
            lines.append("        </Geometry>\n")
            lines.append('        <Attribute Name="block_id" AttributeType="Scalar" Center="Cell">\n')
            lines.append(_data_item((self.n_cells,), np.int32, f"{mesh}:/block_id", ind + "  "))
            lines.append("        </Attribute>\n")
            for fd in fr.fields:
                lines.append(
                    f"        <Attribute Name={quoteattr(fd.name)} AttributeType=\"{fd.attr_type}\" "
                    f'Center="{fd.center}">\n'
                )
                lines.append(_data_item(fd.shape, fd.dtype, f"{ff}:{fd.h5path}", ind + "  "))
                lines.append("        </Attribute>\n")
            lines.append("      </Grid>\n")
        lines += ["    </Grid>\n", "  </Domain>\n", "</Xdmf>\n"]
        return "".join(lines)

    # ------------------------------------------------------------------ resume
    @classmethod
    def reopen(
        cls, out_dir: str | os.PathLike, name: str, resume_time: float | None = None
    ) -> FieldWriter:
        """Continue the series ``out_dir/<name>.xdmf`` of an interrupted or finished run.

        The mesh and settings come from ``mesh.h5``. Every complete frame file is read back (a
        frame finished but not yet indexed when the run died is kept); frames with
        ``time > resume_time`` are dropped (index rewritten first, then their files removed).
        New frames continue the numbering. ``resume_time=None`` keeps all frames.
        """
        data_dir = Path(out_dir) / f"{name}_fields"
        mesh_path = data_dir / "mesh.h5"
        if not mesh_path.exists():
            raise FileNotFoundError(f"cannot reopen field series {name!r}: {mesh_path} not found")
        with h5py.File(mesh_path, "r") as f:
            points = f["points"][...]
            g = f["blocks"]
            blocks = [
                (str(g[k].attrs["cell_type"]), g[k][...], str(g[k].attrs["name"]))
                for k in sorted(g, key=int)
            ]
            current = bool(f.attrs["current_coords"])
            dtype = np.dtype(str(f.attrs["dtype"]))
            comp = str(f.attrs.get("compression", "")) or None
        self = cls(
            out_dir, name, points, blocks, current_coords=current, dtype=dtype, compression=comp,
            _reopen=True,
        )
        # stale temporaries of any earlier process
        for f in data_dir.iterdir():
            if f.name.startswith(".frame_") and ".tmp-" in f.name:
                f.unlink()
        found: list[_Frame] = []
        for f in sorted(data_dir.iterdir()):
            if not _FRAME_RE.match(f.name):
                continue
            try:
                found.append(_scan_frame(f))
            except (OSError, KeyError) as e:  # not expected: frames appear atomically
                warnings.warn(f"skipping unreadable field frame {f}: {e}", stacklevel=2)
        found.sort(key=lambda fr: fr.index)
        keep: list[_Frame] = []
        drop: list[_Frame] = []
        for fr in found:
            ok = fr.index == len(keep) and (not keep or fr.time > keep[-1].time)
            if resume_time is not None:
                ok = ok and fr.time <= float(resume_time) + 1e-12 * max(1.0, abs(float(resume_time)))
            (keep if ok and not drop else drop).append(fr)
        self.frames = keep
        self._write_xdmf()
        for fr in drop:
            (data_dir / fr.filename).unlink(missing_ok=True)
        return self

    def close(self) -> None:
        """Finish the series (the index is already up to date after every frame)."""
        if not self._closed:
            self._write_xdmf()
            self._closed = True

    def __enter__(self) -> FieldWriter:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    @property
    def times(self) -> np.ndarray:
        return np.array([fr.time for fr in self.frames])

    def frame_paths(self) -> list[Path]:
        return [self.data_dir / fr.filename for fr in self.frames]


def _scan_frame(path: Path) -> _Frame:
    with h5py.File(path, "r") as f:
        fr = _Frame(index=int(f.attrs["index"]), time=float(f.attrs["time"]))
        fr.has_geometry = "geometry" in f
        for group, center in (("point", "Node"), ("cell", "Cell")):
            if group not in f:
                continue
            for k, d in f[group].items():
                fr.fields.append(
                    _Field(k, center, d.shape, d.dtype, f"/{group}/{k}", str(d.attrs["attribute_type"]))
                )
    if path.name != fr.filename:
        raise KeyError(f"frame index attribute {fr.index} does not match the file name")
    return fr


def read_frame(path: str | os.PathLike, voigt: bool = True):
    """Read one frame file: ``(time, point_data, cell_data)``.

    Cell fields are arrays over all cells in block order. With ``voigt=True`` Tensor6 fields are
    returned in fesnow Voigt order (11, 22, 33, 12, 23, 13), i.e. as they were passed to
    :meth:`FieldWriter.write`; ``voigt=False`` gives the stored XDMF order.
    """
    out: dict[str, dict[str, np.ndarray]] = {"point": {}, "cell": {}}
    with h5py.File(path, "r") as f:
        time = float(f.attrs["time"])
        for group in ("point", "cell"):
            if group not in f:
                continue
            for k, d in f[group].items():
                a = d[...]
                if voigt and d.attrs.get("attribute_type") == "Tensor6":
                    a = a[:, XDMF_TENSOR6_TO_VOIGT]
                out[group][k] = a
        if "geometry" in f:
            out["point"]["_geometry"] = f["geometry"][...]
    return time, out["point"], out["cell"]


def read_mesh_file(path: str | os.PathLike):
    """Read a series' ``mesh.h5``: ``(points, [(cell_type, conn, name), ...])``."""
    with h5py.File(path, "r") as f:
        points = f["points"][...]
        g = f["blocks"]
        blocks = [
            (str(g[k].attrs["cell_type"]), g[k][...], str(g[k].attrs["name"])) for k in sorted(g, key=int)
        ]
    return points, blocks
