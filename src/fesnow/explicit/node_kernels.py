"""Nodal kernels of the central-difference scheme (Belytschko, Liu & Moran 2014, Box 6.1).

    a^n = M^-1 (f_ext^n - f_int^n),   v^(n+1/2) = v^(n-1/2) + dt_avg a^n,   u^(n+1) = u^n + dt v^(n+1/2)

with dt_avg = (dt^(n-1/2) + dt^(n+1/2))/2. Mass-proportional damping f_d = -alpha M v uses the
time-centred form v^(n+1/2) = ((1 - alpha dt/2) v^(n-1/2) + dt a) / (1 + alpha dt/2) (Underwood, dynamic
relaxation). Prescribed degrees of freedom take their velocity from ``bc_vel`` and report the reaction
R = M (v^(n+1/2) - v^(n-1/2))/dt_avg - (f_ext - f_int). Energies are returned per chunk: the kinetic
energy at t^n, the internal work of f_int, the external work of f_ext + R and the damping
dissipation, each by the trapezoid rule split into the half steps before and after t^n:
W^(n+1) = W^n + (f^n + f^(n+1))/2 . (u^(n+1) - u^n).
"""
from __future__ import annotations

import numpy as np
from numba import njit, prange

from fesnow.chunks import chunk_range
from fesnow.elements.scatter import fill_bc_velocity, gather_add  # noqa: F401 (the solver's nk.*)

OUT_KE, OUT_WEXT_OLD, OUT_WEXT_NEW, OUT_DAMP, OUT_WINT_OLD, OUT_WINT_NEW = range(6)
NODE_OUT_WIDTH = 6


@njit(parallel=True, cache=True)
def fill_zero(a):
    flat = a.reshape(-1)
    for i in prange(flat.shape[0]):
        flat[i] = 0.0


@njit(parallel=True, cache=True)
def central_difference(m, u, v, fint, fext, bc_map, bc_vel, g, alpha, dt_prev, dt_next, R, out):
    nn = m.shape[0]
    nch = out.shape[0]
    dta = 0.5 * (dt_prev + dt_next)
    cd1 = 1.0 - 0.5 * alpha * dta
    cd2 = 1.0 / (1.0 + 0.5 * alpha * dta)
    for c in prange(nch):
        n0, n1 = chunk_range(c, nn, nch)
        ke = 0.0
        wo = 0.0
        wn = 0.0
        io = 0.0
        inn = 0.0
        dd = 0.0
        for i in range(n0, n1):
            mi = m[i]
            for d in range(3):
                vo = v[i, d]
                fx = fext[i, d] + mi * g[d]
                k = bc_map[i, d]
                if k < 0:
                    a = (fx - fint[i, d]) / mi
                    vn = (cd1 * vo + dta * a) * cd2
                    r = 0.0
                else:
                    vn = bc_vel[k]
                    r = mi * (vn - vo) / dta - (fx - fint[i, d]) if dta > 0.0 else 0.0
                vm = 0.5 * (vo + vn)
                ke += 0.5 * mi * vm * vm
                if k < 0:
                    dd += alpha * mi * vm * vm * dta
                ft = fx + r
                wo += 0.5 * ft * dt_prev * vo
                wn += 0.5 * ft * dt_next * vn
                fi = fint[i, d]
                io += 0.5 * fi * dt_prev * vo
                inn += 0.5 * fi * dt_next * vn
                R[i, d] = r
                v[i, d] = vn
                u[i, d] += dt_next * vn
        out[c, OUT_KE] = ke
        out[c, OUT_WEXT_OLD] = wo
        out[c, OUT_WEXT_NEW] = wn
        out[c, OUT_DAMP] = dd
        out[c, OUT_WINT_OLD] = io
        out[c, OUT_WINT_NEW] = inn


@njit(cache=True)
def kinetic_energy(m, v):
    s = 0.0
    for i in range(m.shape[0]):
        s += 0.5 * m[i] * (v[i, 0] ** 2 + v[i, 1] ** 2 + v[i, 2] ** 2)
    return s


@njit(cache=True)
def add_point_loads(nodes, dofs, scale, amp_index, amp_values, f):
    for k in range(nodes.shape[0]):
        f[nodes[k], dofs[k]] += scale[k] * amp_values[amp_index[k]]


@njit(parallel=True, cache=True)
def pressure_forces(faces, X, u, pressure, ff):
    """Follower pressure on quad faces: f_a = -p int N_a (x_xi x x_eta) dxi deta, integrated exactly by
    2x2 Gauss points (the integrand is quadratic in each coordinate). Positive p pushes against the
    face normal given by the right-hand rule of the face's node order (Abaqus convention)."""
    g = 1.0 / np.sqrt(3.0)
    for k in prange(faces.shape[0]):
        p = pressure[k]
        for a in range(4):
            for i in range(3):
                ff[k, a, i] = 0.0
        for q in range(4):
            xi = -g if (q == 0 or q == 3) else g
            et = -g if q < 2 else g
            t0 = t1 = t2 = s0 = s1 = s2 = 0.0
            for a in range(4):
                ax = -1.0 if (a == 0 or a == 3) else 1.0
                ay = -1.0 if a < 2 else 1.0
                n = faces[k, a]
                dxi = 0.25 * ax * (1.0 + ay * et)
                det_ = 0.25 * ay * (1.0 + ax * xi)
                x0 = X[n, 0] + u[n, 0]
                x1 = X[n, 1] + u[n, 1]
                x2 = X[n, 2] + u[n, 2]
                t0 += dxi * x0
                t1 += dxi * x1
                t2 += dxi * x2
                s0 += det_ * x0
                s1 += det_ * x1
                s2 += det_ * x2
            c0 = t1 * s2 - t2 * s1
            c1 = t2 * s0 - t0 * s2
            c2 = t0 * s1 - t1 * s0
            for a in range(4):
                ax = -1.0 if (a == 0 or a == 3) else 1.0
                ay = -1.0 if a < 2 else 1.0
                na = 0.25 * (1.0 + ax * xi) * (1.0 + ay * et)
                ff[k, a, 0] -= p * na * c0
                ff[k, a, 1] -= p * na * c1
                ff[k, a, 2] -= p * na * c2


@njit(cache=True)
def scatter_faces(faces, ff, f):
    for k in range(faces.shape[0]):
        for a in range(4):
            n = faces[k, a]
            f[n, 0] += ff[k, a, 0]
            f[n, 1] += ff[k, a, 1]
            f[n, 2] += ff[k, a, 2]
