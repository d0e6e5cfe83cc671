"""Four-node shell block S4R with embedded rebar layers (the solver's block interface, as ElementBlock).

Element: Belytschko-Tsay co-rotational one-point shell in total form with the warping correction by
exact spin projection (see ``shell4_kernels``), 3-5 Gauss or Lobatto points through the thickness,
transverse shear with shear factor kappa (default 5/6), stiffness hourglass control.

Degrees of freedom. Translations are the solver's (state.u, state.v; the block returns element forces
``fe`` (ne, 4, 3) gathered through its CSR). Rotations are the block's: each shell node has an angular
velocity omega (global axes, rad/s) and a total rotation (unit quaternion), integrated by
``update_extra_dofs`` after the nodal update with the block's element moments ``me`` (ne, 4, 3).
Every shell block of a model shares one **rotational-node registry** (``RotationalNodes``, built by
``Model.prepare`` through ``ShellBlock.link``): the union of their nodes, one inertia per node, one
omega and quaternion per node. The first shell block of the model owns it and integrates the
rotations of all shell blocks; every shell block keeps a copy of the (registry-sized) omega and
quaternion arrays in its state (so that its kernel reads only its own state and checkpoints restore
everything), refreshed by the owner each step. A node shared by two shell blocks therefore has one
rotation.

Rotational inertia (LS-DYNA-style scaling, so the rotations never limit the time step): node a of an
element of mass m_e gets I = (m_e/4) (max(h^2/12, A_e/8) + e^2), e the offset of the mid-surface from the
nodes. With it the rotational frequencies stay below about a third of the membrane ones.

Rotational boundary conditions are the stage drive's ``rot`` table (``explicit.drive.Drive``, rows of the
registry): the kinds of the translational BCs (fixed, velocity in rad/s, displacement = angle in rad
about the global axis, small rotations), from ``bc`` entries with dof ``rx``/``ry``/``rz``; a
rotational tie reserves its slave nodes' rotations there.

What the contact/tie code can use (see docs/shells.md): ``ShellBlock.nodes`` (the block's nodes, which
are solver nodes: a shell node that is also a solid node is tied by sharing it), ``fibres(bs, X, u)``
(current unit fibre per element node), ``face_points(bs, X, u, side)`` (current positions of the top or
bottom face, offsets included) and the registry (``registry.nodes``, ``registry.inertia``,
``solver.state.blocks[owner]['omega'|'quat']``) for rotational ties.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from fesnow.elements import rebar as rb
from fesnow.elements import shell4_kernels as sk
from fesnow.elements import shell4_rotation as sr
from fesnow.elements.hex8_kernels import OUT_WIDTH
from fesnow.elements.hourglass import Hourglass
from fesnow.elements.shell4_plane_stress import PS_RTOL
from fesnow.materials.base import WORK_SIZE, Law
from fesnow.names import ROT_DOFS, SHELL_FORMULATIONS, SHELL_HOURGLASS_KINDS, SHELL_LAWS  # noqa: F401

_LOBATTO = {
    3: (np.array([-1.0, 0.0, 1.0]), np.array([1.0, 4.0, 1.0]) / 3.0),
    4: (np.array([-1.0, -1.0 / np.sqrt(5.0), 1.0 / np.sqrt(5.0), 1.0]), np.array([1.0, 5.0, 5.0, 1.0]) / 6.0),
    5: (np.array([-1.0, -np.sqrt(3.0 / 7.0), 0.0, np.sqrt(3.0 / 7.0), 1.0]),
        np.array([9.0, 49.0, 64.0, 49.0, 9.0]) / 90.0),
}
_H = np.array([1.0, -1.0, 1.0, -1.0])


def thickness_rule(n: int, rule: str) -> tuple[np.ndarray, np.ndarray]:
    """Points and weights on [-1, 1] through the thickness (weights sum to 2)."""
    if rule == "gauss":
        return np.polynomial.legendre.leggauss(n)
    if rule == "lobatto":
        return _LOBATTO[n]
    raise ValueError(f"through-thickness rule {rule!r}: 'gauss' or 'lobatto'")


@dataclass(frozen=True)
class ShellSection:
    thickness: float  #: m
    points: int = 5  #: through the thickness (3..5)
    rule: str = "gauss"  #: "gauss" or "lobatto" (Lobatto 3 = Simpson)
    offset: float = 0.0  #: Abaqus OFFSET: fraction of h by which the nodes lie above the mid-surface
    shear_factor: float = 5.0 / 6.0
    frame: rb.FrameRule = field(default_factory=rb.FrameRule)
    rebar: tuple = ()  #: RebarLayer...

    def __post_init__(self):
        if not self.thickness > 0:
            raise ValueError(f"thickness {self.thickness!r}: must be > 0")
        if self.points not in (3, 4, 5):
            raise ValueError(f"points {self.points!r}: 3, 4 or 5 through the thickness")
        thickness_rule(self.points, self.rule)
        if not -0.5 <= self.offset <= 0.5:
            raise ValueError(f"offset {self.offset!r}: must lie in [-0.5, 0.5] (fraction of the thickness)")
        for L in self.rebar:
            if abs(L.z) > 0.5 * self.thickness * (1 + 1e-12):
                raise ValueError(f"rebar layer {L.name!r}: z = {L.z!r} m lies outside the thickness "
                                 f"(|z| <= {0.5 * self.thickness!r})")

    @property
    def eccentricity(self) -> float:
        """Position of the mid-surface relative to the nodes along the normal (m)."""
        return -self.offset * self.thickness


def elastic_constants(law: Law, params: dict) -> tuple[float, float, float, float]:
    """Small-strain (K, G, E, nu) of the matrix law."""
    K, G = law.moduli(params)
    E = 9.0 * K * G / (3.0 * K + G)
    nu = (3.0 * K - 2.0 * G) / (2.0 * (3.0 * K + G))
    return K, G, E, nu


class RotationalNodes:
    """The rotational degrees of freedom of every shell node of a model (one registry per model)."""

    def __init__(self, blocks: list["ShellBlock"]):
        self.blocks = list(blocks)
        self.owner = self.blocks[0]
        self.nodes = np.unique(np.concatenate([b.conn.reshape(-1) for b in self.blocks])).astype(np.int64)
        for b in self.blocks:
            b.registry = self
            b.rconn = np.searchsorted(self.nodes, b.conn).astype(np.int64)
            b.rnodes = np.searchsorted(self.nodes, b.nodes).astype(np.int32)  # the gather's dtype
        self.nr = self.nodes.size
        self.inertia = np.zeros(self.nr)
        self.mom = np.zeros((self.nr, 3))
        self.out = np.zeros((max(1, min(256, self.nr)), sr.ROT_OUT_WIDTH))
        self._ms_key = None
        self._block_index = None
        self.ke = 0.0
        self.last_dt = 0.0
        self.compute_inertia()

    def compute_inertia(self) -> None:
        self.inertia[:] = 0.0
        for b in self.blocks:
            np.add.at(self.inertia, b.rconn.reshape(-1), b.nodal_inertia().reshape(-1))
        self._ms_key = self._mass_key()

    def _mass_key(self) -> float:
        return float(sum(float(b.mass_scale.sum()) for b in self.blocks))

    def index_of(self, nodes) -> np.ndarray:
        """Registry indices of global node ids (ValueError for a node that is no shell node)."""
        nodes = np.asarray(nodes, np.int64).reshape(-1)
        k = np.searchsorted(self.nodes, nodes)
        k = np.minimum(k, self.nr - 1)
        bad = self.nodes[k] != nodes
        if np.any(bad):
            raise ValueError(f"rotational boundary condition on node {int(nodes[bad][0])}, which belongs to no "
                             "shell element (only shell nodes have rotations)")
        return k

    def block_indices(self, model) -> list[int]:
        if self._block_index is None:
            self._block_index = [next(i for i, b in enumerate(model.blocks) if b is sb) for sb in self.blocks]
        return self._block_index

def link_shell_blocks(model) -> RotationalNodes | None:
    """Build the model's rotational-node registry over all its shell blocks (idempotent)."""
    shells = [b for b in model.blocks if isinstance(b, ShellBlock)]
    if not shells:
        return None
    reg = shells[0].registry
    if reg is None or len(reg.blocks) != len(shells) or any(a is not b for a, b in zip(reg.blocks, shells)):
        reg = RotationalNodes(shells)
    return reg


@dataclass(eq=False)
class ShellBlock:
    name: str
    part: str
    conn: np.ndarray  # (ne, 4) int64, node order counter-clockwise about the shell normal
    law: Law
    params: dict
    props: np.ndarray
    section: ShellSection
    hourglass: object = None  # fesnow.model.Hourglass (kind 'stiffness' or 'none', coefficient)
    formulation: str = "S4R"
    plane_stress_tol: float = PS_RTOL  #: relative |sigma33| tolerance of the thickness-stretch iteration
    # reference operators (prepare)
    A0: np.ndarray | None = None
    B0: np.ndarray | None = None  # (ne, 4, 2)
    gam0: np.ndarray | None = None  # (ne, 4)
    Xh0: np.ndarray | None = None  # (ne, 4, 3)
    n0: np.ndarray | None = None  # (ne, 3) reference normal at the centre
    N0: np.ndarray | None = None  # (ne, 4, 3) reference fibres (corner normals)
    ref: np.ndarray | None = None  # (ne, REF_WIDTH) reference fibre measures
    psi0: np.ndarray | None = None
    cpsi: np.ndarray | None = None  # (ne, 2)
    a0: np.ndarray | None = None  # (ne, nl, 2)
    hgk: np.ndarray | None = None  # (ne, 4) membrane, normal, rotational hourglass; vortex
    om20: np.ndarray | None = None  # (ne,) bound of omega_max^2 in the reference state
    nodal_area: np.ndarray | None = None  # (ne, 4) int N_a dA on the bilinear surface
    mass_scale: np.ndarray | None = None
    sec: np.ndarray | None = None
    zq: np.ndarray | None = None
    wq: np.ndarray | None = None
    rb: np.ndarray | None = None
    # scatter CSR and rotational registry
    nodes: np.ndarray | None = None
    ptr: np.ndarray | None = None
    idx_e: np.ndarray | None = None
    idx_a: np.ndarray | None = None
    rconn: np.ndarray | None = None
    rnodes: np.ndarray | None = None
    registry: RotationalNodes | None = None
    # scratch
    F3: np.ndarray | None = None
    s6: np.ndarray | None = None
    mw: np.ndarray | None = None
    loc: np.ndarray | None = None
    out: np.ndarray | None = None

    cell_type = "quad"
    nodes_per_element = 4

    def __post_init__(self):
        if self.law.name not in SHELL_LAWS:
            raise ValueError(f"block {self.name!r}: law {self.law.name!r} cannot be used in a shell section "
                             f"(shell laws: {list(SHELL_LAWS)})")
        if self.hourglass is None:
            self.hourglass = Hourglass()
        if self.hourglass.kind not in SHELL_HOURGLASS_KINDS:
            raise ValueError(f"block {self.name!r}: hourglass kind {self.hourglass.kind!r} is not available for "
                             f"shells (use {list(SHELL_HOURGLASS_KINDS)})")
        self.conn = np.ascontiguousarray(self.conn, dtype=np.int64)

    @property
    def ne(self) -> int:
        return self.conn.shape[0]

    @property
    def nip(self) -> int:
        return self.section.points

    @property
    def nhist(self) -> int:
        return max(1, len(self.law.history))

    @property
    def nlayers(self) -> int:
        return len(self.section.rebar)

    def mass_per_area(self) -> float:
        """Matrix plus smeared rebar mass per unit reference area (kg/m^2)."""
        return self.props[0] * self.section.thickness + sum(L.mass_per_area for L in self.section.rebar)

    # --- preparation ----------------------------------------------------------------------------
    def prepare(self, X: np.ndarray) -> None:
        Xe = X[self.conn]
        sec = self.section
        fr = rb.reference_frames(Xe)
        self.n0 = np.ascontiguousarray(fr.n0)
        R = np.stack([fr.e1, fr.e2, fr.n0], axis=1)  # rows e1, e2, n0
        Xh = np.einsum("eij,eaj->eai", R, Xe - Xe.mean(axis=1)[:, None, :])
        self.Xh0 = np.ascontiguousarray(Xh)
        x, y = Xh[:, :, 0], Xh[:, :, 1]
        twoA = fr.twice_area
        Bx = np.stack([y[:, 1] - y[:, 3], y[:, 2] - y[:, 0], y[:, 3] - y[:, 1], y[:, 0] - y[:, 2]], 1) / twoA[:, None]
        By = np.stack([x[:, 3] - x[:, 1], x[:, 0] - x[:, 2], x[:, 1] - x[:, 3], x[:, 2] - x[:, 0]], 1) / twoA[:, None]
        # orientation: the projected quad must be convex and counter-clockwise about n0
        cross = []
        for a in range(4):
            p, q, r = Xh[:, a, :2], Xh[:, (a + 1) % 4, :2], Xh[:, (a + 2) % 4, :2]
            cross.append((q[:, 0] - p[:, 0]) * (r[:, 1] - q[:, 1]) - (q[:, 1] - p[:, 1]) * (r[:, 0] - q[:, 0]))
        bad = np.nonzero(np.min(np.stack(cross, 1), axis=1) <= 0)[0]
        if bad.size:
            raise ValueError(f"block {self.name!r}: {bad.size} shell element(s) not convex or not counter-"
                             f"clockwise about their normal (first: element {int(bad[0])}, nodes "
                             f"{self.conn[bad[0]].tolist()})")
        # corner normals of the bilinear reference surface: the reference fibres N0 (ne, 4, 3)
        N0 = np.cross(np.roll(Xe, -1, axis=1) - Xe, np.roll(Xe, 1, axis=1) - Xe)
        N0 /= np.linalg.norm(N0, axis=2)[:, :, None]
        if np.any(np.einsum("eai,ei->ea", N0, fr.n0) <= 0.5):
            bad = int(np.nonzero((np.einsum("eai,ei->ea", N0, fr.n0) <= 0.5).any(axis=1))[0][0])
            raise ValueError(f"block {self.name!r}: element {bad} is warped by more than 60 degrees "
                             f"(nodes {self.conn[bad].tolist()})")
        self.N0 = np.ascontiguousarray(N0)
        D0 = np.einsum("eij,eaj->eai", R, N0)  # reference fibres in the reference local frame
        self.A0 = 0.5 * twoA
        self.B0 = np.ascontiguousarray(np.stack([Bx, By], axis=2))
        self.gam0 = np.ascontiguousarray(_H[None, :] - (_H @ x.T)[:, None] * Bx - (_H @ y.T)[:, None] * By)
        ref = np.zeros((self.ne, sk.REF_WIDTH))
        ref[:, sk.REF_K00] = (D0[:, :, 0] * Bx).sum(1)
        ref[:, sk.REF_K01] = (D0[:, :, 0] * By).sum(1)
        ref[:, sk.REF_K10] = (D0[:, :, 1] * Bx).sum(1)
        ref[:, sk.REF_K11] = (D0[:, :, 1] * By).sum(1)
        ref[:, sk.REF_G0] = 0.25 * D0[:, :, 0].sum(1)
        ref[:, sk.REF_G1] = 0.25 * D0[:, :, 1].sum(1)
        ref[:, sk.REF_HT0] = (self.gam0 * D0[:, :, 0]).sum(1)
        ref[:, sk.REF_HT1] = (self.gam0 * D0[:, :, 1]).sum(1)
        ref[:, sk.REF_HW] = 0.5 * (self.gam0 * (x * D0[:, :, 0] + y * D0[:, :, 1])).sum(1)
        ref[:, sk.REF_SV] = 0.5 * (ref[:, sk.REF_K01] - ref[:, sk.REF_K10])
        self.ref = np.ascontiguousarray(ref)
        # nodal areas on the bilinear surface (2x2 Gauss)
        g = 1.0 / np.sqrt(3.0)
        xi_a = np.array([-1.0, 1.0, 1.0, -1.0])
        et_a = np.array([-1.0, -1.0, 1.0, 1.0])
        w = np.zeros((self.ne, 4))
        for xi in (-g, g):
            for et in (-g, g):
                N = 0.25 * (1 + xi_a * xi) * (1 + et_a * et)
                dxi = np.einsum("a,eai->ei", 0.25 * xi_a * (1 + et_a * et), Xe)
                det_ = np.einsum("a,eai->ei", 0.25 * et_a * (1 + xi_a * xi), Xe)
                jac = np.linalg.norm(np.cross(dxi, det_), axis=1)
                w += N[None, :] * jac[:, None]
        self.nodal_area = w
        # material frame and rebar
        self.psi0 = rb.material_angle(Xe, sec.frame, fr)
        self.cpsi = np.ascontiguousarray(np.stack([np.cos(self.psi0), np.sin(self.psi0)], 1))
        self.a0 = np.ascontiguousarray(rb.layer_vectors(self.psi0, sec.rebar))
        # section constants
        K, G, E, nu = elastic_constants(self.law, self.params)
        h = sec.thickness
        Eps = E / (1.0 - nu * nu)
        ea_r = sum(L.ea_per_width for L in sec.rebar)
        ei_r = sum(L.ea_per_width * L.z ** 2 for L in sec.rebar)
        c0 = np.sqrt((Eps * h + ea_r) / self.mass_per_area())
        hgc = self.hourglass.coefficient if self.hourglass.kind == "stiffness" else 0.0
        self.sec = np.zeros(sk.SEC_WIDTH)
        self.sec[sk.SEC_ECC] = sec.eccentricity
        self.sec[sk.SEC_KGH] = sec.shear_factor * G * h
        self.sec[sk.SEC_C0] = c0
        self.sec[sk.SEC_NU] = nu
        self.sec[sk.SEC_K33] = K + 4.0 * G / 3.0
        self.sec[sk.SEC_G] = G
        self.sec[sk.SEC_HGF] = hgc
        self.sec[sk.SEC_PSTOL] = self.plane_stress_tol
        xi, wt = thickness_rule(sec.points, sec.rule)
        self.zq = 0.5 * h * np.asarray(xi, float)
        self.wq = 0.5 * h * np.asarray(wt, float)
        self.rb = np.zeros((len(sec.rebar), sk.RB_WIDTH))
        for k, L in enumerate(sec.rebar):
            self.rb[k, sk.RB_EA] = L.E * L.area
            self.rb[k, sk.RB_INV_S] = 1.0 / L.spacing
            self.rb[k, sk.RB_ZETA] = sec.eccentricity + L.z
            self.rb[k, sk.RB_ZMID] = L.z
            self.rb[k, sk.RB_COMP] = L.compression_ratio
        bb = (self.B0 ** 2).sum(axis=(1, 2))
        D = Eps * h ** 3 / 12.0 + ei_r
        kv = sec.shear_factor * G * h * self.A0 * (Xh[:, :, :2] ** 2).sum(axis=(1, 2)) / 12.0
        self.hgk = np.ascontiguousarray(np.stack([hgc * (Eps * h + ea_r) * self.A0 * bb / 8.0,
                                                  hgc * D * self.A0 * bb * bb / 8.0,
                                                  hgc * D * self.A0 * bb / 8.0,
                                                  kv * (hgc > 0)], axis=1))
        self.mass_scale = np.ones(self.ne)
        self.om20 = self._omega2_bound(Eps, nu, G, Bx, By)
        flat = self.conn.reshape(-1)
        order = np.argsort(flat, kind="stable")
        nodes, counts = np.unique(flat[order], return_counts=True)
        # the gather's CSR arrays in the hexahedra's dtypes (model.ElementBlock.prepare): one compiled
        # signature of scatter.gather_add for every block (and for the moments, rnodes below)
        self.nodes = nodes.astype(np.int32)
        self.ptr = np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)
        self.idx_e = (order // 4).astype(np.int32)
        self.idx_a = (order % 4).astype(np.int8)
        nch = max(1, min(256, self.ne))
        self.F3 = np.zeros((nch, 3, 3))
        self.s6 = np.zeros((nch, 6))
        self.mw = np.zeros((nch, WORK_SIZE))
        self.loc = np.zeros((nch, 8, 4, 3))
        self.out = np.zeros((nch, OUT_WIDTH))
        # a registry of this block alone until Model.prepare links all shell blocks
        RotationalNodes([self])

    def _omega2_bound(self, Eps, nu, G, Bx, By) -> np.ndarray:
        """Element bound of the largest squared frequency (unit mass scaling, reference state)."""
        sec = self.section
        ne = self.ne
        Dp = Eps * np.array([[1.0, nu, 0.0], [nu, 1.0, 0.0], [0.0, 0.0, 0.5 * (1.0 - nu)]])
        w2 = float((self.wq * (sec.eccentricity + self.zq) ** 2).sum())
        Dm = np.broadcast_to(Dp * sec.thickness, (ne, 3, 3)).copy()
        Db = np.broadcast_to(Dp * w2, (ne, 3, 3)).copy()
        for k, L in enumerate(sec.rebar):
            c, s_ = self.a0[:, k, 0], self.a0[:, k, 1]
            vv = np.stack([c * c, s_ * s_, c * s_], axis=1)
            outer = vv[:, :, None] * vv[:, None, :]
            Dm += L.ea_per_width * outer
            Db += L.ea_per_width * (sec.eccentricity + L.z) ** 2 * outer
        sxx, syy, sxy = (Bx * Bx).sum(1), (By * By).sum(1), (Bx * By).sum(1)
        S = np.zeros((ne, 3, 3))
        S[:, 0, 0], S[:, 1, 1], S[:, 2, 2] = sxx, syy, sxx + syy
        S[:, 0, 2] = S[:, 2, 0] = S[:, 1, 2] = S[:, 2, 1] = sxy
        lm = np.abs(np.linalg.eigvals(Dm @ S)).max(axis=1)
        lb = np.abs(np.linalg.eigvals(Db @ S)).max(axis=1)
        g2 = (self.gam0 ** 2).sum(1)
        km, kw, kt, kv = self.hgk.T
        mu = self.mass_per_area()
        m_min = mu * self.nodal_area.min(axis=1)
        i_min = self.nodal_inertia().min(axis=1)
        bb = sxx + syy
        kgh = sec.shear_factor * G * sec.thickness
        om_in = (self.A0 * lm + km * g2) / m_min
        om_nr = ((self.A0 * kgh * bb + kw * g2) / m_min
                 + (0.25 * self.A0 * kgh + self.A0 * lb + kt * g2 + 0.25 * kv * bb
                    + 0.25 * kw * (self.gam0 ** 2 * (self.Xh0[:, :, :2] ** 2).sum(2)).sum(1)) / i_min)
        return np.ascontiguousarray(np.maximum(om_in, om_nr))

    def link(self, model) -> "RotationalNodes":
        """Called by Model.prepare after every block is prepared: one rotational registry per model."""
        return link_shell_blocks(model)

    # --- block interface --------------------------------------------------------------------------
    def element_mass(self) -> np.ndarray:
        return self.mass_per_area() * self.nodal_area.sum(axis=1)

    def add_mass(self, m: np.ndarray) -> None:
        np.add.at(m, self.conn.reshape(-1),
                  (self.mass_per_area() * self.mass_scale[:, None] * self.nodal_area).reshape(-1))

    def nodal_inertia(self) -> np.ndarray:
        """Scaled rotational inertia per element node (ne, 4), mass scaling included."""
        h = self.section.thickness
        e = self.section.eccentricity
        s2 = np.maximum(h * h / 12.0, self.A0 / 8.0) + e * e
        return self.mass_per_area() * self.mass_scale[:, None] * self.nodal_area * s2[:, None]

    def compute(self, bs: dict, X, u, v, buf: int, dt: float, b1: float, b2: float) -> None:
        """Element forces fe and moments me at the current state; one row per chunk into self.out."""
        h = bs["hist"]
        sk.shell4_forces(self.conn, self.rconn, bs["alive"], X, u, v, bs["omega"], bs["quat"], self.B0,
                         self.gam0, self.Xh0, self.N0, self.ref, self.A0, self.law.law_id, self.props, self.sec,
                         self.zq, self.wq, self.rb, self.a0, self.cpsi, self.hgk, self.om20, bs["lam3"],
                         bs["dl3"], bs["k33"], h[buf], h[1 - buf],
                         bs["sig"], bs["res"], bs["rebar_force"], bs["fe"], bs["me"], bs["dte"], bs["eint"],
                         bs["ehg"], self.mass_scale, dt, self.F3, self.s6, self.mw, self.loc, self.out)

    def update_extra_dofs(self, solver, bs: dict, dt: float) -> None:
        """Integrate the rotations of every shell node (only the registry owner acts)."""
        reg = self.registry
        if reg.owner is not self:
            return
        st = solver.state
        idx = reg.block_indices(solver.model)
        mom = reg.mom
        mom[:] = 0.0
        for b, i in zip(reg.blocks, idx):
            sk.gather_moments(b.rnodes, b.ptr, b.idx_e, b.idx_a, st.blocks[i]["me"], mom)
        if solver.mass_scaling is not None and reg._mass_key() != reg._ms_key:
            reg.compute_inertia()
        own = st.blocks[idx[0]]
        reg.last_dt = dt
        rot = solver.drive.rot  # prescribed rotations: BCs and rotational ties (filled before the constraints)
        sr.rotation_update(reg.inertia, mom, own["omega"], own["quat"], rot.map, rot.vel, solver.drive.alpha,
                           st.dt_prev, dt, reg.out)
        for i in idx[1:]:
            np.copyto(st.blocks[i]["omega"], own["omega"])
            np.copyto(st.blocks[i]["quat"], own["quat"])
        o = reg.out
        reg.ke = float(o[:, sr.ROT_KE].sum())
        e = st.energy
        pend = own["rot_pending"]  # [internal, external] work of the half step after t^n
        e.W_int += pend[0] + float(o[:, sr.ROT_WINT_OLD].sum())
        e.W_ext += pend[1] + float(o[:, sr.ROT_WEXT_OLD].sum())
        pend[0] = float(o[:, sr.ROT_WINT_NEW].sum())
        pend[1] = float(o[:, sr.ROT_WEXT_NEW].sum())
        e.D_damp += float(o[:, sr.ROT_DAMP].sum())

    def extra_kinetic_energy(self, solver, bs: dict) -> float:
        """Rotational kinetic energy at t^n of all shell nodes (owner only; 0 for the others)."""
        return self.registry.ke if self.registry.owner is self else 0.0

    def zero_extra_velocity(self, solver, bs: dict) -> float:
        """Kinetic damping: zero the free angular velocities, rotating back to the kinetic-energy peak
        (``shell4_rotation.kinetic_reset``); returns the kinetic energy removed."""
        reg = self.registry
        if reg.owner is not self:
            return 0.0
        idx = reg.block_indices(solver.model)
        own = solver.state.blocks[idx[0]]
        removed = sr.kinetic_reset(reg.inertia, reg.mom, own["omega"], own["quat"], solver.drive.rot.map,
                                   reg.last_dt)
        for i in idx[1:]:
            np.copyto(solver.state.blocks[i]["omega"], own["omega"])
            np.copyto(solver.state.blocks[i]["quat"], own["quat"])
        return float(removed)

    def fibres(self, bs: dict) -> np.ndarray:
        """Current unit fibre d_a = R_a N0_a per element node (ne, 4, 3)."""
        q = bs["quat"][self.rconn]  # (ne, 4, 4)
        w, x, y, z = (q[..., i] for i in range(4))
        n = self.N0
        t = 2.0 * np.cross(np.stack([x, y, z], -1), n)
        return n + w[..., None] * t + np.cross(np.stack([x, y, z], -1), t)

    def face_points(self, bs: dict, X: np.ndarray, u: np.ndarray, side: str = "top") -> np.ndarray:
        """Current positions (ne, 4, 3) of the element nodes moved to the top (+normal) or bottom face."""
        h, e = self.section.thickness, self.section.eccentricity
        z = e + (0.5 * h if side == "top" else -0.5 * h)
        return (X + u)[self.conn] + z * self.fibres(bs)

    def cell_fields(self, bs: dict, buf: int, u: np.ndarray | None = None) -> dict[str, np.ndarray]:
        """Per-element output: stress resultants in the material axes (N, M per unit length, Q), the
        current thickness, the largest Mises stress through the thickness and the rebar force per bar of
        each layer (N; divide by the spacing for the force per unit width)."""
        res = bs["res"]
        sg = bs["sig"]
        mises = np.sqrt(sg[..., 0] ** 2 + sg[..., 1] ** 2 - sg[..., 0] * sg[..., 1] + 3 * sg[..., 3] ** 2)
        lam = bs["lam3"]
        out = {"N": res[:, 0:3].copy(), "M": res[:, 3:6].copy(), "Q": res[:, 6:8].copy(),
               "thickness": (lam * self.wq[None, :]).sum(axis=1),
               "mises": mises.max(axis=1)}
        for k, L in enumerate(self.section.rebar):
            out[f"rebar_force_{L.name}"] = bs["rebar_force"][:, k].copy()
        h = bs["hist"][buf].mean(axis=1)
        for k, name in enumerate(self.law.history):
            out[name] = h[:, k]
        return out

    def state_nbytes(self) -> int:
        ne, nq, nl = self.ne, self.nip, self.nlayers
        nr = self.registry.nr if self.registry is not None else 4 * ne
        nH = ne if self.law.history else 1
        return 8 * ne * (3 * nq + 6 * nq + sk.RES_WIDTH + nl + 24 + 3) + 16 * nH * nq * self.nhist + ne + 8 * nr * 7 + 16

    def state_arrays(self) -> dict[str, np.ndarray]:
        ne, nq, nl = self.ne, self.nip, self.nlayers
        nr = self.registry.nr
        quat = np.zeros((nr, 4))
        quat[:, 0] = 1.0
        hist = np.zeros((2, ne if self.law.history else 1, nq, self.nhist))  # double-buffered, as the solids'
        if self.law.history:
            hist[:] = self.law.history_init(self.props)
        return {"lam3": np.ones((ne, nq)), "dl3": np.zeros((ne, nq)), "k33": np.full((ne, nq), float(self.sec[sk.SEC_K33])),
                "hist": hist,
                "sig": np.zeros((ne, nq, 6)), "res": np.zeros((ne, sk.RES_WIDTH)),
                "rebar_force": np.zeros((ne, nl)), "fe": np.zeros((ne, 4, 3)), "me": np.zeros((ne, 4, 3)),
                "dte": np.full(ne, np.inf), "alive": np.ones(ne, np.uint8), "eint": np.zeros(ne),
                "ehg": np.zeros(ne), "omega": np.zeros((nr, 3)), "quat": quat, "rot_pending": np.zeros(2)}
