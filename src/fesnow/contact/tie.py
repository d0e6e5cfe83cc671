"""Ties: slave nodes glued to a master surface of a non-matching mesh (vulcanised tire parts).

Kinematics. Each tied slave node s follows the master nodes b with fixed weights: u_s - sum_b W_sb u_b
keeps the value it had when the tie was made (an initial gap or offset is kept, not closed), enforced
in position form each step (v_s puts the slave at that place at t^(n+1)). The slave's force F_s = f_ext,s - f_int,s is handed to the masters with the same
weights (f_b += W_sb F_s), so the constraint does no work and conserves momentum (sum_b W_sb = 1); the
slave's mass is moved to the masters with the non-negative weights and its own mass set to zero. The
slave dofs are prescribed dofs of the nodal update, and their velocities are computed from the
masters' new velocities, which this module predicts with the same central-difference formula.

Weights (``method``):

* ``mortar`` (default): dual-basis mortar weights W_sb = int Phi_s N_b dA / int N_s dA, integrated on
  the slave faces (sub-cells x 2 x 2 Gauss points) with each point projected on the master. Phi_s
  is the dual basis of the slave face (biorthogonal to N_s, Wohlmuth 2000), so W reproduces linear
  fields and hands a uniform traction to the masters as consistent nodal forces: a uniform stress
  passes the tie unchanged (patch test, tests/test_tie.py).
* ``node``: W_sb = N_b(xi_s), the slave node's own projection (LS-DYNA TIED_NODES_TO_SURFACE); does not
  pass the force patch test on non-matching meshes.

Shell slaves (``tie_weights.shell_tie_weights``). A shell surface ties by its faces where they lie on the master
(a belt on a tread face: the mortar weights above on both orientations of each element, of which only
the one facing the master projects) and by its free edges where they end on the master (a plate
standing on a solid's face): line mortar weights W_sb = int Phi_s N_b ds / int N_s ds along the edge
segments, Phi the 1D dual basis (Phi_1 = 2 N_1 - N_2), so that a uniform edge force per length is handed
on as consistent forces (patch test, tests/test_shell_solid_tie.py).

Rotations (``rotations``; on by default when the slaves are shell nodes and the master has no
rotational dofs). A tied shell node's angular velocity follows the rigid-body spin of its master patch
(the nodes of the master faces that hold its projection), from the least-squares rigid fit of their
velocities: omega_s = J^-1 sum_a r_a x v_a, r_a = x_a - x_c (x_c the patch centroid; sum_a r_a = 0, so
the patch's translation drops out) and J = sum_a (|r_a|^2 I - r_a r_a^T), at x^n, with the masters'
new velocities predicted as for the translations. In matrix form omega_s = sum_a G_a v_a with
G_a = J^-1 [r_a]x. The slave's moment T_s (minus its element moments; shells carry no other moment load)
goes to the masters as the transpose, f_a = G_a^T T_s = (J^-1 T_s) x r_a. So sum_a f_a = 0 (linear
momentum), sum_a r_a x f_a = J J^-1 T_s = T_s (angular momentum: the couple is handed on whole), and
sum_a f_a . v_a = T_s . omega_s (no work). The slave rotations become prescribed dofs of the shell
registry (entries appended behind the registry's own rotational BCs), the slave's rotational inertia
is set to zero and its physical rotary inertia I_s = m'' A (h^2/12 + e^2) is moved to the master nodes as
translational mass dm_a = I_s g_a sum_b g_b, g_a = |r_a| / lambda_min(J) >= ||G_a||: by Cauchy-Schwarz
this diagonal mass bounds I_s G^T G from above (the kinetic energy of the tied rotation is carried).
Reported as ``rotary_mass_kg``: 37 g for the coarse tire's belt. (An earlier version moved the shells'
LS-DYNA-scaled inertia, m A/8 instead of m h^2/12, 300 times larger for the belt: 4.9 kg of non-physical
mass on an 11 kg tire. The step does not need it: the tie hands the belt's bending stiffness to the
tread nodes as k_a ~ D/d^2, about 10^4 N/m for a 2 mm belt over a 10-20 mm patch, against element
stiffnesses of 10^6-10^7 N/m at those nodes; the coarse tire runs its stages at the same 1e-5 s with
either, docs/tire_on_snow.md.)

A slave node tied to a rigid body's surface joins that body instead (``fesnow.rigid``); its rotation
is not constrained (left to do).
"""
from __future__ import annotations

import numpy as np
from numba import njit

from fesnow.explicit.protocol import Constraint, ForceTerm

from .tie_rotation import _gather_slave_moments, _rot_forces, _rot_velocities, _zero_inertia


@njit(cache=True)
def _transfer_forces(slaves, ptr, col, w, fext, fint):
    for k in range(slaves.shape[0]):
        s = slaves[k]
        f0 = fext[s, 0] - fint[s, 0]
        f1 = fext[s, 1] - fint[s, 1]
        f2 = fext[s, 2] - fint[s, 2]
        for p in range(ptr[k], ptr[k + 1]):
            b = col[p]
            fext[b, 0] += w[p] * f0
            fext[b, 1] += w[p] * f1
            fext[b, 2] += w[p] * f2


@njit(cache=True)
def _slave_velocities(slaves, ptr, col, w, idx, mass, u, v, fext, fint, g, bc_map, bc_vel, alpha, dt_prev, dt,
                      restart, u0):
    """Slave velocities that put each slave at u_s^(n+1) = u0_s + sum_b W_sb u_b^(n+1) (position form:
    an error of one step is corrected at the next), with the masters' new velocities predicted as the
    nodal update will compute them: central difference with mass-proportional damping, and, on a
    kinetic-damping restart step, from v^(n-1/2) = -dt_prev/2 a^n (Solver._kinetic_restart)."""
    dta = 0.5 * (dt_prev + dt)
    cd1 = 1.0 - 0.5 * alpha * dta
    cd2 = 1.0 / (1.0 + 0.5 * alpha * dta)
    for k in range(slaves.shape[0]):
        s = slaves[k]
        for d in range(3):
            t = u0[k, d]
            for p in range(ptr[k], ptr[k + 1]):
                b = col[p]
                j = bc_map[b, d]
                if j >= 0:
                    vb = bc_vel[j]
                else:
                    mb = mass[b]
                    a = (fext[b, d] + mb * g[d] - fint[b, d]) / mb
                    vo = -0.5 * dt_prev * a if restart else v[b, d]
                    vb = (cd1 * vo + dta * a) * cd2
                t += w[p] * (u[b, d] + dt * vb)
            bc_vel[idx[k, d]] = (t - u[s, d]) / dt


class Tie(ForceTerm, Constraint):
    """A tie between slave nodes and master nodes with CSR weights; a force term (the force transfer,
    after the contact terms) and a constraint (the slave velocities, after the rigid bodies)."""

    kind = "tie"

    def __init__(self, name: str, slaves, ptr, col, w, n_candidates: int = 0):
        self.name = name
        self.slaves, self.ptr, self.col, self.w = slaves, ptr, col, w
        self.n_candidates = n_candidates
        wp = np.maximum(w, 0.0)
        tot = np.zeros(len(slaves))
        np.add.at(tot, np.repeat(np.arange(len(slaves)), np.diff(ptr)), wp)
        self.wmass = wp / np.repeat(np.maximum(tot, 1e-300), np.diff(ptr))
        self.slave_mass = np.zeros(len(slaves))
        self.u0 = np.zeros((len(slaves), 3))  # u_s - sum_b W_sb u_b when the tie was made (kept)
        self.made = np.zeros(1)
        self.idx = np.zeros((0, 3), np.int64)
        self._mass_ref = None
        # rotational part (shell slaves): set_rotations
        self.rslaves = np.zeros(0, np.int64)
        self.pptr = np.zeros(1, np.int64)
        self.pcol = np.zeros(0, np.int64)
        self.rotary_mass = 0.0
        self._reg = None

    def set_rotations(self, nodes, pptr, pcol) -> None:
        """Constrain the rotations of the shell nodes ``nodes`` (a subset of the slaves) to the rigid spin
        of their master patches (CSR ``pptr``, ``pcol`` from ``tie_rotation.rotation_patches``)."""
        self.rslaves = np.asarray(nodes, np.int64)
        self.pptr = np.asarray(pptr, np.int64)
        self.pcol = np.asarray(pcol, np.int64)
        nr = self.rslaves.size
        self.mom = np.zeros((nr, 3))
        self.Jinv = np.zeros((nr, 3, 3))
        self.xc = np.zeros((nr, 3))
        self.ridx = np.zeros((nr, 3), np.int64)

    @property
    def n_rot(self) -> int:
        return int(self.rslaves.size)

    def _rot_setup(self, solver) -> None:
        """The shell registry, the slaves' registry indices and their element corners per shell block."""
        model = solver.model
        reg = model.rotations
        if reg is None:
            raise ValueError(f"tie {self.name!r}: rotations need shell elements in the model")
        self._reg = reg
        self._rreg = reg.index_of(self.rslaves)
        self._rblocks = []
        for sb, bi in zip(reg.blocks, reg.block_indices(model)):
            pos = np.minimum(np.searchsorted(sb.nodes, self.rslaves), sb.nodes.size - 1)
            have = np.nonzero(sb.nodes[pos] == self.rslaves)[0]
            if have.size == 0:
                continue
            cnt = sb.ptr[pos[have] + 1] - sb.ptr[pos[have]]
            kk = np.repeat(have, cnt)
            ent = np.concatenate([np.arange(sb.ptr[p], sb.ptr[p + 1]) for p in pos[have]])
            self._rblocks.append((bi, sb, kk.astype(np.int64), sb.idx_e[ent].astype(np.int64),
                                  sb.idx_a[ent].astype(np.int64)))

    def _slave_inertia(self) -> np.ndarray:
        """The slaves' physical rotary inertia, mass per area x tributary area x (h^2/12 + e^2) (not the
        shells' scaled one, which keeps free rotations from limiting the step and means nothing for a
        rotation the tie prescribes)."""
        I = np.zeros(self.n_rot)
        for _, sb, kk, ee, aa in self._rblocks:
            h, e = sb.section.thickness, sb.section.eccentricity
            Ia = sb.mass_per_area() * sb.mass_scale[:, None] * sb.nodal_area * (h * h / 12.0 + e * e)
            np.add.at(I, kk, Ia[ee, aa])
        return I

    def _transfer_rotary_mass(self, solver, add: bool = True) -> None:
        """The slaves' rotational inertia onto the patch nodes, dm_a = I_s g_a sum_b g_b (module docstring),
        from the reference geometry (the same masses on a resume)."""
        x = solver.model.X
        Is = self._slave_inertia()
        rows = np.repeat(np.arange(self.n_rot), np.diff(self.pptr))
        xc = np.zeros((self.n_rot, 3))
        np.add.at(xc, rows, x[self.pcol])
        xc /= np.diff(self.pptr)[:, None]
        r = x[self.pcol] - xc[rows]
        J = np.zeros((self.n_rot, 3, 3))
        np.add.at(J, rows, (r * r).sum(1)[:, None, None] * np.eye(3) - r[:, :, None] * r[:, None, :])
        lmin = np.linalg.eigvalsh(J)[:, 0]
        ga = np.linalg.norm(r, axis=1) / lmin[rows]
        gs = np.zeros(self.n_rot)
        np.add.at(gs, rows, ga)
        dm = Is[rows] * ga * gs[rows]
        if add:
            np.add.at(solver.mass, self.pcol, dm)
        self.rotary_mass = float(dm.sum())
        _zero_inertia(self._reg.inertia, self._rreg)

    @property
    def n_tied(self) -> int:
        return len(self.slaves)

    def check(self) -> None:
        if np.isin(self.col, self.slaves).any():
            b = int(self.col[np.isin(self.col, self.slaves)][0])
            raise ValueError(f"tie {self.name!r}: master node {b} is itself a slave of this tie")

    def _transfer_mass(self, solver) -> None:
        m = solver.mass
        self.slave_mass[:] = m[self.slaves]
        add = np.repeat(self.slave_mass, np.diff(self.ptr)) * self.wmass
        np.add.at(m, self.col, add)
        m[self.slaves] = 0.0
        if self.n_rot:  # a mass array that already holds the transfers (a checkpoint's) gets none again
            self._transfer_rotary_mass(solver, add=bool(self.slave_mass.any()))
        self._mass_ref = m  # the array the transfer was made in

    def set_drive(self, solver) -> None:
        if self.n_tied == 0:
            return
        if self.n_rot and self._reg is None:
            self._rot_setup(solver)
        if self._mass_ref is not solver.mass or solver.mass[self.slaves].any():
            self._transfer_mass(solver)
        if not self.made[0]:  # the relative position the tie keeps (an initial offset is not closed)
            u = solver.state.u
            rows = np.repeat(np.arange(self.n_tied), np.diff(self.ptr))
            wu = np.zeros((self.n_tied, 3))
            np.add.at(wu, rows, self.w[:, None] * u[self.col])
            self.u0[:] = u[self.slaves] - wu
            self.made[0] = 1.0
        self.idx = solver.drive.reserve_translations(self.slaves, f"tie {self.name!r}")
        if self.n_rot:  # the slaves' rotations follow the master patch's spin
            self.ridx[:] = solver.drive.reserve_rotations(self._rreg, f"tie {self.name!r}")

    def add_forces(self, solver, dt: float) -> None:
        if self.n_tied == 0:
            return
        if solver.mass[self.slaves].any():  # the lumped mass was rebuilt (mass scaling): transfer again
            self._transfer_mass(solver)
        _transfer_forces(self.slaves, self.ptr, self.col, self.w, solver.state.fext, solver.state.fint)
        if self.n_rot:
            reg = self._reg
            if solver.mass_scaling is not None and reg._mass_key() != reg._ms_key:
                reg.compute_inertia()  # as the registry would after this step's update: do it first
            _zero_inertia(reg.inertia, self._rreg)
            st = solver.state
            self.mom[:] = 0.0
            for bi, _, kk, ee, aa in self._rblocks:
                _gather_slave_moments(kk, ee, aa, st.blocks[bi]["me"], self.mom)
            _rot_forces(self.pptr, self.pcol, solver.model.X, st.u, self.mom, st.fext, self.Jinv, self.xc)

    def apply(self, solver, dt: float) -> None:
        if self.n_tied == 0 or dt <= 0:
            return
        s, d = solver.state, solver.drive
        restart = bool(s.kd_restart and d.kinetic_damping)
        _slave_velocities(self.slaves, self.ptr, self.col, self.w, self.idx, solver.mass, s.u, s.v, s.fext, s.fint,
                          d.g_now, d.u.map, d.u.vel, d.alpha, s.dt_prev, dt, restart, self.u0)
        if self.n_rot:
            _rot_velocities(self.pptr, self.pcol, self.Jinv, self.xc, solver.model.X, s.u, s.v, solver.mass, s.fext,
                            s.fint, d.g_now, d.u.map, d.u.vel, d.alpha, s.dt_prev, dt, restart, self.ridx, d.rot.vel)

    def history(self) -> dict:
        return {}

    def health(self) -> dict:
        out = {"tied_nodes": int(self.n_tied)}
        if self.n_rot:
            out["rotational_nodes"] = self.n_rot
            out["rotary_mass_kg"] = self.rotary_mass
        return out

    def state_arrays(self) -> dict:
        return {"u0": self.u0, "made": self.made}
