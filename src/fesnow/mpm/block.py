"""A block of material points (formulation "MPM"): the element-block interface over particles.

Each particle is a node of the model carrying its own mass, so the solver's central difference,
gravity, boundary conditions, contact pairs (particles as slave nodes), rigid bodies, energies,
checkpoints and output treat it as any node; this block supplies the particles' internal force
through the background grid (``fesnow.mpm.kernels``, steps 1-5) and keeps the per-particle state:
F and the law's history (double-buffered like the hexahedra's), the affine velocity C, the stress.
Output cells are vertices (XDMF Polyvertex) with density, pressure, J and the law's history.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fesnow.elements.hex8_kernels import OUT_DBV, OUT_ERR_CODE, OUT_WIDTH
from fesnow.materials.base import WORK_SIZE, Law
from fesnow.chunks import n_chunks
from fesnow.model import von_mises

from . import kernels as mk
from .seed import Grid


@dataclass
class ParticleBlock:
    name: str
    part: str
    conn: np.ndarray  #: (np, 1) the particles' node ids
    law: Law
    params: dict
    props: np.ndarray
    V0: np.ndarray  #: (np,) reference volumes
    grid: Grid
    beta: float = 1.0  #: PIC blend of the particle velocity (1: APIC)
    top_z: float | None = None  #: top of the seed mesh (the free surface of a geostatic start)
    formulation: str = "MPM"
    mass_scale: np.ndarray | None = None
    cell_type = "vertex"
    nodes_per_element = 1

    @property
    def ne(self) -> int:
        return self.conn.shape[0]

    @property
    def nip(self) -> int:
        return 1

    @property
    def nhist(self) -> int:
        return max(1, len(self.law.history))

    def prepare(self, X: np.ndarray) -> None:
        n = self.ne
        self.conn = np.ascontiguousarray(self.conn, dtype=np.int32)
        self.pnodes = np.ascontiguousarray(self.conn[:, 0])
        if np.any(np.diff(self.pnodes) <= 0):
            raise ValueError(f"block {self.name!r}: particle node ids must increase")
        # the solver's gather: each particle node receives its own particle's force
        self.nodes = self.pnodes
        self.ptr = np.arange(n + 1, dtype=np.int64)
        self.idx_e = np.arange(n, dtype=np.int32)
        self.idx_a = np.zeros(n, np.int8)
        self.mass_scale = np.ones(n)
        self.m0 = self.props[0] * self.V0
        self.mp = self.m0.copy()
        g = self.grid
        self.origin, self.h = np.ascontiguousarray(g.origin, float), np.ascontiguousarray(g.h, float)
        self.dims, self.walls = np.ascontiguousarray(g.dims, np.int64), np.ascontiguousarray(g.walls, np.int64)
        self.base = np.zeros((n, 3), np.int64)
        self.w = np.zeros((n, 3, 3))
        ncell = g.n_nodes
        self.count = np.zeros(ncell, np.int64)
        self.start = np.zeros(ncell + 1, np.int64)
        self.order = np.zeros(n, np.int64)
        self.gm, self.gv, self.ga = mk.empty_grid(ncell)
        self.lo = np.zeros(3, np.int64)
        self.hi = np.zeros(3, np.int64)
        self.vol = self.V0.copy()
        nch = n_chunks(n)
        self.out = np.zeros((nch, OUT_WIDTH))
        self.work = np.zeros((nch, WORK_SIZE))

    def element_mass(self) -> np.ndarray:
        return self.m0.copy()

    def add_mass(self, m: np.ndarray) -> None:
        np.multiply(self.m0, self.mass_scale, out=self.mp)
        m[self.pnodes] += self.mp

    def compute(self, bs: dict, X, u, v, buf: int, dt: float, b1: float, b2: float) -> None:
        """The particles' internal forces into bs["fe"] through the grid (kernels module, steps 1-5)."""
        o, n = buf, 1 - buf
        out = self.out
        out[:] = 0.0
        mk.weights(X, u, self.pnodes, self.origin, self.h, self.dims, self.base, self.w, out)
        if out[:, OUT_ERR_CODE].any():
            return  # the solver reports the first particle outside the grid
        mk.stencil_box(self.base, self.lo, self.hi)
        mk.bin_particles(self.base, self.dims, self.count, self.start, self.order)
        mk.p2g(X, u, v, self.pnodes, self.mp, bs["C"][o], self.origin, self.h, self.dims, self.lo, self.hi,
               self.base, self.w, self.start, self.order, self.walls, self.gm, self.gv)
        mk.particle_stress(X, u, v, self.pnodes, bs["alive"], self.V0, self.law.law_id, self.props, self.origin,
                           self.h, self.dims, self.base, self.w, self.gv, dt, bs["F"][o], bs["F"][n],
                           bs["hist"][o], bs["hist"][n], bs["sig"], self.vol, bs["dte"], bs["eint"], self.work, out)
        if out[:, OUT_ERR_CODE].any():
            return
        mk.grid_forces(X, u, self.pnodes, self.vol, bs["sig"], self.origin, self.h, self.dims, self.base, self.w,
                       self.start, self.order, self.walls, self.gm, self.ga)
        mk.g2p(X, u, v, self.pnodes, bs["alive"], self.mp, self.origin, self.h, self.dims, self.base, self.w,
               self.gv, self.ga, dt, self.beta, bs["C"][n], bs["fe"], out)

    def distribute_external(self, solver, bs: dict, dt: float) -> None:
        """After the force terms: the particles' external forces (contact, loads) act through the grid
        in the same step (kernels, step 6), so that a contact force moves the continuum around the
        particle, not the particle alone; the work of the exchange is booked as transfer dissipation."""
        s = solver.state
        if not mk.any_external(self.pnodes, s.fext):
            return
        out = self.out
        mk.p2g_external(self.pnodes, s.fext, self.dims, self.base, self.w, self.start, self.order, self.walls, self.gm,
                        self.ga)
        mk.g2p_external(solver.model.X, s.u, s.v, self.pnodes, bs["alive"], self.mp, s.fext,
                        self.origin, self.h, self.dims, self.base, self.w, self.ga, s.dt_prev, bs["C"][1 - s.buf],
                        bs["fe"], s.fint, out)
        s.energy.D_bv += float(out[:, OUT_DBV].sum())

    def history_channels(self, solver) -> dict[str, float]:
        """``M_<part>`` (kg) and ``P_<part>_x|y|z`` (kg m/s, at t^(n-1/2)) of the particles."""
        v = solver.state.v[self.pnodes]
        out = {f"M_{self.part}": float(self.mp.sum())}
        for d, ax in enumerate("xyz"):
            out[f"P_{self.part}_{ax}"] = float(self.mp @ v[:, d])
        return out

    def cell_fields(self, bs: dict, buf: int, u: np.ndarray) -> dict[str, np.ndarray]:
        """Per-particle output: stress, Mises, pressure, J, density, current volume V0 J, the law's history."""
        sig = bs["sig"][:, 0]
        J = np.linalg.det(bs["F"][buf][:, 0])
        out = {"stress": sig, "mises": von_mises(sig), "pressure": -sig[:, :3].mean(axis=1), "jacobian": J,
               "density": self.props[0] / J, "volume": self.V0 * J}
        h = bs["hist"][buf][:, 0]
        for k, name in enumerate(self.law.history):
            out[name] = h[:, k]
        return out

    def state_nbytes(self) -> int:
        return 8 * self.ne * (2 * 9 + 2 * 9 + 2 * self.nhist + 6 + 3 + 2) + self.ne

    def state_arrays(self) -> dict[str, np.ndarray]:
        """Fresh particle state: F = I, C = 0, the law's initial history (double-buffered)."""
        n, nh = self.ne, self.nhist
        F = np.zeros((2, n, 1, 3, 3))
        F[..., 0, 0] = F[..., 1, 1] = F[..., 2, 2] = 1.0
        h = np.zeros((2, n, 1, nh))
        if self.law.history:
            h[:] = self.law.history_init(self.props)
        return {"F": F, "C": np.zeros((2, n, 3, 3)), "hist": h, "sig": np.zeros((n, 1, 6)),
                "fe": np.zeros((n, 1, 3)), "dte": np.full(n, np.inf), "alive": np.ones(n, np.uint8),
                "eint": np.zeros(n)}
