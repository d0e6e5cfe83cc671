"""Material-point kernels (MLS-MPM with APIC transfers, quadratic B-splines), pure numba over arrays.

One step n of the particle block (``fesnow.mpm.block``), with particles p at x_p^n, half-step
velocities v_p^(n-1/2) (the solver's nodal velocities: particles are nodes of the model), affine
velocities C_p and grid nodes i (spacing h_d per axis, D_p = diag(h_d^2 / 4)):

1. weights w_ip = N(x_i - x_p) (quadratic B-spline, 3 x 3 x 3 nodes), particles binned by stencil
   base (counting sort, deterministic order);
2. P2G:  m_i = sum_p w_ip m_p,  m_i v_i = sum_p w_ip m_p (v_p + C_p (x_i - x_p))  (APIC, Jiang et al.
   2015); wall nodes lose the normal (slip) or every (stick) component;
3. particle stress: L_p = sum_i v_i (x_i - x_p)^T D^-1 w_ip (MLS-MPM, Hu et al. 2018),
   F_p^n = (I + dt L_p) F_p^(n-1), sigma_p = law(F^(n-1), F^n, history) through the one point-kernel
   contract of ``fesnow.materials`` (``dispatch.material_update``), V_p = V0_p det F_p;
4. grid forces f_i = - sum_p V_p sigma_p D^-1 (x_i - x_p) w_ip, a_i = f_i / m_i (walls as in 2);
5. G2P as a nodal force on the particle for the solver's central difference:
   f_int,p = -m_p [ sum_i w_ip a_i + beta (sum_i w_ip v_i - v_p) / dt ],
   C_p <- sum_i w_ip (v_i + dt a_i) (x_i - x_p)^T D^-1.

With beta = 1 the update is APIC: v_p^(n+1/2) = sum_i w_ip (v_i + dt a_i) + dt f_ext,p / m_p (external
and contact forces act on the particles). sum_i w_ip (x_i - x_p) = 0 and sum_i w_ip (x_i - x_p)(x_i -
x_p)^T = D make the transfers conserve linear momentum and reproduce affine velocity fields exactly,
and the force of 4 is the one whose work equals sum_p V_p sigma_p : L_p dt (the strain work).
Every loop over particles is chunked by ``n_chunks`` and every grid loop gathers per node in the
binned order, so results do not depend on the thread count.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from fesnow.chunks import chunk_range

from fesnow.elements.hex8_kernels import (ERR_INVERTED, ERR_MATERIAL, ERR_NAN, ERR_OUTSIDE, OUT_DBV, OUT_DT,
                                          OUT_ERR_CODE, OUT_ERR_ELEM, OUT_WORK)
from fesnow.materials.dispatch import material_update

WALL_FREE, WALL_SLIP, WALL_STICK = 0, 1, 2


@njit(parallel=True, cache=True)
def weights(X, u, nodes, origin, h, dims, base, w, out):
    """Stencil base index and quadratic B-spline weights per particle and axis.

    base[p, d] = floor((x - o)/h - 1/2); w[p, d, a] for nodes base + a, a = 0, 1, 2:
    w0 = (3/2 - f)^2 / 2, w1 = 3/4 - (f - 1)^2, w2 = (f - 1/2)^2 / 2 with f = (x - o)/h - base.
    Returns in out[c, OUT_ERR_*] the first particle whose stencil leaves the grid."""
    n = nodes.shape[0]
    nch = out.shape[0]
    for c in prange(nch):
        p0, p1 = chunk_range(c, n, nch)
        err = -1
        for p in range(p0, p1):
            k = nodes[p]
            for d in range(3):
                s = (X[k, d] + u[k, d] - origin[d]) / h[d]
                if not (s >= 0.5 and s < dims[d] - 1.5):
                    if err < 0:
                        err = p
                    s = 1.0
                b = int(math.floor(s - 0.5))
                f = s - b
                base[p, d] = b
                w[p, d, 0] = 0.5 * (1.5 - f) ** 2
                w[p, d, 1] = 0.75 - (f - 1.0) ** 2
                w[p, d, 2] = 0.5 * (f - 0.5) ** 2
        out[c, OUT_ERR_ELEM] = err
        out[c, OUT_ERR_CODE] = ERR_OUTSIDE if err >= 0 else 0


@njit(cache=True)
def bin_particles(base, dims, count, start, order):
    """Counting sort of the particles by stencil-base cell: particles of cell k are
    order[start[k]:start[k+1]], in increasing particle index (deterministic)."""
    count[:] = 0
    ny = dims[1]
    nz = dims[2]
    n = base.shape[0]
    for p in range(n):
        count[(base[p, 0] * ny + base[p, 1]) * nz + base[p, 2]] += 1
    start[0] = 0
    for k in range(count.shape[0]):
        start[k + 1] = start[k] + count[k]
        count[k] = start[k]
    for p in range(n):
        key = (base[p, 0] * ny + base[p, 1]) * nz + base[p, 2]
        order[count[key]] = p
        count[key] += 1


@njit(parallel=True, cache=True)
def p2g(X, u, v, nodes, mp, C, origin, h, dims, lo, hi, base, w, start, order, wall, gm, gv):
    """Grid mass and APIC momentum, then grid velocity with the wall conditions (step 2).

    Gathered per grid node over the particles binned in the 27 cells that reach it; nodes outside
    [lo, hi] (the particles' stencil box) are set to zero."""
    ny = dims[1]
    nz = dims[2]
    for i in prange(dims[0]):
        for j in range(ny):
            for k in range(nz):
                g = (i * ny + j) * nz + k
                m = 0.0
                q0 = 0.0
                q1 = 0.0
                q2 = 0.0
                if lo[0] <= i <= hi[0] and lo[1] <= j <= hi[1] and lo[2] <= k <= hi[2]:
                    xi0 = origin[0] + i * h[0]
                    xi1 = origin[1] + j * h[1]
                    xi2 = origin[2] + k * h[2]
                    for bi in range(max(i - 2, 0), i + 1):
                        for bj in range(max(j - 2, 0), j + 1):
                            for bk in range(max(k - 2, 0), k + 1):
                                key = (bi * ny + bj) * nz + bk
                                for t in range(start[key], start[key + 1]):
                                    p = order[t]
                                    wp = w[p, 0, i - bi] * w[p, 1, j - bj] * w[p, 2, k - bk] * mp[p]
                                    n = nodes[p]
                                    r0 = xi0 - X[n, 0] - u[n, 0]
                                    r1 = xi1 - X[n, 1] - u[n, 1]
                                    r2 = xi2 - X[n, 2] - u[n, 2]
                                    m += wp
                                    q0 += wp * (v[n, 0] + C[p, 0, 0] * r0 + C[p, 0, 1] * r1 + C[p, 0, 2] * r2)
                                    q1 += wp * (v[n, 1] + C[p, 1, 0] * r0 + C[p, 1, 1] * r1 + C[p, 1, 2] * r2)
                                    q2 += wp * (v[n, 2] + C[p, 2, 0] * r0 + C[p, 2, 1] * r1 + C[p, 2, 2] * r2)
                gm[g] = m
                if m > 0.0:
                    gv[g, 0] = q0 / m
                    gv[g, 1] = q1 / m
                    gv[g, 2] = q2 / m
                else:
                    gv[g, 0] = gv[g, 1] = gv[g, 2] = 0.0
                _wall(wall, i, j, k, gv, g)


@njit(cache=True, inline="always")
def _wall_kind(wall, d, i):
    """Kind of the wall that grid index i along axis d lies on or beyond (0: none)."""
    if i <= wall[d, 0]:
        return wall[d, 2]
    if i >= wall[d, 1]:
        return wall[d, 3]
    return 0


@njit(cache=True, inline="always")
def _wall(wall, i, j, k, a, g):
    """Wall condition on a grid vector a[g] at node (i, j, k): wall[d, 0] / wall[d, 1] hold the lower /
    upper wall's node index along axis d and wall[d, 2] / wall[d, 3] their kinds; a slip wall removes
    the normal component, a stick wall every component."""
    k0 = _wall_kind(wall, 0, i)
    k1 = _wall_kind(wall, 1, j)
    k2 = _wall_kind(wall, 2, k)
    if k0 == WALL_STICK or k1 == WALL_STICK or k2 == WALL_STICK:
        a[g, 0] = a[g, 1] = a[g, 2] = 0.0
        return
    if k0 == WALL_SLIP:
        a[g, 0] = 0.0
    if k1 == WALL_SLIP:
        a[g, 1] = 0.0
    if k2 == WALL_SLIP:
        a[g, 2] = 0.0


@njit(cache=True, inline="always")
def _stencil(q, p, x0, x1, x2, origin, h, ny, nz, base, w):
    """Stencil node q (0..26) of particle p at (x0, x1, x2): its grid index g, weight w_ip and
    D^-1 (x_i - x_p)."""
    a0 = q // 9
    a1 = (q // 3) % 3
    a2 = q % 3
    b0 = base[p, 0] + a0
    b1 = base[p, 1] + a1
    b2 = base[p, 2] + a2
    r0 = (origin[0] + b0 * h[0] - x0) * (4.0 / (h[0] * h[0]))
    r1 = (origin[1] + b1 * h[1] - x1) * (4.0 / (h[1] * h[1]))
    r2 = (origin[2] + b2 * h[2] - x2) * (4.0 / (h[2] * h[2]))
    wp = w[p, 0, a0] * w[p, 1, a1] * w[p, 2, a2]
    return (b0 * ny + b1) * nz + b2, wp, r0, r1, r2


@njit(parallel=True, cache=True, error_model="numpy")
def particle_stress(X, u, v, nodes, alive, V0, law_id, props, origin, h, dims, base, w, gv, dt, F_old, F_new,
                    h_old, h_new, sig, vol, dte, eint, work, out):
    """Velocity gradient from the grid, F update, the law's stress, volume and stable step (step 3).

    dte_p = min_d h_d / (c_p + |v_p|) (the CFL bound of the grid); OUT_WORK the strain work
    sum V sigma : L dt of the chunk."""
    n = nodes.shape[0]
    nch = out.shape[0]
    ny = dims[1]
    nz = dims[2]
    hmin = min(h[0], min(h[1], h[2]))
    for c in prange(nch):
        p0, p1 = chunk_range(c, n, nch)
        wk = work[c]
        dtmin = 1e300
        wsum = 0.0
        err_e = -1
        err_c = 0
        for p in range(p0, p1):
            if not alive[p]:
                continue
            k0 = nodes[p]
            x0 = X[k0, 0] + u[k0, 0]
            x1 = X[k0, 1] + u[k0, 1]
            x2 = X[k0, 2] + u[k0, 2]
            L = F_new[p, 0]  # scratch for L, overwritten by F^n below
            for a in range(3):
                for b in range(3):
                    L[a, b] = 0.0
            for q in range(27):
                g, wp, r0, r1, r2 = _stencil(q, p, x0, x1, x2, origin, h, ny, nz, base, w)
                for d in range(3):
                    vd = wp * gv[g, d]
                    L[d, 0] += vd * r0
                    L[d, 1] += vd * r1
                    L[d, 2] += vd * r2
            l00 = L[0, 0]
            l01 = L[0, 1]
            l02 = L[0, 2]
            l10 = L[1, 0]
            l11 = L[1, 1]
            l12 = L[1, 2]
            l20 = L[2, 0]
            l21 = L[2, 1]
            l22 = L[2, 2]
            Fo = F_old[p, 0]
            Fn = F_new[p, 0]
            for b in range(3):
                f0 = Fo[0, b]
                f1 = Fo[1, b]
                f2 = Fo[2, b]
                Fn[0, b] = f0 + dt * (l00 * f0 + l01 * f1 + l02 * f2)
                Fn[1, b] = f1 + dt * (l10 * f0 + l11 * f1 + l12 * f2)
                Fn[2, b] = f2 + dt * (l20 * f0 + l21 * f1 + l22 * f2)
            J = (Fn[0, 0] * (Fn[1, 1] * Fn[2, 2] - Fn[1, 2] * Fn[2, 1])
                 - Fn[0, 1] * (Fn[1, 0] * Fn[2, 2] - Fn[1, 2] * Fn[2, 0])
                 + Fn[0, 2] * (Fn[1, 0] * Fn[2, 1] - Fn[1, 1] * Fn[2, 0]))
            if not (J > 0.0):
                if err_e < 0:
                    err_e, err_c = p, (ERR_INVERTED if J <= 0.0 else ERR_NAN)
                continue
            s = sig[p, 0]
            cw = material_update(law_id, props, Fo, Fn, dt, h_old[p, 0], h_new[p, 0], s, wk)
            if not (cw >= 0.0):
                if err_e < 0:
                    err_e, err_c = p, ERR_MATERIAL
                continue
            Vp = V0[p] * J
            vol[p] = Vp
            pw = Vp * dt * (s[0] * l00 + s[1] * l11 + s[2] * l22 + s[3] * (l01 + l10)
                            + s[4] * (l12 + l21) + s[5] * (l02 + l20))
            if not math.isfinite(pw):
                if err_e < 0:
                    err_e, err_c = p, ERR_NAN
                continue
            eint[p] += pw
            wsum += pw
            sp = math.sqrt(v[k0, 0] ** 2 + v[k0, 1] ** 2 + v[k0, 2] ** 2)
            d = hmin / (cw + sp)
            dte[p] = d
            if d < dtmin:
                dtmin = d
        out[c, OUT_DT] = dtmin
        out[c, OUT_WORK] = wsum
        out[c, OUT_ERR_ELEM] = err_e
        out[c, OUT_ERR_CODE] = err_c


@njit(parallel=True, cache=True)
def grid_forces(X, u, nodes, vol, sig, origin, h, dims, base, w, start, order, wall, gm, ga):
    """Grid accelerations a_i = f_i / m_i, f_i = - sum_p V_p sigma_p D^-1 (x_i - x_p) w_ip (step 4)."""
    ny = dims[1]
    nz = dims[2]
    s0 = 4.0 / (h[0] * h[0])
    s1 = 4.0 / (h[1] * h[1])
    s2 = 4.0 / (h[2] * h[2])
    for i in prange(dims[0]):
        for j in range(ny):
            for k in range(nz):
                g = (i * ny + j) * nz + k
                f0 = 0.0
                f1 = 0.0
                f2 = 0.0
                if gm[g] > 0.0:
                    xi0 = origin[0] + i * h[0]
                    xi1 = origin[1] + j * h[1]
                    xi2 = origin[2] + k * h[2]
                    for bi in range(max(i - 2, 0), i + 1):
                        for bj in range(max(j - 2, 0), j + 1):
                            for bk in range(max(k - 2, 0), k + 1):
                                key = (bi * ny + bj) * nz + bk
                                for t in range(start[key], start[key + 1]):
                                    p = order[t]
                                    n = nodes[p]
                                    wv = w[p, 0, i - bi] * w[p, 1, j - bj] * w[p, 2, k - bk] * vol[p]
                                    r0 = (xi0 - X[n, 0] - u[n, 0]) * s0 * wv
                                    r1 = (xi1 - X[n, 1] - u[n, 1]) * s1 * wv
                                    r2 = (xi2 - X[n, 2] - u[n, 2]) * s2 * wv
                                    s = sig[p, 0]
                                    f0 -= s[0] * r0 + s[3] * r1 + s[5] * r2
                                    f1 -= s[3] * r0 + s[1] * r1 + s[4] * r2
                                    f2 -= s[5] * r0 + s[4] * r1 + s[2] * r2
                    ga[g, 0] = f0 / gm[g]
                    ga[g, 1] = f1 / gm[g]
                    ga[g, 2] = f2 / gm[g]
                else:
                    ga[g, 0] = ga[g, 1] = ga[g, 2] = 0.0
                _wall(wall, i, j, k, ga, g)


@njit(parallel=True, cache=True)
def g2p(X, u, v, nodes, alive, mp, origin, h, dims, base, w, gv, ga, dt, beta, C_new, fe, out):
    """Particle force for the central difference and the new affine velocity (step 5).

    OUT_DBV: the work of the particle forces over [t^(n-1), t^n], dt (f^(n-1) + f^n) . v^(n-1/2) / 2 (what
    the central difference books as internal work), less the strain work OUT_WORK of the chunk: the
    transfers' numerical dissipation, booked as viscous dissipation."""
    n = nodes.shape[0]
    nch = out.shape[0]
    ny = dims[1]
    nz = dims[2]
    rdt = beta / dt if dt > 0.0 else 0.0
    for c in prange(nch):
        p0, p1 = chunk_range(c, n, nch)
        wf = 0.0
        for p in range(p0, p1):
            k0 = nodes[p]
            Cn = C_new[p]
            for a in range(3):
                for b in range(3):
                    Cn[a, b] = 0.0
            fo0 = fe[p, 0, 0]
            fo1 = fe[p, 0, 1]
            fo2 = fe[p, 0, 2]
            fe[p, 0, 0] = fe[p, 0, 1] = fe[p, 0, 2] = 0.0
            if alive[p]:
                x0 = X[k0, 0] + u[k0, 0]
                x1 = X[k0, 1] + u[k0, 1]
                x2 = X[k0, 2] + u[k0, 2]
                vg0 = vg1 = vg2 = 0.0
                ag0 = ag1 = ag2 = 0.0
                for q in range(27):
                    g, wp, r0, r1, r2 = _stencil(q, p, x0, x1, x2, origin, h, ny, nz, base, w)
                    vg0 += wp * gv[g, 0]
                    vg1 += wp * gv[g, 1]
                    vg2 += wp * gv[g, 2]
                    ag0 += wp * ga[g, 0]
                    ag1 += wp * ga[g, 1]
                    ag2 += wp * ga[g, 2]
                    for d in range(3):
                        q2 = wp * (gv[g, d] + dt * ga[g, d])
                        Cn[d, 0] += q2 * r0
                        Cn[d, 1] += q2 * r1
                        Cn[d, 2] += q2 * r2
                m = mp[p]
                fe[p, 0, 0] = -m * (ag0 + rdt * (vg0 - v[k0, 0]))
                fe[p, 0, 1] = -m * (ag1 + rdt * (vg1 - v[k0, 1]))
                fe[p, 0, 2] = -m * (ag2 + rdt * (vg2 - v[k0, 2]))
            wf += 0.5 * dt * ((fo0 + fe[p, 0, 0]) * v[k0, 0] + (fo1 + fe[p, 0, 1]) * v[k0, 1]
                              + (fo2 + fe[p, 0, 2]) * v[k0, 2])
        out[c, OUT_DBV] = wf - out[c, OUT_WORK]


@njit(cache=True)
def stencil_box(base, lo, hi):
    """Bounding box [lo, hi] of the grid nodes the particles' stencils reach."""
    for d in range(3):
        lo[d] = 1 << 40
        hi[d] = -1
    for p in range(base.shape[0]):
        for d in range(3):
            b = base[p, d]
            if b < lo[d]:
                lo[d] = b
            if b + 2 > hi[d]:
                hi[d] = b + 2


def empty_grid(n_nodes: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Grid mass, velocity and acceleration arrays."""
    return np.zeros(n_nodes), np.zeros((n_nodes, 3)), np.zeros((n_nodes, 3))


@njit(parallel=True, cache=True)
def p2g_external(nodes, fext, dims, base, w, start, order, wall, gm, ga):
    """Grid accelerations of the particles' external forces (contact, point loads):
    a_i = sum_p w_ip f_ext,p / m_i, with the wall conditions (step 6)."""
    ny = dims[1]
    nz = dims[2]
    for i in prange(dims[0]):
        for j in range(ny):
            for k in range(nz):
                g = (i * ny + j) * nz + k
                f0 = 0.0
                f1 = 0.0
                f2 = 0.0
                if gm[g] > 0.0:  # (a node with mass lies in the particles' stencil box)
                    for bi in range(max(i - 2, 0), i + 1):
                        for bj in range(max(j - 2, 0), j + 1):
                            for bk in range(max(k - 2, 0), k + 1):
                                key = (bi * ny + bj) * nz + bk
                                for t in range(start[key], start[key + 1]):
                                    p = order[t]
                                    n = nodes[p]
                                    wp = w[p, 0, i - bi] * w[p, 1, j - bj] * w[p, 2, k - bk]
                                    f0 += wp * fext[n, 0]
                                    f1 += wp * fext[n, 1]
                                    f2 += wp * fext[n, 2]
                    ga[g, 0] = f0 / gm[g]
                    ga[g, 1] = f1 / gm[g]
                    ga[g, 2] = f2 / gm[g]
                else:
                    ga[g, 0] = ga[g, 1] = ga[g, 2] = 0.0
                _wall(wall, i, j, k, ga, g)


@njit(parallel=True, cache=True)
def g2p_external(X, u, v, nodes, alive, mp, fext, origin, h, dims, base, w, ga, dt, C_new, fe, fint, out):
    """The external forces through the grid (step 6): the particle's own external force is replaced by
    m_p sum_i w_ip a_i, i.e. f_int,p += f_ext,p - m_p sum_i w_ip a_i (zero in sum over the particles),
    and C_p gains dt sum_i w_ip a_i (x_i - x_p)^T D^-1. Returns per chunk in out[c, OUT_DBV] the work
    dt/2 df . v^(n-1/2) of the added internal force (the other half is booked by ``g2p``)."""
    n = nodes.shape[0]
    nch = out.shape[0]
    ny = dims[1]
    nz = dims[2]
    for c in prange(nch):
        p0, p1 = chunk_range(c, n, nch)
        wf = 0.0
        for p in range(p0, p1):
            if not alive[p]:
                continue
            k0 = nodes[p]
            x0 = X[k0, 0] + u[k0, 0]
            x1 = X[k0, 1] + u[k0, 1]
            x2 = X[k0, 2] + u[k0, 2]
            Cn = C_new[p]
            ag0 = ag1 = ag2 = 0.0
            for q in range(27):
                g, wp, r0, r1, r2 = _stencil(q, p, x0, x1, x2, origin, h, ny, nz, base, w)
                ag0 += wp * ga[g, 0]
                ag1 += wp * ga[g, 1]
                ag2 += wp * ga[g, 2]
                for d in range(3):
                    q2 = wp * dt * ga[g, d]
                    Cn[d, 0] += q2 * r0
                    Cn[d, 1] += q2 * r1
                    Cn[d, 2] += q2 * r2
            m = mp[p]
            d0 = fext[k0, 0] - m * ag0
            d1 = fext[k0, 1] - m * ag1
            d2 = fext[k0, 2] - m * ag2
            fint[k0, 0] += d0
            fint[k0, 1] += d1
            fint[k0, 2] += d2
            fe[p, 0, 0] += d0
            fe[p, 0, 1] += d1
            fe[p, 0, 2] += d2
            wf += 0.5 * dt * (d0 * v[k0, 0] + d1 * v[k0, 1] + d2 * v[k0, 2])
        out[c, OUT_DBV] = wf


@njit(cache=True)
def any_external(nodes, fext):
    """Whether any particle carries an external force."""
    for p in range(nodes.shape[0]):
        k = nodes[p]
        if fext[k, 0] != 0.0 or fext[k, 1] != 0.0 or fext[k, 2] != 0.0:
            return True
    return False
