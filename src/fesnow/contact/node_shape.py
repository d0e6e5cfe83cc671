"""Node-to-analytic-surface penalty contact (a rigid body's plane, cylinder or sphere; ``kernels.py``
describes the method)."""
from __future__ import annotations

import numpy as np
from numba import njit, prange

from fesnow.chunks import chunk_range
from fesnow.names import SHAPE_CYLINDER, SHAPE_PLANE

from .kernels import (O_BFX, O_BFY, O_BFZ, O_BMX, O_BMY, O_BMZ, O_WORK, P_DEPTH, P_DTPREV, _contact_node,
                      _node_winv, _open_node, _reset_row, _tracked_gap)


@njit(cache=True, inline="always")
def shape_gap(kind, sp, p0, p1, p2):
    """Gap, unit normal and closest point of x on an analytic shape in its current position.

    sp: plane (point 0:3, outward normal 3:6); cylinder (centre 0:3, unit axis 3:6, radius 6,
    half length 7, inside 8); sphere (centre 0:3, radius 6, inside 8). The gap is 1e300 outside a
    cylinder's length."""
    if kind == SHAPE_PLANE:
        nx, ny, nz = sp[3], sp[4], sp[5]
        g = (p0 - sp[0]) * nx + (p1 - sp[1]) * ny + (p2 - sp[2]) * nz
        return g, nx, ny, nz, p0 - g * nx, p1 - g * ny, p2 - g * nz
    r0 = p0 - sp[0]
    r1 = p1 - sp[1]
    r2 = p2 - sp[2]
    t = 0.0
    if kind == SHAPE_CYLINDER:
        t = r0 * sp[3] + r1 * sp[4] + r2 * sp[5]
        if abs(t) > sp[7]:
            return 1e300, 0.0, 0.0, 1.0, p0, p1, p2
        r0 -= t * sp[3]
        r1 -= t * sp[4]
        r2 -= t * sp[5]
    rl = np.sqrt(r0 * r0 + r1 * r1 + r2 * r2)
    if rl <= 0.0:
        return 1e300, 0.0, 0.0, 1.0, p0, p1, p2
    nx = r0 / rl
    ny = r1 / rl
    nz = r2 / rl
    R = sp[6]
    cx = sp[0] + R * nx
    cy = sp[1] + R * ny
    cz = sp[2] + R * nz
    if kind == SHAPE_CYLINDER:
        cx += t * sp[3]
        cy += t * sp[4]
        cz += t * sp[5]
    if sp[8] > 0.5:  # contact on the inside
        return R - rl, -nx, -ny, -nz, cx, cy, cz
    return rl - R, nx, ny, nz, cx, cy, cz


@njit(parallel=True, cache=True)
def node_shape_contact(slaves, s_avec, nptr, nidx, fnorm, fkel, s_h, s_off, kind, sp, body_x, body_v, body_w, X, u, v, mass, bc_map,
                       par, law_id, fp, ft, slip, kfz, fs, rc, b, fn_out, gap_out, status_out, area_out, track, out):
    """Node-to-analytic-surface penalty contact (module docstring); the surface belongs to a rigid body
    at body_x (reference point, t^n) moving with body_v, body_w (t^(n-1/2)). rc[b, s] is the contact
    point relative to body_x (for last step's work); the body's force and moment about body_x go to
    out columns O_BF*, O_BM*. track: the tracked penetration per slave (``kernels._tracked_gap``)."""
    ns = slaves.shape[0]
    nch = out.shape[0]
    o = 1 - b
    dtp = par[P_DTPREV]
    depth = par[P_DEPTH]
    for c in prange(nch):
        s0, s1 = chunk_range(c, ns, nch)
        acc = out[c]
        _reset_row(acc)
        for s in range(s0, s1):
            n = slaves[s]
            if fs[o, s, 0] != 0.0 or fs[o, s, 1] != 0.0 or fs[o, s, 2] != 0.0:
                q0, q1, q2 = rc[o, s, 0], rc[o, s, 1], rc[o, s, 2]
                vm0 = body_v[0] + body_w[1] * q2 - body_w[2] * q1
                vm1 = body_v[1] + body_w[2] * q0 - body_w[0] * q2
                vm2 = body_v[2] + body_w[0] * q1 - body_w[1] * q0
                acc[O_WORK] += 0.5 * dtp * (fs[o, s, 0] * (v[n, 0] - vm0) + fs[o, s, 1] * (v[n, 1] - vm1)
                                            + fs[o, s, 2] * (v[n, 2] - vm2))
            p0 = X[n, 0] + u[n, 0]
            p1 = X[n, 1] + u[n, 1]
            p2 = X[n, 2] + u[n, 2]
            g, nx, ny, nz, cx, cy, cz = shape_gap(kind, sp, p0, p1, p2)
            g -= s_off[s]
            g_prev = gap_out[s]
            gap_out[s] = g
            a0 = s_avec[s, 0]
            a1 = s_avec[s, 1]
            a2 = s_avec[s, 2]
            an = nx * a0 + ny * a1 + nz * a2
            if g >= 1e300:  # off the shape
                track[s] = 0.0
            elif g >= -depth * s_h[s]:
                g = _tracked_gap(acc, s, g, g_prev, s_h[s], par, track)
            if g >= 0.0 or g < -depth * s_h[s] or an > -0.1 * np.sqrt(a0 * a0 + a1 * a1 + a2 * a2):
                _open_node(s, b, kfz, ft, fs, fn_out, status_out)
                continue
            q0 = cx - body_x[0]
            q1 = cy - body_x[1]
            q2 = cz - body_x[2]
            rc[b, s, 0] = q0
            rc[b, s, 1] = q1
            rc[b, s, 2] = q2
            vm0 = body_v[0] + body_w[1] * q2 - body_w[2] * q1
            vm1 = body_v[1] + body_w[2] * q0 - body_w[0] * q2
            vm2 = body_v[2] + body_w[0] * q1 - body_w[1] * q0
            winv = _node_winv(n, mass, bc_map)
            mstar = 1.0 / winv if winv > 0.0 else 1e301
            area = -an
            if a0 == 0.0 and a1 == 0.0 and a2 == 0.0:  # a slave without faces (a material point), a cube of side s_h
                area = s_h[s] * s_h[s]
            area_out[s] = area
            fx, fy, fz = _contact_node(acc, s, b, n, -g, nx, ny, nz, 0.0, area, mstar, vm0, vm1, vm2, v, par, law_id,
                                       fp, ft, slip, kfz, nptr, nidx, fnorm, fkel, s_h, fs, fn_out, status_out, dtp)
            # reaction on the body: -f at the contact point
            acc[O_BFX] -= fx
            acc[O_BFY] -= fy
            acc[O_BFZ] -= fz
            acc[O_BMX] -= q1 * fz - q2 * fy
            acc[O_BMY] -= q2 * fx - q0 * fz
            acc[O_BMZ] -= q0 * fy - q1 * fx


@njit(cache=True)
def scatter_slaves(slaves, fs, b, f):
    for s in range(slaves.shape[0]):
        n = slaves[s]
        f[n, 0] += fs[b, s, 0]
        f[n, 1] += fs[b, s, 1]
        f[n, 2] += fs[b, s, 2]
