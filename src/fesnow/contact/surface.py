"""Contact surfaces: exterior faces of solid blocks (rebuilt from the erosion mask), rigid facets, and the
per-face and per-node data the penalty rules need.

A :class:`Surface` is a list of outward quadrilaterals (global node ids, Abaqus face order so that
x_xi x x_eta points out of the body; a triangle is a quad whose last two nodes coincide) with, per face:

* ``area0``  reference area;
* ``kel``    element-stiffness penalty per unit area K A / V = K / depth of the solid element under the face
  (Pa/m; 0 for rigid facets): the element rule k = f K A^2 / V, written per unit area so that a node's
  spring is proportional to its tributary area and a uniform gap carries a uniform pressure;
* ``depth``  element depth V / A under the face (sqrt(A) for rigid facets), the scale of the largest
  penetration that still counts as contact and of the reported penetration ratio;
* ``offset`` contact offset along the normal: the distance from the face's nodes to the contact surface
  (0 for solids and rigid facets; for a shell face, from the node surface to the shell's top (SPOS) or
  bottom (SNEG) face, so h/2 for a mid-surface shell, and h or 0 with the section offset -0.5);
* ``side``   +1 for a shell's SPOS face, -1 for its SNEG face, 0 for solid faces and rigid facets;
* ``part``   index of the part the face belongs to (general contact pairs parts, not a part with itself);
* ``body``   index of the rigid body owning the face, -1 for deformable faces;

and per surface node: tributary area, the mean depth, per-area penalty and offset of its faces.

Shell parts (``ShellBlock``) give both faces of every element: SPOS (the node order, normal +n) and SNEG
(reversed, normal -n), each with its offset. Used as a master, the two-sided surface needs nothing more:
a slave node only sees the side whose normal opposes it. Used as a slave, a two-sided surface is split
into its sides (:meth:`Surface.sides`, one contact pair each), because a node's area vector would
otherwise sum to zero. A shell face's penalty per area is K / (longest diagonal) (LS-DYNA's shell rule),
its depth max(h, sqrt(A)).
:func:`exterior_faces` recomputes the faces of a block from its ``alive`` mask, so a surface can be
rebuilt when elements erode (:meth:`Surface.from_blocks` again).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from fesnow.elements.hex8_geometry import FACES


def exterior_faces(conn: np.ndarray, alive: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Faces of the live hexahedra ``conn`` (ne, 8) that belong to one live element only.

    Returns (faces (nf, 4) outward node order, element index (nf,), local face 0..5 (nf,)), sorted by
    element then local face (a deterministic order)."""
    conn = np.asarray(conn, np.int64)
    ne = conn.shape[0]
    if alive is None:
        live = np.arange(ne)
    else:
        live = np.nonzero(np.asarray(alive) != 0)[0]
    if live.size == 0:
        return np.zeros((0, 4), np.int64), np.zeros(0, np.int64), np.zeros(0, np.int64)
    f = conn[live][:, FACES].reshape(-1, 4)  # (nl*6, 4)
    key = np.sort(f, axis=1)
    _, inv, cnt = np.unique(key, axis=0, return_inverse=True, return_counts=True)
    once = cnt[inv.reshape(-1)] == 1
    idx = np.nonzero(once)[0]
    return (np.ascontiguousarray(f[idx]), live[idx // 6].astype(np.int64), (idx % 6).astype(np.int64))


def is_shell(block) -> bool:
    """A four-node shell block (``fesnow.elements.shell4.ShellBlock``)."""
    return getattr(block, "cell_type", None) == "quad" and hasattr(block, "section")


def shell_faces(block, X: np.ndarray):
    """Both contact faces of every element of a shell block: (faces (2 ne, 4), offset, depth, 1/diag, side),
    SPOS first (the element's node order) then SNEG (reversed). offset is the distance from the nodes to
    the shell's top face along +n (SPOS) or to its bottom face along -n (SNEG): e + h/2 and h/2 - e, e the
    mid-surface's position above the nodes (section offset included)."""
    conn = np.asarray(block.conn, np.int64)
    h = float(block.section.thickness)
    e = float(block.section.eccentricity)
    A = face_areas(conn, X)
    p = X[conn]
    diag = np.maximum(np.linalg.norm(p[:, 2] - p[:, 0], axis=1), np.linalg.norm(p[:, 3] - p[:, 1], axis=1))
    ne = conn.shape[0]
    faces = np.vstack([conn, conn[:, ::-1]])
    off = np.concatenate([np.full(ne, e + 0.5 * h), np.full(ne, 0.5 * h - e)])
    depth = np.tile(np.maximum(h, np.sqrt(A)), 2)
    inv_d = np.tile(1.0 / np.maximum(diag, 1e-300), 2)
    side = np.concatenate([np.ones(ne, np.int64), -np.ones(ne, np.int64)])
    return np.ascontiguousarray(faces), off, depth, inv_d, side


def _same_orientation(f, r) -> bool:
    """r is a cyclic rotation of f (the same face with the same normal)."""
    f, r = list(f), list(r)
    if r[0] not in f:
        return False
    k = f.index(r[0])
    return f[k:] + f[:k] == r


def face_areas(faces: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Areas of quads (nf, 4) at coordinates x: |d1 x d2| / 2 with the diagonals (exact for planar quads)."""
    if len(faces) == 0:
        return np.zeros(0)
    p = x[faces]
    d1 = p[:, 2] - p[:, 0]
    d2 = p[:, 3] - p[:, 1]
    return 0.5 * np.linalg.norm(np.cross(d1, d2), axis=1)


def face_normals(faces: np.ndarray, x: np.ndarray) -> np.ndarray:
    p = x[faces]
    n = np.cross(p[:, 2] - p[:, 0], p[:, 3] - p[:, 1])
    return n / np.maximum(np.linalg.norm(n, axis=1), 1e-300)[:, None]


@dataclass
class Surface:
    name: str
    faces: np.ndarray  # (nf, 4) global node ids
    area0: np.ndarray
    kel: np.ndarray
    depth: np.ndarray
    offset: np.ndarray
    part: np.ndarray
    body: np.ndarray
    part_names: list = field(default_factory=list)
    side: np.ndarray | None = None  # per face: +1 shell SPOS, -1 shell SNEG, 0 otherwise (None: all 0)
    # per node
    nodes: np.ndarray | None = None
    node_area: np.ndarray | None = None
    node_depth: np.ndarray | None = None
    node_kel: np.ndarray | None = None
    node_part: np.ndarray | None = None
    node_body: np.ndarray | None = None
    node_offset: np.ndarray | None = None

    @property
    def nf(self) -> int:
        return self.faces.shape[0]

    def finish(self) -> "Surface":
        """Per-node data: tributary area (a quarter of each face), mean depth and penalty of its faces."""
        f = self.faces
        if self.side is None:
            self.side = np.zeros(len(f), np.int64)
        nodes, inv = np.unique(f.reshape(-1), return_inverse=True)
        inv = inv.reshape(f.shape)
        nn = nodes.size
        area = np.zeros(nn)
        depth = np.zeros(nn)
        kel = np.zeros(nn)
        off = np.zeros(nn)
        cnt = np.zeros(nn)
        for a in range(4):
            # a triangle (last node repeated) gives its repeated node two quarters: a third each is
            # closer, but the sum stays the face area
            np.add.at(area, inv[:, a], 0.25 * self.area0)
            np.add.at(depth, inv[:, a], self.depth)
            np.add.at(kel, inv[:, a], self.kel)
            np.add.at(off, inv[:, a], self.offset)
            np.add.at(cnt, inv[:, a], 1.0)
        self.nodes = nodes.astype(np.int64)
        self.node_area = area
        self.node_depth = depth / np.maximum(cnt, 1.0)
        self.node_kel = kel / np.maximum(cnt, 1.0)
        self.node_offset = off / np.maximum(cnt, 1.0)
        part = np.full(nn, -1, np.int64)
        body = np.full(nn, -1, np.int64)
        for a in range(4):
            part[inv[:, a]] = self.part
            body[inv[:, a]] = self.body
        self.node_part = part
        self.node_body = body
        return self

    # --- construction ---------------------------------------------------------------------------
    @staticmethod
    def from_blocks(name: str, model, block_ids, bulk_moduli, part_index, alive=None,
                    restrict_faces: np.ndarray | None = None) -> "Surface":
        """Exterior faces of the given blocks (each separately: two blocks sharing nodes are tied
        parts, and the faces between them are not exterior of either... but they are of each block;
        pass restrict_faces, a (k, 4) list of mesh faces, to keep only those).

        ``bulk_moduli[i]`` is the small-strain bulk modulus of block ``block_ids[i]``;
        ``part_index[i]`` its part number; ``alive[i]`` its erosion mask (None: all alive)."""
        fl, kl, dl, pl, ol, sl = [], [], [], [], [], []
        for i, bi in enumerate(block_ids):
            b = model.blocks[bi]
            if is_shell(b):  # both faces of every element, offset to the shell's top / bottom face
                faces, off, depth, inv_d, side = shell_faces(b, model.X)
                if restrict_faces is not None and len(faces):
                    want = {}
                    for r in np.asarray(restrict_faces).tolist():
                        want.setdefault(tuple(sorted(r)), []).append(r)
                    keep = np.array([any(_same_orientation(f, r) for r in want.get(tuple(sorted(f)), ()))
                                     for f in faces.tolist()], bool)
                    faces, off, depth, inv_d, side = faces[keep], off[keep], depth[keep], inv_d[keep], side[keep]
                fl.append(faces)
                kl.append(bulk_moduli[i] * inv_d)
                dl.append(depth)
                pl.append(np.full(len(faces), part_index[i], np.int64))
                ol.append(off)
                sl.append(side)
                continue
            faces, el, _ = exterior_faces(b.conn, None if alive is None else alive[i])
            if restrict_faces is not None and len(faces):
                want = {tuple(sorted(r)) for r in np.asarray(restrict_faces).tolist()}
                keep = np.array([tuple(sorted(r)) in want for r in faces.tolist()], bool)
                faces, el = faces[keep], el[keep]
            A = face_areas(faces, model.X)
            V = b.V0[el]
            fl.append(faces)
            kl.append(bulk_moduli[i] * A / V)
            dl.append(V / np.maximum(A, 1e-300))
            pl.append(np.full(len(faces), part_index[i], np.int64))
            ol.append(np.zeros(len(faces)))
            sl.append(np.zeros(len(faces), np.int64))
        faces = np.concatenate(fl) if fl else np.zeros((0, 4), np.int64)
        A = face_areas(faces, model.X)
        nf = len(faces)
        srf = Surface(name, faces.astype(np.int64), A, np.concatenate(kl) if kl else np.zeros(0),
                      np.concatenate(dl) if dl else np.zeros(0), np.concatenate(ol) if ol else np.zeros(0),
                      np.concatenate(pl) if pl else np.zeros(0, np.int64),
                      np.full(nf, -1, np.int64),
                      side=np.concatenate(sl) if sl else np.zeros(0, np.int64)).finish()
        srf.source = (model, list(block_ids), list(bulk_moduli), list(part_index), restrict_faces)
        srf.built_sig = tuple(int(model.blocks[bi].ne if alive is None else np.count_nonzero(alive[i]))
                              for i, bi in enumerate(block_ids))
        return srf

    @staticmethod
    def from_particles(name: str, block, bulk_modulus: float, part_index: int) -> "Surface":
        """The material points of an MPM block as slave nodes without faces, each a cube of its volume:
        tributary area V^(2/3), depth V^(1/3), K / depth, contact offset half the side (docs/mpm.md). The contact kernels give a
        slave without faces the area depth^2, facing every master."""
        V = np.asarray(block.V0, float)
        n = V.size
        srf = Surface(name, np.zeros((0, 4), np.int64), np.zeros(0), np.zeros(0), np.zeros(0), np.zeros(0),
                      np.zeros(0, np.int64), np.zeros(0, np.int64), side=np.zeros(0, np.int64))
        srf.nodes = np.asarray(block.conn[:, 0], np.int64)
        srf.node_area = V ** (2.0 / 3.0)
        srf.node_depth = V ** (1.0 / 3.0)
        srf.node_kel = bulk_modulus / srf.node_depth
        srf.node_offset = 0.5 * srf.node_depth  # contact on the cube's face, not at its centre
        srf.node_part = np.full(n, part_index, np.int64)
        srf.node_body = np.full(n, -1, np.int64)
        return srf

    # --- erosion --------------------------------------------------------------------------------
    source = None  #: (model, block ids, bulk moduli, part indices, restrict_faces) of a solid surface
    built_sig = None  #: live elements per source block when the faces were extracted

    def alive_signature(self, state) -> tuple | None:
        """Number of live elements in each source block (None for a surface without blocks)."""
        if self.source is None:
            return None
        return tuple(int(np.count_nonzero(state.blocks[bi]["alive"])) for bi in self.source[1])

    @property
    def two_sided(self) -> bool:
        """Holds both faces (SPOS and SNEG) of shell elements."""
        return self.side is not None and bool((self.side > 0).any() and (self.side < 0).any())

    def sides(self) -> list[tuple[str, "Surface"]]:
        """The surface as slave surfaces of one orientation each: [("", self)] for a solid, rigid or
        one-sided surface; [("_spos", SPOS faces and any solid faces), ("_sneg", SNEG faces)] for a
        two-sided shell surface."""
        if not self.two_sided:
            return [("", self)]
        return [("_spos", self.subset(self.side >= 0)), ("_sneg", self.subset(self.side < 0))]

    def rebuilt(self, state) -> "Surface":
        """The same surface recomputed from the blocks' current ``alive`` masks (faces exposed by eroded
        elements join it, faces of eroded elements leave it)."""
        model, bl, K, parts, restrict = self.source
        return Surface.from_blocks(self.name, model, bl, K, parts, alive=[state.blocks[bi]["alive"] for bi in bl],
                                   restrict_faces=restrict)

    @staticmethod
    def from_facets(name: str, faces: np.ndarray, X: np.ndarray, part: int, body: int) -> "Surface":
        faces = np.asarray(faces, np.int64)
        if faces.shape[1] == 3:
            faces = np.column_stack([faces, faces[:, 2]])
        A = face_areas(faces, X)
        nf = len(faces)
        return Surface(name, faces, A, np.zeros(nf), np.sqrt(A), np.zeros(nf), np.full(nf, part, np.int64),
                       np.full(nf, body, np.int64)).finish()

    @staticmethod
    def merge(name: str, surfaces: list["Surface"]) -> "Surface":
        cat = (lambda k: np.concatenate([getattr(s, k) for s in surfaces]))
        for x in surfaces:
            if x.side is None:
                x.side = np.zeros(x.nf, np.int64)
        s = Surface(name, cat("faces"), cat("area0"), cat("kel"), cat("depth"), cat("offset"), cat("part"),
                    cat("body"), side=cat("side"))
        return s.finish()

    def subset(self, mask: np.ndarray, name: str | None = None) -> "Surface":
        side = np.zeros(self.nf, np.int64) if self.side is None else self.side
        out = Surface(name or self.name, self.faces[mask], self.area0[mask], self.kel[mask], self.depth[mask],
                      self.offset[mask], self.part[mask], self.body[mask], list(self.part_names),
                      side=side[mask]).finish()
        out.source, out.built_sig = None, None
        return out


def grid_facets(origin, size, divisions, normal_axis: int = 2, flip: bool = False):
    """A rectangle of R3D4 facets: nodes (n, 3) and faces (nf, 4), in the plane x[normal_axis] =
    origin[normal_axis], spanning ``size`` = (a, b) along the two other axes (cyclic order), outward normal
    +axis (or -axis with ``flip``)."""
    ax = normal_axis
    a1, a2 = (ax + 1) % 3, (ax + 2) % 3
    na, nb = int(divisions[0]), int(divisions[1])
    ca = origin[a1] + np.linspace(0.0, size[0], na + 1)
    cb = origin[a2] + np.linspace(0.0, size[1], nb + 1)
    B, A = np.meshgrid(cb, ca, indexing="ij")
    X = np.zeros((A.size, 3))
    X[:, a1] = A.ravel()
    X[:, a2] = B.ravel()
    X[:, ax] = origin[ax]
    j, i = np.meshgrid(np.arange(nb), np.arange(na), indexing="ij")
    i, j = i.ravel(), j.ravel()
    nid = (lambda i, j: j * (na + 1) + i)
    faces = np.column_stack([nid(i, j), nid(i + 1, j), nid(i + 1, j + 1), nid(i, j + 1)]).astype(np.int64)
    if flip:
        faces = faces[:, ::-1].copy()
    return X, faces
