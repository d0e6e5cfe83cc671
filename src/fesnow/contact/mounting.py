"""Compliant stud mounting: each body of a :class:`fesnow.rigid.group.RigidGroup` is held by its host
nodes through a spring-dashpot, not tied to them (docs/tire_model.md, "Stud mounting").

**Host reference (distributing coupling).** The host nodes a of body k (its ``nodes`` set: the 8
nodes of the tread element holding the stud and the tread nodes inside it) define a point and a
frame: the centroid x_h = (1/n) sum_a x_a and a rotation R_h integrated from the master-patch rigid
spin of :mod:`fesnow.contact.tie`, omega_h = J^-1 sum_a r_a x v_a, r_a = x_a - x_h,
J = sum_a (|r_a|^2 I - r_a r_a^T) (the least-squares rigid fit of the host velocities):
R_h^(n) = exp([omega_h^(n-1/2) dt]x) R_h^(n-1), J and r_a at x^n (sum_a r_a x v_a is the same at
x^n and x^(n-1/2), since the r_a change by dt (v_a - v_h) and sum_a (v_a - v_h) x v_a = 0).

**Connector.** With x_O, Q the body's reference point and rotation, c0 = x_O(0) - x_h(0) and
r = x_O - x_h:

* translation: d_l = R_h^T (x_O - x_h) - c0 (in the host frame), E_t = 1/2 d_l . K_t d_l,
  K_t = k_lat (I - a a^T) + k_ax a a^T, a the body's axis at t = 0;
* rotation: theta = log(R_h^T Q) (rotation vector), E_r = 1/2 theta . K_r theta,
  K_r = k_tilt (I - a a^T) + k_tor a a^T.

The generalised forces are the exact gradients (delta R = [delta phi]x R): with f = R_h K_t d_l and
m = J_l^-T(theta) K_r theta (J_l the left Jacobian of SO(3), J_l^-1 = I - 1/2 [theta]x +
(1/theta^2 - (1 + cos theta) / (2 theta sin theta)) [theta]x^2; e.g. Sola, Deray & Atchuthan 2018,
"A micro Lie theory for state estimation in robotics", Eq. 146):

    body:  F_O = -f,  T_O = -R_h m;          host:  F_h = f,  T_h = r x f + R_h m.

F_O + F_h = 0 and x_O x F_O + T_O + x_h x F_h + T_h = 0: the connector conserves linear and angular
momentum exactly. A dashpot adds f_d = R_h C_t R_h^T v_rel, v_rel = V_O - v_h - omega_h x r, and
m_d = R_h C_r R_h^T (w_O - omega_h) (velocities at t^(n-1/2)), C = 2 zeta sqrt(k m) per mode with m
the body's mass or principal inertia; its dissipation sum (f_d . v_rel + m_d . w_rel) dt is booked.
The host's share goes to its nodes as the transpose of the coupling's velocity map,
f_a = F_h / n + (J^-1 T_h) x r_a (the moment transfer of :func:`fesnow.contact.tie_rotation._rot_forces`,
called here), so sum_a f_a = F_h, sum_a r_a x f_a = T_h and sum_a f_a . v_a = F_h . v_h +
T_h . omega_h (the coupling itself does no work).

**Energy.** The host forces are external forces of the nodal update; their work, booked by the
solver in W_ext, is handed back through :meth:`Mounting.take_fext_work` (computed in the solver's
own split of old and pending halves, from the generalised forces and the host velocities), and
:meth:`Mounting.energy` books E = KE_bodies - W_other + E_t + E_r + D: the bodies' own kinetic
energy (at t^n, mid-step velocities), less the work of their other forces (facets, gravity), plus
the connector's spring energy and dashpot dissipation. The solver's balance then closes over the
bodies too (tests/test_rigid_group.py).

**Stable step.** Per mode the connector and its two ends form a rank-one system:
omega^2 = k (1/m_body + sum_a g_a^2 / m_a), g_a = 1/n for a translation and |r_a| / lambda_min(J)
(>= ||J^-1 [r_a]x||) for a rotation, so dt <= 2 / omega (sqrt(1 + zeta^2) - zeta) (central
difference with a dashpot; Belytschko, Liu & Moran 2000, Eq. 6.2.14).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from fesnow.explicit.protocol import ForceTerm
from fesnow.linalg3 import rotate_rodrigues
from fesnow.rigid.group_kernels import G_KE, G_WOTH

from .tie_rotation import _rot_forces

# host state row per body: R_h (9), previous F_h (3), T_h (3), J^-1 (9)
H_R, H_FP, H_TP, H_JP = 0, 9, 12, 15
NH = 24
# accumulators: pending host work, dashpot dissipation, spring energy, steps since R_h update
A_WHOST, A_DISS, A_ESPR = 0, 1, 2
NA = 4


# --- stiffness of a rigid cylinder embedded in rubber ------------------------------------------------
def tread_shear_modulus() -> float:
    """mu0 = 2 (C10 + C01) of the tread Mooney-Rivlin preset (thesis Table 3.2): 0.883 MPa."""
    return 2.0 * (406_962.0 + 34_680.0)


def cylinder_stiffness(G: float, radius_m: float, length_m: float, nu: float = 0.5) -> dict:
    """Static stiffness of a rigid cylinder (radius r0, embedded length L) in an elastic medium of
    shear modulus G (docs/tire_model.md, "Stud mounting"):

    * axial, Randolph & Wroth (1978): k_ax = 2 pi G L / ln(r_m / r0) + 4 G r0 / (1 - nu) (shaft and
      base), r_m = 2.5 L (1 - nu);
    * lateral and rocking, circular foundation embedded to depth L in a half-space (Elsabee & Morray
      1977, as tabulated by Gazetas 1991): k_lat = 8 G r0 / (2 - nu) (1 + 2 L / (3 r0)),
      k_tilt = 8 G r0^3 / (3 (1 - nu)) (1 + 2 L / r0);
    * torsion: 4 pi G r0^2 L (shaft: u_theta = phi r0^2 / r in an infinite medium) + 16 G r0^3 / 3
      (base: Reissner-Sagoci disc)."""
    r0, L = float(radius_m), float(length_m)
    rm = 2.5 * L * (1.0 - nu)
    k_ax = 2.0 * math.pi * G * L / math.log(rm / r0) + 4.0 * G * r0 / (1.0 - nu)
    k_lat = 8.0 * G * r0 / (2.0 - nu) * (1.0 + 2.0 * L / (3.0 * r0))
    k_tilt = 8.0 * G * r0 ** 3 / (3.0 * (1.0 - nu)) * (1.0 + 2.0 * L / r0)
    k_tor = 4.0 * math.pi * G * r0 ** 2 * L + 16.0 * G * r0 ** 3 / 3.0
    return {"axial_N_per_m": k_ax, "lateral_N_per_m": k_lat, "tilt_Nm_per_rad": k_tilt,
            "torsion_Nm_per_rad": k_tor}


#: defaults: the 8 mm stud body (radius 4 mm, length 8 mm; StudSpec) in the tread (G = 0.883 MPa)
DEFAULT_STIFFNESS = cylinder_stiffness(tread_shear_modulus(), 0.004, 0.008)
DEFAULT_DAMPING_RATIO = 0.1


@dataclass(frozen=True)
class MountingSpec:
    axial_N_per_m: float = DEFAULT_STIFFNESS["axial_N_per_m"]
    lateral_N_per_m: float = DEFAULT_STIFFNESS["lateral_N_per_m"]
    tilt_Nm_per_rad: float = DEFAULT_STIFFNESS["tilt_Nm_per_rad"]
    torsion_Nm_per_rad: float = DEFAULT_STIFFNESS["torsion_Nm_per_rad"]
    damping_ratio: float = DEFAULT_DAMPING_RATIO

    def connect(self, group, X, hosts, axes) -> "Mounting":
        """The connectors of a RigidGroup's bodies to their host nodes (the group calls this, so the
        rigid package needs no import of the contact package)."""
        return Mounting(group, X, hosts, self, axes)


# --- kernel ---------------------------------------------------------------------------------------
@njit(cache=True)
def _log_so3(R, th):
    """Rotation vector of R (|theta| < pi)."""
    w0 = 0.5 * (R[2, 1] - R[1, 2])
    w1 = 0.5 * (R[0, 2] - R[2, 0])
    w2 = 0.5 * (R[1, 0] - R[0, 1])
    c = 0.5 * (R[0, 0] + R[1, 1] + R[2, 2] - 1.0)
    s = math.sqrt(w0 * w0 + w1 * w1 + w2 * w2)
    a = math.atan2(s, c)
    f = a / s if s > 1e-8 else 1.0 + a * a / 6.0
    th[0] = f * w0
    th[1] = f * w1
    th[2] = f * w2


@njit(cache=True)
def _jl_inv_t(th, m, out):
    """out = J_l^-T(theta) m = m + 1/2 theta x m + beta theta x (theta x m)."""
    a2 = th[0] * th[0] + th[1] * th[1] + th[2] * th[2]
    a = math.sqrt(a2)
    if a < 1e-4:
        beta = 1.0 / 12.0 + a2 / 720.0
    else:
        beta = 1.0 / a2 - (1.0 + math.cos(a)) / (2.0 * a * math.sin(a))
    c0 = th[1] * m[2] - th[2] * m[1]
    c1 = th[2] * m[0] - th[0] * m[2]
    c2 = th[0] * m[1] - th[1] * m[0]
    d0 = th[1] * c2 - th[2] * c1
    d1 = th[2] * c0 - th[0] * c2
    d2 = th[0] * c1 - th[1] * c0
    out[0] = m[0] + 0.5 * c0 + beta * d0
    out[1] = m[1] + 0.5 * c1 + beta * d1
    out[2] = m[2] + 0.5 * c2 + beta * d2


@njit(cache=True)
def _rot_apply(R, x, y, transpose):
    for i in range(3):
        s = 0.0
        for k in range(3):
            s += (R[k, i] if transpose else R[i, k]) * x[k]
        y[i] = s


@njit(cache=True)
def mount_forces(hptr, hcol, X, u, v, dt_prev, dt, update, bst, c0, Kt, Kr, Ct, Cr, hst, Jinv, xc, mom,
                 fext, fb, acc, scr):
    """Host frames to t^n, connector forces at t^n: the host's share into ``fext``, the bodies'
    (F_O, T_O) into ``fb`` (B, 6); the host work the solver books at this step into acc[A_WHOST].
    ``bst``: the group's body state (x_O at column 0, Q at 3, V at 12, w at 15). ``scr`` (80,)."""
    B = hptr.shape[0] - 1
    for b in range(B):
        mom[b, 0] = 0.0
        mom[b, 1] = 0.0
        mom[b, 2] = 0.0
    _rot_forces(hptr, hcol, X, u, mom, fext, Jinv, xc)  # centroids and J^-1 at x^n (no force: mom = 0)
    R = scr[0:9].reshape(3, 3)
    Rn = scr[9:18].reshape(3, 3)
    Rt = scr[18:27].reshape(3, 3)
    Rr = scr[27:36].reshape(3, 3)
    Q = scr[36:45].reshape(3, 3)
    t1 = scr[45:48]
    t2 = scr[48:51]
    th = scr[51:54]
    mm = scr[54:57]
    phi = scr[57:60]
    f = scr[60:63]
    tq = scr[63:66]
    e_spr = 0.0
    w_host = 0.0
    diss = 0.0
    dta = 0.5 * (dt_prev + dt)
    for b in range(B):
        p0 = hptr[b]
        p1 = hptr[b + 1]
        n = p1 - p0
        vh0 = vh1 = vh2 = 0.0
        s0 = s1 = s2 = 0.0
        for p in range(p0, p1):
            a = hcol[p]
            vh0 += v[a, 0]
            vh1 += v[a, 1]
            vh2 += v[a, 2]
            r0 = X[a, 0] + u[a, 0] - xc[b, 0]
            r1 = X[a, 1] + u[a, 1] - xc[b, 1]
            r2 = X[a, 2] + u[a, 2] - xc[b, 2]
            s0 += r1 * v[a, 2] - r2 * v[a, 1]
            s1 += r2 * v[a, 0] - r0 * v[a, 2]
            s2 += r0 * v[a, 1] - r1 * v[a, 0]
        vh0 /= n
        vh1 /= n
        vh2 /= n
        om0 = Jinv[b, 0, 0] * s0 + Jinv[b, 0, 1] * s1 + Jinv[b, 0, 2] * s2
        om1 = Jinv[b, 1, 0] * s0 + Jinv[b, 1, 1] * s1 + Jinv[b, 1, 2] * s2
        om2 = Jinv[b, 2, 0] * s0 + Jinv[b, 2, 1] * s1 + Jinv[b, 2, 2] * s2
        # pending half of last step's host forces (their J^-1 at x^(n-1)), as the solver books them
        wp = hst[b, H_FP] * vh0 + hst[b, H_FP + 1] * vh1 + hst[b, H_FP + 2] * vh2
        for i in range(3):
            wj = 0.0
            for k in range(3):
                wj += hst[b, H_JP + 3 * i + k] * hst[b, H_TP + k]
            wp += wj * (s0 if i == 0 else (s1 if i == 1 else s2))
        w_host += 0.5 * dt_prev * wp
        for i in range(3):
            for k in range(3):
                R[i, k] = hst[b, H_R + 3 * i + k]
                Q[i, k] = bst[b, 3 + 3 * i + k]
        if update and dt_prev > 0.0:
            phi[0] = om0 * dt_prev
            phi[1] = om1 * dt_prev
            phi[2] = om2 * dt_prev
            rotate_rodrigues(phi, R, Rn, Rt)
            for i in range(3):
                for k in range(3):
                    R[i, k] = Rn[i, k]
                    hst[b, H_R + 3 * i + k] = Rn[i, k]
        # translation spring: d_l = R^T (x_O - x_h) - c0, f = R Kt d_l
        rx0 = bst[b, 0] - xc[b, 0]
        rx1 = bst[b, 1] - xc[b, 1]
        rx2 = bst[b, 2] - xc[b, 2]
        t1[0] = rx0
        t1[1] = rx1
        t1[2] = rx2
        _rot_apply(R, t1, t2, True)
        for i in range(3):
            t2[i] -= c0[b, i]
        for i in range(3):
            t1[i] = Kt[b, i, 0] * t2[0] + Kt[b, i, 1] * t2[1] + Kt[b, i, 2] * t2[2]
        e_spr += 0.5 * (t1[0] * t2[0] + t1[1] * t2[1] + t1[2] * t2[2])
        _rot_apply(R, t1, f, False)
        # rotation spring: theta = log(R^T Q), m = R J_l^-T K_r theta
        for i in range(3):
            for k in range(3):
                Rr[i, k] = R[0, i] * Q[0, k] + R[1, i] * Q[1, k] + R[2, i] * Q[2, k]
        _log_so3(Rr, th)
        for i in range(3):
            t1[i] = Kr[b, i, 0] * th[0] + Kr[b, i, 1] * th[1] + Kr[b, i, 2] * th[2]
        e_spr += 0.5 * (t1[0] * th[0] + t1[1] * th[1] + t1[2] * th[2])
        _jl_inv_t(th, t1, mm)
        _rot_apply(R, mm, tq, False)
        # dashpot on the relative velocities at t^(n-1/2), in the host frame
        vr0 = bst[b, 12] - vh0 - (om1 * rx2 - om2 * rx1)
        vr1 = bst[b, 13] - vh1 - (om2 * rx0 - om0 * rx2)
        vr2 = bst[b, 14] - vh2 - (om0 * rx1 - om1 * rx0)
        t1[0] = vr0
        t1[1] = vr1
        t1[2] = vr2
        _rot_apply(R, t1, t2, True)
        for i in range(3):
            mm[i] = Ct[b, i, 0] * t2[0] + Ct[b, i, 1] * t2[1] + Ct[b, i, 2] * t2[2]
        _rot_apply(R, mm, t1, False)  # f_d
        diss += dta * (t1[0] * vr0 + t1[1] * vr1 + t1[2] * vr2)
        for i in range(3):
            f[i] += t1[i]
        t1[0] = bst[b, 15] - om0
        t1[1] = bst[b, 16] - om1
        t1[2] = bst[b, 17] - om2
        wr0, wr1, wr2 = t1[0], t1[1], t1[2]
        _rot_apply(R, t1, t2, True)
        for i in range(3):
            mm[i] = Cr[b, i, 0] * t2[0] + Cr[b, i, 1] * t2[1] + Cr[b, i, 2] * t2[2]
        _rot_apply(R, mm, t1, False)  # m_d
        diss += dta * (t1[0] * wr0 + t1[1] * wr1 + t1[2] * wr2)
        for i in range(3):
            tq[i] += t1[i]
        # generalised forces: body -f, -tq; host f, r x f + tq
        th0 = rx1 * f[2] - rx2 * f[1] + tq[0]
        th1 = rx2 * f[0] - rx0 * f[2] + tq[1]
        th2 = rx0 * f[1] - rx1 * f[0] + tq[2]
        for i in range(3):
            fb[b, i] = -f[i]
            fb[b, 3 + i] = -tq[i]
        mom[b, 0] = -th0
        mom[b, 1] = -th1
        mom[b, 2] = -th2
        for p in range(p0, p1):
            a = hcol[p]
            fext[a, 0] += f[0] / n
            fext[a, 1] += f[1] / n
            fext[a, 2] += f[2] / n
        # old half of this step's host forces, and keep them for the pending half
        wo = f[0] * vh0 + f[1] * vh1 + f[2] * vh2
        wo += th0 * om0 + th1 * om1 + th2 * om2
        w_host += 0.5 * dt_prev * wo
        for i in range(3):
            hst[b, H_FP + i] = f[i]
        hst[b, H_TP] = th0
        hst[b, H_TP + 1] = th1
        hst[b, H_TP + 2] = th2
        for i in range(3):
            for k in range(3):
                hst[b, H_JP + 3 * i + k] = Jinv[b, i, k]
    _rot_forces(hptr, hcol, X, u, mom, fext, Jinv, xc)  # f_a += (J^-1 T_h) x r_a
    acc[A_WHOST] += w_host
    acc[A_DISS] += diss
    acc[A_ESPR] = e_spr


# --- the force term -------------------------------------------------------------------------------
class Mounting(ForceTerm):
    """The connectors of one RigidGroup (module docstring): a solver force term (``add_forces``,
    ``take_fext_work``, ``energy``), registered by the group's ``set_drive``."""

    def __init__(self, group, X, hosts, spec: MountingSpec, axes):
        self.group = group
        self.spec = spec
        B = group.B
        hosts = [np.unique(np.asarray(h, np.int64)) for h in hosts]
        if any(h.size < 3 for h in hosts):
            k = next(i for i, h in enumerate(hosts) if h.size < 3)
            raise ValueError(f"body {group.labels[k]!r}: a compliant mounting needs at least 3 host nodes "
                             f"(got {hosts[k].size})")
        self.hptr = np.concatenate([[0], np.cumsum([h.size for h in hosts])]).astype(np.int64)
        self.hcol = np.concatenate(hosts).astype(np.int64)
        xh = np.array([X[h].mean(axis=0) for h in hosts])
        for k, h in enumerate(hosts):
            r = X[h] - xh[k]
            J = (r * r).sum() * np.eye(3) - r.T @ r
            ev = np.linalg.eigvalsh(J)
            if ev[0] <= 1e-8 * ev[-1]:
                raise ValueError(f"body {group.labels[k]!r}: its host nodes are collinear (no rigid fit)")
        self.c0 = np.ascontiguousarray(group.ref0 - xh)
        a = np.asarray(axes, float).reshape(B, 3)
        a = a / np.linalg.norm(a, axis=1)[:, None]
        aa = np.einsum("bi,bj->bij", a, a)
        I3 = np.eye(3)[None]
        s = spec
        self.Kt = np.ascontiguousarray(s.lateral_N_per_m * (I3 - aa) + s.axial_N_per_m * aa)
        self.Kr = np.ascontiguousarray(s.tilt_Nm_per_rad * (I3 - aa) + s.torsion_Nm_per_rad * aa)
        # dashpots: 2 zeta sqrt(k m) per mode, m the body's mass, I its inertia about the axis / across
        Ja = np.einsum("bi,bij,bj->b", a, group.J0, a)
        Jp = np.maximum(0.5 * (np.trace(group.J0, axis1=1, axis2=2) - Ja), 0.0)
        z = 2.0 * s.damping_ratio
        M = group.M0
        self.Ct = np.ascontiguousarray(z * (np.sqrt(s.lateral_N_per_m * M)[:, None, None] * (I3 - aa)
                                            + np.sqrt(s.axial_N_per_m * M)[:, None, None] * aa))
        self.Cr = np.ascontiguousarray(z * (np.sqrt(s.tilt_Nm_per_rad * Jp)[:, None, None] * (I3 - aa)
                                            + np.sqrt(s.torsion_Nm_per_rad * Ja)[:, None, None] * aa))
        self.Jaxial, self.Jperp = Ja, Jp
        self.state = np.zeros((B, NH))
        self.state[:, H_R:H_R + 9] = np.eye(3).reshape(-1)
        self.acc = np.zeros(NA)
        self.fb = np.zeros((B, 6))
        self._Jinv = np.zeros((B, 3, 3))
        self._xc = np.zeros((B, 3))
        self._mom = np.zeros((B, 3))
        self._scr = np.zeros(80)
        self.dt_stable = np.inf
        self.name = f"{group.name}_mounting"

    @property
    def n_host_nodes(self) -> int:
        return int(np.unique(self.hcol).size)

    def setup(self, solver) -> None:
        """Stable step of the connectors with the solver's nodal masses (module docstring)."""
        X, m = solver.model.X, solver.mass
        rows = np.repeat(np.arange(self.group.B), np.diff(self.hptr))
        n = np.diff(self.hptr)
        xh = np.zeros((self.group.B, 3))
        np.add.at(xh, rows, X[self.hcol])
        xh /= n[:, None]
        r = X[self.hcol] - xh[rows]
        J = np.zeros((self.group.B, 3, 3))
        np.add.at(J, rows, (r * r).sum(1)[:, None, None] * np.eye(3) - r[:, :, None] * r[:, None, :])
        lmin = np.linalg.eigvalsh(J)[:, 0]
        mh = m[self.hcol]
        if not (mh > 0).all():
            raise ValueError(f"rigid_group {self.group.name!r}: a host node of the mounting has no mass")
        st = np.bincount(rows, 1.0 / (n[rows] ** 2 * mh), self.group.B)
        sr = np.bincount(rows, (np.linalg.norm(r, axis=1) / lmin[rows]) ** 2 / mh, self.group.B)
        s = self.spec
        M = self.group.M0
        with np.errstate(divide="ignore"):
            w2 = np.maximum.reduce([s.lateral_N_per_m * (1 / M + st), s.axial_N_per_m * (1 / M + st),
                                    s.tilt_Nm_per_rad * (1 / self.Jperp + sr),
                                    s.torsion_Nm_per_rad * (1 / self.Jaxial + sr)])
        z = s.damping_ratio
        self.dt_modes = 2.0 / np.sqrt(w2) * (np.sqrt(1 + z * z) - z)
        self.dt_stable = float(self.dt_modes.min()) if self.dt_modes.size else np.inf

    def add_forces(self, solver, dt: float) -> None:
        s = solver.state
        mount_forces(self.hptr, self.hcol, solver.model.X, s.u, s.v, s.dt_prev, dt, True, self.group.state,
                     self.c0, self.Kt, self.Kr, self.Ct, self.Cr, self.state, self._Jinv, self._xc, self._mom,
                     s.fext, self.fb, self.acc, self._scr)

    def take_fext_work(self) -> float:
        """Work of the host forces the solver booked in W_ext at this step (moved to energy())."""
        w = float(self.acc[A_WHOST])
        self.acc[A_WHOST] = 0.0
        return w

    def energy(self) -> float:
        """KE of the bodies - work of their other forces + spring energy + dashpot dissipation."""
        st = self.group.state
        return float(st[:, G_KE].sum() - st[:, G_WOTH].sum() + self.acc[A_ESPR] + self.acc[A_DISS])

    def spring_energy(self) -> float:
        return float(self.acc[A_ESPR])

    def dissipation(self) -> float:
        return float(self.acc[A_DISS])
