"""Rigid bodies and kinematic couplings: a reference node with six degrees of freedom, the nodes that
move with it (rigid facet nodes, the nodes of a part made rigid, nodes coupled to it, nodes tied to
its surface) and analytic surfaces (plane, cylinder, sphere) carried with it.

Each step (a solver constraint, ``apply(solver, dt)``, after the prescribed velocities are filled and
before the nodal update), with the reference point O at x^n, rotation Q^n and velocities V, w at
t^(n-1/2):

* resultant on the body: F = sum_i (f_ext,i + m_i g - f_int,i) + F_contact + F_load + M0 g and the
  moment about O, M = sum_i r_i x (...) + ..., r_i = x_i - x_O (the slave nodes' forces, the reactions
  of analytic contact surfaces, the stage's loads on free dofs, gravity on the body's own mass M0);
* mass properties about O from the given mass M0 (at the offset c0) and inertia J0 (about O, body
  frame), plus the slave nodes' lumped masses: M, first moment S = M0 Q c0 + sum m_i r_i and
  J = Q J0 Q^T + sum m_i (|r_i|^2 I - r_i r_i^T);
* Newton-Euler about the body-fixed point O:
  [M I, -[S]x; [S]x, J] [a_O; alpha] = [F - w x (w x S); M - w x (J w)], the velocity terms taken at
  t^n (w^n = w^(n-1/2) + dt_avg/2 alpha, one fixed-point pass: second order),
  solved for the free dofs with the prescribed accelerations (v_p^(n+1/2) - v^(n-1/2))/dt_avg of the
  others moved to the right; the prescribed rows give the reaction (the force and moment the drive
  applies at O);
* V, w += dt_avg (a_O, alpha); x_O += dt V; Q <- exp([w dt]x) Q (Rodrigues, exact rotation);
* each slave node is given the secant velocity (x_O + Q r_i0 - x_i^n)/dt, so that the nodal update
  puts it exactly on the rigid position (no drift).

A dof is free, fixed, or prescribed by a velocity (angular velocity for rx, ry, rz) or a displacement
(angle) times an amplitude of the stage; a free dof can carry a force (moment). Energy: the slave
nodes are prescribed dofs of the nodal kernel, which books the work of their total force; together
with the contact work moved to E_contact this closes the solver's balance (docs/contact.md), so a body
adds no term of its own. Its kinetic energy and the work of its loads and drives are in the history.
"""
from __future__ import annotations

import numpy as np
from numba import njit

from fesnow.explicit.protocol import Constraint
from fesnow.names import RIGID_DOFS


def _cross(a, b) -> np.ndarray:
    """a x b of two 3-vectors: np.cross's arithmetic without its per-call overhead (about 20 us)."""
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])

FREE, FIXED, VELOCITY, DISPLACEMENT = 0, 1, 2, 3
DRIVE_KINDS = {"free": FREE, "fixed": FIXED, "velocity": VELOCITY, "displacement": DISPLACEMENT}

# state vector layout (one float64 array so that checkpoints restore it in place)
S_X, S_Q, S_V, S_W, S_REAC, S_RES, S_P, S_H, S_DP, S_DH, S_KE, S_WLOAD, S_WREAC = (
    0, 3, 12, 15, 18, 24, 30, 33, 36, 39, 42, 43, 44)
NSTATE = 45


def skew(a):
    return np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])


def rotation(phi) -> np.ndarray:
    """exp([phi]x) by Rodrigues' formula."""
    th = float(np.linalg.norm(phi))
    if th < 1e-300:
        return np.eye(3)
    k = skew(np.asarray(phi) / th)
    return np.eye(3) + np.sin(th) * k + (1.0 - np.cos(th)) * (k @ k)


@njit(cache=True)
def _resultant(nodes, X, u, fext, fint, mass, g, xo, out):
    """out[0:3] sum of f_ext + m g - f_int, out[3:6] its moment about xo, out[6] sum m,
    out[7:10] sum m r, out[10:19] sum m (r.r I - r r^T) (row-major), r = x - xo."""
    for k in range(19):
        out[k] = 0.0
    for k in range(nodes.shape[0]):
        n = nodes[k]
        m = mass[n]
        f0 = fext[n, 0] + m * g[0] - fint[n, 0]
        f1 = fext[n, 1] + m * g[1] - fint[n, 1]
        f2 = fext[n, 2] + m * g[2] - fint[n, 2]
        r0 = X[n, 0] + u[n, 0] - xo[0]
        r1 = X[n, 1] + u[n, 1] - xo[1]
        r2 = X[n, 2] + u[n, 2] - xo[2]
        out[0] += f0
        out[1] += f1
        out[2] += f2
        out[3] += r1 * f2 - r2 * f1
        out[4] += r2 * f0 - r0 * f2
        out[5] += r0 * f1 - r1 * f0
        out[6] += m
        out[7] += m * r0
        out[8] += m * r1
        out[9] += m * r2
        rr = r0 * r0 + r1 * r1 + r2 * r2
        out[10] += m * (rr - r0 * r0)
        out[11] -= m * r0 * r1
        out[12] -= m * r0 * r2
        out[13] -= m * r1 * r0
        out[14] += m * (rr - r1 * r1)
        out[15] -= m * r1 * r2
        out[16] -= m * r2 * r0
        out[17] -= m * r2 * r1
        out[18] += m * (rr - r2 * r2)


@njit(cache=True)
def _slave_velocity(nodes, r0, X, u, xo, Q, dt, idx, bc_vel):
    for k in range(nodes.shape[0]):
        n = nodes[k]
        for i in range(3):
            t = xo[i] + Q[i, 0] * r0[k, 0] + Q[i, 1] * r0[k, 1] + Q[i, 2] * r0[k, 2] - X[n, i]
            bc_vel[idx[k, i]] = (t - u[n, i]) / dt


class RigidBody(Constraint):
    """One rigid body (or kinematic coupling) with its reference node; see the module docstring."""

    def __init__(self, name: str, ref, X: np.ndarray, nodes=(), mass: float = 0.0, inertia=None,
                 com_offset=None, kind: str = "rigid_body"):
        self.name = name
        self.kind = kind
        self.ref0 = np.asarray(ref, float).copy()
        self.M0 = float(mass)
        J = np.zeros((3, 3)) if inertia is None else np.asarray(inertia, float)
        if J.shape == (3,):
            J = np.diag(J)
        elif J.shape == (6,):  # Ixx, Iyy, Izz, Ixy, Iyz, Ixz
            J = np.array([[J[0], J[3], J[5]], [J[3], J[1], J[4]], [J[5], J[4], J[2]]])
        self.J0 = J
        self.c0 = np.zeros(3) if com_offset is None else np.asarray(com_offset, float)
        self.nodes = np.zeros(0, np.int64)
        self.r0 = np.zeros((0, 3))
        self._X = X
        self.add_nodes(nodes)
        self.shapes: list[dict] = []
        self.facets = None  # (nf, 4) node ids, if the body has rigid facets
        self.state = np.zeros(NSTATE)
        self.state[S_X:S_X + 3] = self.ref0
        self.state[S_Q:S_Q + 9] = np.eye(3).reshape(-1)
        self.drive_kind = np.full(6, FREE, np.int64)
        self.drive_value = np.zeros(6)
        self.drive_amp = np.zeros(6, np.int64)
        self.load_value = np.zeros(6)
        self.load_amp = np.zeros(6, np.int64)
        self.damping = np.zeros(6)  # dashpot on free dofs: load -c a(t) v (N s/m, N m s/rad)
        self.damping_amp = np.zeros(6, np.int64)  # its amplitude a(t)
        self.idx = np.zeros((0, 3), np.int64)
        self.f_contact = np.zeros(3)
        self.m_contact = np.zeros(3)
        self.k_contact = np.zeros(2)  # this step's, last step's active contact stiffness on the body
        self._res = np.zeros(19)
        self._katt = None  # attached element stiffness (translation, rotation)
        self._all_fixed = False

    # --- geometry -------------------------------------------------------------------------------
    def add_nodes(self, nodes) -> None:
        nodes = np.setdiff1d(np.asarray(nodes, np.int64), self.nodes)
        if nodes.size:
            self.nodes = np.concatenate([self.nodes, nodes])
            order = np.argsort(self.nodes, kind="stable")
            self.nodes = self.nodes[order]
            self.r0 = (self._X[self.nodes] - self.ref0).copy()

    def add_shape(self, kind: str, **p) -> int:
        """Analytic surface in reference (global) coordinates: plane(point, normal),
        cylinder(center, axis, radius, length, inside), sphere(center, radius, inside)."""
        d = {"kind": kind, "inside": bool(p.get("inside", False))}
        if kind == "plane":
            n = np.asarray(p["normal"], float)
            d["p"] = np.asarray(p["point"], float) - self.ref0
            d["n"] = n / np.linalg.norm(n)
        elif kind == "cylinder":
            a = np.asarray(p["axis"], float)
            d["p"] = np.asarray(p["center"], float) - self.ref0
            d["n"] = a / np.linalg.norm(a)
            d["R"] = float(p["radius"])
            d["half"] = 0.5 * float(p.get("length", np.inf))
        elif kind == "sphere":
            d["p"] = np.asarray(p["center"], float) - self.ref0
            d["n"] = np.array([0.0, 0.0, 1.0])
            d["R"] = float(p["radius"])
        else:
            raise ValueError(f"unknown analytic surface {kind!r}")
        self.shapes.append(d)
        return len(self.shapes) - 1

    def shape_params(self, i: int, sp: np.ndarray) -> int:
        from fesnow.names import SHAPES
        d = self.shapes[i]
        Q = self.Q
        sp[0:3] = self.x + Q @ d["p"]
        sp[3:6] = Q @ d["n"]
        sp[6] = d.get("R", 0.0)
        sp[7] = min(d.get("half", 0.0), 1e300)
        sp[8] = 1.0 if d["inside"] else 0.0
        return SHAPES[d["kind"]]

    @property
    def x(self):
        return self.state[S_X:S_X + 3]

    @property
    def Q(self):
        return self.state[S_Q:S_Q + 9].reshape(3, 3)

    @property
    def V(self):
        return self.state[S_V:S_V + 3]

    @property
    def W(self):
        return self.state[S_W:S_W + 3]

    def add_contact(self, F, M, k) -> None:
        """An analytic contact surface of this body reports its reaction (force, moment about x_O) and the
        summed stiffness of its active springs."""
        self.f_contact += F
        self.m_contact += M
        self.k_contact[0] += k

    # --- mass -----------------------------------------------------------------------------------
    def mass_properties(self, solver):
        """(M, S, J) about the current reference point, with the slave nodes' current lumped masses."""
        s = solver.state
        _resultant(self.nodes, solver.model.X, s.u, s.fext, s.fint, solver.mass, np.zeros(3), self.x, self._res)
        r = self._res
        Q = self.Q
        M = self.M0 + r[6]
        c = Q @ self.c0
        S = self.M0 * c + r[7:10]
        J = Q @ self.J0 @ Q.T + r[10:19].reshape(3, 3)
        return M, S, J

    # --- stage drive ----------------------------------------------------------------------------
    def set_drive(self, solver, entries=()) -> None:
        """entries: (dof index 0..5, kind, value, amplitude index); loads: kind 'force'; a dashpot on a
        free dof: kind 'damping' (value c, the load -c a(t) v with the entry's amplitude a)."""
        self.drive_kind[:] = FREE
        self.drive_value[:] = 0.0
        self.drive_amp[:] = 0
        self.load_value[:] = 0.0
        self.load_amp[:] = 0
        self.damping[:] = 0.0
        self.damping_amp[:] = 0
        for d, kind, value, a in entries:
            if kind == "damping":
                self.damping[d] = value
                self.damping_amp[d] = a
            elif kind == "force":
                self.load_value[d] = value
                self.load_amp[d] = a
            else:
                self.drive_kind[d] = DRIVE_KINDS[kind]
                self.drive_value[d] = value
                self.drive_amp[d] = a
        M, S, J = self.mass_properties(solver)
        for d in range(6):
            if self.drive_kind[d] == FREE:
                ok = M > 0 if d < 3 else J[d - 3, d - 3] > 0
                if not ok:
                    raise ValueError(f"{self.kind} {self.name!r}: dof {RIGID_DOFS[d]!r} is free but the body has no "
                                     f"{'mass' if d < 3 else 'inertia about that axis'}; give "
                                     f"{'mass_kg' if d < 3 else 'inertia_kgm2'} or fix/prescribe the dof")
        self.idx = solver.drive.reserve_translations(self.nodes, f"{self.kind} {self.name!r}") \
            if self.nodes.size else np.zeros((0, 3), np.int64)
        self._katt = None
        self._all_fixed = bool((self.drive_kind == FIXED).all() and not self.V.any() and not self.W.any())

    def set_initial_velocity(self, V=None, W=None) -> None:
        if V is not None:
            self.state[S_V:S_V + 3] = V
        if W is not None:
            self.state[S_W:S_W + 3] = W

    # --- the step -------------------------------------------------------------------------------
    def apply(self, solver, dt: float) -> None:
        s = solver.state
        st = self.state
        dta = 0.5 * (s.dt_prev + dt)
        _resultant(self.nodes, solver.model.X, s.u, s.fext, s.fint, solver.mass, solver.drive.g_now, self.x, self._res)
        r = self._res
        if self._all_fixed:  # a fixed body at rest (the road): the reaction is minus the resultant
            load = self.load_value * solver.drive.amp_now[self.load_amp]
            st[S_REAC:S_REAC + 3] = -(r[0:3] + self.f_contact + load[:3] + self.M0 * solver.drive.g_now)
            c = self.Q @ self.c0
            st[S_REAC + 3:S_REAC + 6] = -(r[3:6] + self.m_contact + load[3:] + _cross(c, self.M0 * solver.drive.g_now))
            st[S_RES:S_RES + 6] = -st[S_REAC:S_REAC + 6]
            st[S_V:S_V + 6] = 0.0
            st[S_P:S_P + 12] = 0.0
            if self.nodes.size and dt > 0:
                _slave_velocity(self.nodes, self.r0, solver.model.X, s.u, self.x, self.Q, dt, self.idx,
                                solver.drive.u.vel)
            self.f_contact[:] = 0.0
            self.m_contact[:] = 0.0
            self.k_contact[1] = self.k_contact[0]
            self.k_contact[0] = 0.0
            return
        Q = self.Q.copy()
        xo = self.x.copy()
        V = self.V.copy()
        W = self.W.copy()
        M = self.M0 + r[6]
        c = Q @ self.c0
        S = self.M0 * c + r[7:10]
        J = Q @ self.J0 @ Q.T + r[10:19].reshape(3, 3)
        load = self.load_value * solver.drive.amp_now[self.load_amp] \
            - self.damping * solver.drive.amp_now[self.damping_amp] * np.concatenate([V, W])
        F = r[0:3] + self.f_contact + load[:3] + self.M0 * solver.drive.g_now
        Mo = r[3:6] + self.m_contact + load[3:] + _cross(c, self.M0 * solver.drive.g_now)
        A = np.zeros((6, 6))
        A[:3, :3] = M * np.eye(3)
        A[:3, 3:] = -skew(S)
        A[3:, :3] = skew(S)
        A[3:, 3:] = J
        rhs = np.concatenate([F - _cross(W, _cross(W, S)), Mo - _cross(W, J @ W)])
        vel = np.concatenate([V, W])
        kind = self.drive_kind
        pres = kind != FREE
        target = np.zeros(6)
        for d in range(6):
            if kind[d] == FIXED:
                target[d] = 0.0
            elif kind[d] == VELOCITY:
                target[d] = self.drive_value[d] * solver.drive.amp_mid[self.drive_amp[d]]
            elif kind[d] == DISPLACEMENT:
                target[d] = self.drive_value[d] * solver.drive.amp_rate[self.drive_amp[d]]
        acc = np.zeros(6)
        if dta > 0:
            acc[pres] = (target[pres] - vel[pres]) / dta
        free = ~pres
        if free.any():
            Af = A[np.ix_(free, free)]
            bf = rhs[free] - A[np.ix_(free, pres)] @ acc[pres]
            acc[free] = np.linalg.solve(Af, bf)
            # second order in the velocity terms: evaluate them once more at t^n, w^n = w + dt_avg/2 alpha
            Wn_ = W + 0.5 * dta * acc[3:]
            rhs = np.concatenate([F - _cross(Wn_, _cross(Wn_, S)), Mo - _cross(Wn_, J @ Wn_)])
            bf = rhs[free] - A[np.ix_(free, pres)] @ acc[pres]
            acc[free] = np.linalg.solve(Af, bf)
            if s.kd_restart and solver.drive.kinetic_damping:
                # kinetic damping restarts the body's free dofs from rest too (Solver._kinetic_restart)
                vel[free] = -0.5 * s.dt_prev * acc[free]
        reac = np.zeros(6)
        reac[pres] = A[pres] @ acc - rhs[pres]
        vnew = vel + dta * acc
        vnew[pres] = target[pres]
        # momentum (P = M V + w x S, H_O = S x V + J w) and their rates, for the history
        P_old = M * V + _cross(W, S)
        H_old = _cross(S, V) + J @ W
        Vn, Wn = vnew[:3], vnew[3:]
        P_new = M * Vn + _cross(Wn, S)
        H_new = _cross(S, Vn) + J @ Wn
        if dta > 0:
            st[S_DP:S_DP + 3] = (P_new - P_old) / dta
            st[S_DH:S_DH + 3] = (H_new - H_old) / dta
        st[S_P:S_P + 3] = P_new
        st[S_H:S_H + 3] = H_new
        # work of the loads and drive reactions at O (trapezoid on the mid-step velocity)
        vm = 0.5 * (vel + vnew)
        st[S_WLOAD] += dta * float(np.concatenate([load[:3] + self.M0 * solver.drive.g_now, load[3:]]) @ vm)
        st[S_WREAC] += dta * float(reac @ vm)
        st[S_KE] = 0.5 * self.M0 * float((Vn + _cross(Wn, c)) @ (Vn + _cross(Wn, c))) \
            + 0.5 * float(Wn @ (Q @ self.J0 @ Q.T) @ Wn)
        st[S_REAC:S_REAC + 6] = reac
        st[S_RES:S_RES + 3] = F
        st[S_RES + 3:S_RES + 6] = Mo
        st[S_V:S_V + 3] = Vn
        st[S_W:S_W + 3] = Wn
        if dt > 0:
            xn = xo + dt * Vn
            Qn = rotation(Wn * dt) @ Q
            st[S_X:S_X + 3] = xn
            st[S_Q:S_Q + 9] = Qn.reshape(-1)
            if self.nodes.size:
                _slave_velocity(self.nodes, self.r0, solver.model.X, s.u, xn, Qn, dt, self.idx, solver.drive.u.vel)
        self.f_contact[:] = 0.0
        self.m_contact[:] = 0.0
        self.k_contact[1] = self.k_contact[0]
        self.k_contact[0] = 0.0

    def free_residual(self) -> float:
        """|resultant| on the free dofs without the dashpots (force, and moment divided by the body's radius
        of gyration sqrt(J/M) so that it is a force too): zero in static equilibrium. (A dashpot balances
        the load of a body that creeps at its terminal speed; that is not equilibrium.)"""
        free = self.drive_kind == FREE
        if not free.any():
            return 0.0
        r = self.state[S_RES:S_RES + 6] + self.damping * self.state[S_V:S_V + 6]  # static: without the dashpot
        if free[3:].any():
            M, S, J = self.mass_properties_cached()
            rg = np.sqrt(max(float(np.trace(J)) / 3.0, 1e-300) / max(M, 1e-300))
            r[3:] /= rg
        return float(np.linalg.norm(r[free]))

    def mass_properties_cached(self):
        r = self._res
        Q = self.Q
        return self.M0 + r[6], self.M0 * (Q @ self.c0) + r[7:10], Q @ self.J0 @ Q.T + r[10:19].reshape(3, 3)

    # --- stable time step -----------------------------------------------------------------------
    def attached_stiffness(self, solver) -> tuple[float, float]:
        """Stiffness of the elements that join the body to deformable material: for every element with
        some but not all of its nodes on the body, k = m_a (2/dt_e)^2 at each body node a (dt_e the
        element's stable step, m_a its mass share): (sum k, sum k |r|^2)."""
        if self._katt is not None:
            return self._katt
        on = np.zeros(solver.model.nn, bool)
        on[self.nodes] = True
        kt = kr = 0.0
        x = solver.model.X + solver.state.u
        for b, bs in zip(solver.model.blocks, solver.state.blocks):
            inb = on[b.conn]
            part = inb.any(axis=1) & ~inb.all(axis=1)
            if not part.any():
                continue
            dte = bs["dte"][part]
            ok = np.isfinite(dte) & (dte > 0)
            if not ok.any():
                continue
            mw = b.props[0] * b.mass_scale[part][:, None] * b.nodal_mass_w[part]
            k = mw * (2.0 / np.where(ok, dte, np.inf))[:, None] ** 2 * inb[part]
            r = x[b.conn[part]] - self.x
            kt += float(k.sum())
            kr += float((k * (r * r).sum(axis=2)).sum())
        self._katt = (kt, kr)
        return self._katt

    def stable_dt(self, solver) -> float:
        """2 sqrt(M/k) for the free translations and 2 sqrt(J/k_r) for the free rotations, with k the
        attached element stiffness plus last step's active contact stiffness on analytic surfaces."""
        kind = self.drive_kind
        if (kind != FREE).all():
            return np.inf
        kt, kr = self.attached_stiffness(solver)
        kt += self.k_contact[1]
        M, S, J = self.mass_properties(solver)
        dt = np.inf
        if (kind[:3] == FREE).any() and kt > 0 and M > 0:
            dt = min(dt, 2.0 * np.sqrt(M / kt))
        if (kind[3:] == FREE).any() and kr > 0:
            jmin = float(np.linalg.eigvalsh(J).min())
            if jmin > 0:
                dt = min(dt, 2.0 * np.sqrt(jmin / kr))
        return dt

    # --- outputs --------------------------------------------------------------------------------
    def history(self) -> dict[str, float]:
        st, n = self.state, self.name
        row = {}
        for i, ax in enumerate("xyz"):
            row[f"RB_{n}_U_{ax}"] = float(st[S_X + i] - self.ref0[i])
        for i, d in enumerate(RIGID_DOFS):
            row[f"RB_{n}_V_{d}"] = float(st[S_V + i]) if i < 3 else float(st[S_W + i - 3])
        for i, d in enumerate(RIGID_DOFS):
            row[f"RB_{n}_RF_{d}"] = float(st[S_REAC + i])
        for i, ax in enumerate("xyz"):
            row[f"RB_{n}_dP_{ax}"] = float(st[S_DP + i])
        for i, ax in enumerate("xyz"):
            row[f"RB_{n}_dH_{ax}"] = float(st[S_DH + i])
        row[f"RB_{n}_KE"] = float(st[S_KE])
        row[f"RB_{n}_W_load"] = float(st[S_WLOAD])
        row[f"RB_{n}_W_drive"] = float(st[S_WREAC])
        return row

    def health(self) -> dict:
        return {"reaction": self.state[S_REAC:S_REAC + 6].tolist(), "position_m": self.x.tolist(),
                "mass_kg": float(self.M0 + 0.0)}

    def state_arrays(self) -> dict[str, np.ndarray]:
        return {"state": self.state, "k_contact": self.k_contact}
