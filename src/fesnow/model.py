"""Static model (built once) and dynamic state (changed by each step), both as struct-of-arrays.

Arrays are ordered element, then integration point, then tensor components. A block is one element
formulation with one material and parameter set; it declares its history width up front, so the
memory of a run is known before it starts (``Model.nbytes``).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from fesnow.chunks import n_chunks
from fesnow.elements import hex8_geometry as hexg
from fesnow.elements import hex8_kernels as hk
from fesnow.elements.hex8_kernels import OUT_WIDTH
from fesnow.elements.hourglass import Hourglass
from fesnow.elements.protocol import ExtraDofs, check_block
from fesnow.materials.base import WORK_SIZE, Law
from fesnow.names import FORMULATIONS, HOURGLASS_KINDS  # noqa: F401
from fesnow.protocols import implements


def von_mises(s: np.ndarray) -> np.ndarray:
    """Mises stress of Voigt stresses (..., 6)."""
    return np.sqrt(0.5 * ((s[..., 0] - s[..., 1]) ** 2 + (s[..., 1] - s[..., 2]) ** 2
                          + (s[..., 2] - s[..., 0]) ** 2) + 3.0 * (s[..., 3] ** 2 + s[..., 4] ** 2 + s[..., 5] ** 2))


@dataclass
class ElementBlock:
    name: str
    part: str
    formulation: str
    conn: np.ndarray  # (ne, 8) int64
    law: Law
    params: dict
    props: np.ndarray
    hourglass: Hourglass = field(default_factory=Hourglass)
    # reference operators (filled by prepare)
    V0: np.ndarray | None = None
    G: np.ndarray | None = None  # (ne, 8, 3) C3D8R
    gam: np.ndarray | None = None  # (ne, 4, 8) C3D8R
    dNdX: np.ndarray | None = None  # (ne, 8, 8, 3) C3D8
    dvol: np.ndarray | None = None  # (ne, 8) C3D8
    nodal_mass_w: np.ndarray | None = None  # (ne, 8) int N_a dV0
    hgk: np.ndarray | None = None
    hgc: np.ndarray | None = None
    mass_scale: np.ndarray | None = None  # (ne,) factor >= 1 on the element density
    # scatter CSR (unique nodes of the block and their (element, local node) lists)
    nodes: np.ndarray | None = None
    ptr: np.ndarray | None = None
    idx_e: np.ndarray | None = None
    idx_a: np.ndarray | None = None
    # per-chunk scratch (never reallocated during a run)
    scr: np.ndarray | None = None
    xs: np.ndarray | None = None
    hs: np.ndarray | None = None
    mw: np.ndarray | None = None
    out: np.ndarray | None = None

    @property
    def ne(self) -> int:
        return self.conn.shape[0]

    @property
    def nip(self) -> int:
        return 1 if self.formulation == "C3D8R" else 8

    @property
    def store_F(self) -> bool:
        """F is kept per point for laws with history (they need F at the start of the step) and for
        the F-bar element; a history-free one-point block derives it from u when asked."""
        return bool(self.law.history) or self.formulation != "C3D8R"

    @property
    def nhist(self) -> int:
        return max(1, len(self.law.history))

    def prepare(self, X: np.ndarray) -> None:
        full = self.formulation != "C3D8R"
        det = np.empty((self.ne, 8))
        if full:
            self.dNdX = np.empty((self.ne, 8, 8, 3))
        else:
            self.G = np.empty((self.ne, 8, 3))
            self.gam = np.empty((self.ne, 4, 8))
        chunk = 1 << 16  # bounded temporaries on large blocks (a snow bed of 10^6 elements)
        for s0 in range(0, self.ne, chunk):
            sl = slice(s0, min(s0 + chunk, self.ne))
            Xe = X[self.conn[sl]]
            r = hexg.reference_operators(Xe, full=full)
            det[sl] = r["det"]
            bad = np.nonzero((r["det"] <= 0).any(axis=1))[0]
            if bad.size:
                b0 = s0 + int(bad[0])
                nbad = int(hexg.check_orientation(X[self.conn]).size)
                raise ValueError(f"block {self.name!r}: {nbad} element(s) with non-positive Jacobian "
                                 f"(first: element {b0} of the block, nodes {self.conn[b0].tolist()}); "
                                 "check the node order (Abaqus C3D8: bottom face counter-clockwise, then top)")
            if full:
                self.dNdX[sl] = r["dNdX"]
            else:
                self.G[sl] = r["G"]
                self.gam[sl] = hexg.hourglass_vectors(Xe, r["G"])
        N = np.prod(1.0 + hexg.GAUSS[:, None, :] * hexg.XI[None, :, :], axis=2) / 8.0  # (8g, 8a)
        self.nodal_mass_w = det @ N
        self.V0 = det.sum(axis=1)
        if full:
            self.dvol = det
        K, Gmod = self.law.moduli(self.params)
        rho = self.props[0]
        c = np.sqrt((K + 4.0 * Gmod / 3.0) / rho)
        hg = self.hourglass
        if self.formulation == "C3D8R" and hg.kind in ("stiffness", "combined"):
            self.hgk = hg.coefficient * Gmod * (self.G ** 2).sum(axis=(1, 2)) * self.V0 / 3.0
        else:
            self.hgk = np.zeros(self.ne)
        if self.formulation == "C3D8R" and hg.kind in ("viscous", "combined"):
            self.hgc = hg.viscous_coefficient * rho * c * self.V0 ** (2.0 / 3.0)
        else:
            self.hgc = np.zeros(self.ne)
        self.mass_scale = np.ones(self.ne)
        # CSR of node -> (element, local node)
        flat = self.conn.reshape(-1)
        order = np.argsort(flat, kind="stable")
        nodes, counts = np.unique(flat[order], return_counts=True)
        self.nodes = nodes.astype(np.int32)
        self.ptr = np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)
        self.idx_e = (order // 8).astype(np.int32)
        self.idx_a = (order % 8).astype(np.int8)
        self.conn = np.ascontiguousarray(self.conn, dtype=np.int32)
        nch = n_chunks(self.ne)
        self.scr = np.zeros((nch, 5, 3, 3))
        self.hs = np.zeros((nch, 3, max(6, self.nhist)))
        self.xs = np.zeros((nch, 4, 8, 3))
        self.mw = np.zeros((nch, WORK_SIZE))
        self.out = np.zeros((nch, OUT_WIDTH))

    # --- the block interface the solver uses (shell and other blocks implement the same) --------
    cell_type = "hexahedron"
    nodes_per_element = 8

    def element_mass(self) -> np.ndarray:
        return self.props[0] * self.V0

    def add_mass(self, m: np.ndarray) -> None:
        """Add this block's row-sum lumped mass (with mass scaling) to the nodal masses m."""
        np.add.at(m, self.conn.reshape(-1), (self.props[0] * self.mass_scale[:, None] * self.nodal_mass_w).reshape(-1))

    def compute(self, bs: dict, X, u, v, buf: int, dt: float, b1: float, b2: float) -> None:
        """Element forces at the current state into bs["fe"], one row per chunk into self.out."""
        F, h = bs["F"], bs["hist"]
        o, n = buf, 1 - buf
        if self.formulation == "C3D8R":
            hk.hex8r_forces(self.conn, bs["alive"], u, v, self.G, self.gam, self.V0, self.law.law_id, self.props,
                            self.store_F, F[o], F[n], h[o], h[n], bs["sig"], bs["fe"], bs["dte"], bs["eint"], self.hgk, self.hgc,
                            b1, b2, self.mass_scale, dt, self.scr, self.xs, self.hs, self.mw, self.out)
        else:
            hk.hex8f_forces(self.conn, bs["alive"], u, v, self.dNdX, self.dvol, self.V0, self.law.law_id, self.props,
                            F[o], F[n], h[o], h[n], bs["sig"], bs["fe"], bs["dte"], bs["eint"],
                            b1, b2, self.mass_scale, dt, self.scr, self.xs, self.mw, self.out)

    def deformation_gradient(self, bs: dict, buf: int, u: np.ndarray) -> np.ndarray:
        """F per element and point (ne, nip, 3, 3): stored, or from u for history-free C3D8R."""
        if self.store_F:
            return bs["F"][buf]
        return (np.eye(3) + np.einsum("eai,eaj->eij", u[self.conn], self.G))[:, None]

    def cell_fields(self, bs: dict, buf: int, u: np.ndarray) -> dict[str, np.ndarray]:
        """Element-averaged output fields of the block (Voigt stresses, Mises, pressure, J, history)."""
        sig = bs["sig"].mean(axis=1)
        out = {"stress": sig, "mises": von_mises(sig), "pressure": -sig[:, :3].mean(axis=1),
               "jacobian": np.linalg.det(self.deformation_gradient(bs, buf, u)).mean(axis=1)}
        h = bs["hist"][buf].mean(axis=1)
        for k, name in enumerate(self.law.history):
            out[name] = h[:, k]
        return out

    def state_nbytes(self) -> int:
        ne, nip, nh = self.ne, self.nip, self.nhist
        nF = ne if self.store_F else 1
        nH = ne if self.law.history else 1
        return 8 * (2 * nF * nip * 9 + 2 * nH * nip * nh + ne * (nip * 6 + 8 * 3 + 2)) + ne

    def state_arrays(self) -> dict[str, np.ndarray]:
        """Fresh dynamic state of the block (double-buffered F and history)."""
        ne, nip, nh = self.ne, self.nip, self.nhist
        F = np.zeros((2, ne if self.store_F else 1, nip, 3, 3))
        F[:, :, :, 0, 0] = F[:, :, :, 1, 1] = F[:, :, :, 2, 2] = 1.0
        h = np.zeros((2, ne if self.law.history else 1, nip, nh))
        if self.law.history:
            h[:] = self.law.history_init(self.props)
        return {"F": F, "hist": h, "sig": np.zeros((ne, nip, 6)), "fe": np.zeros((ne, 8, 3)),
                "dte": np.full(ne, np.inf), "alive": np.ones(ne, np.uint8), "eint": np.zeros(ne)}


@dataclass
class Model:
    X: np.ndarray  # (nn, 3) reference coordinates
    blocks: list[ElementBlock]
    node_sets: dict[str, np.ndarray] = field(default_factory=dict)
    element_sets: dict[str, tuple[int, np.ndarray]] = field(default_factory=dict)  # name -> (block, ids)
    surfaces: dict[str, np.ndarray] = field(default_factory=dict)  # name -> (nf, 4) node ids, outward
    #: rigid facets (R3D4/R3D3 as quads with the last node repeated) by name; their nodes belong to no
    #: element, carry no mass and are always driven by a rigid body (fesnow.rigid)
    facets: dict[str, np.ndarray] = field(default_factory=dict)
    #: the shells' rotational nodes (``elements.shell4.RotationalNodes``), set by ``prepare``; None without shells
    rotations: object = None

    @property
    def nn(self) -> int:
        return self.X.shape[0]

    def prepare(self) -> None:
        for b in self.blocks:
            check_block(b)  # the element interface (fesnow.elements.protocol)
            b.prepare(self.X)
        for b in self.blocks:  # blocks with dofs of their own share one registry (the shells' rotations)
            if implements(b, ExtraDofs):
                self.rotations = b.link(self)
        used = np.zeros(self.nn, bool)
        for b in self.blocks:
            used[b.conn.reshape(-1)] = True
        for f in self.facets.values():
            used[np.asarray(f).reshape(-1)] = True
        if not used.all():
            raise ValueError(f"{int((~used).sum())} node(s) belong to no element "
                             f"(first: node {int(np.nonzero(~used)[0][0])}); remove them from the mesh")

    def lumped_mass(self) -> np.ndarray:
        """Row-sum lumped mass m_a = sum_e rho_e s_e int N_a dV (s_e the mass-scaling factor)."""
        m = np.zeros(self.nn)
        for b in self.blocks:
            b.add_mass(m)
        return m

    def block(self, name: str) -> ElementBlock:
        for b in self.blocks:
            if b.name == name:
                return b
        raise KeyError(name)

    def nbytes(self) -> int:
        total = self.X.nbytes
        for b in self.blocks:
            for v in b.__dict__.values():
                if isinstance(v, np.ndarray):
                    total += v.nbytes
            total += b.state_nbytes()
        return total + self.nn * (5 * 3 * 8 + 8 + 3 * 4)  # u, v, fint, fext, R; mass; bc map
