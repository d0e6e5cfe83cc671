"""The nodal rotations of the S4R shells: central difference on the unit quaternions and the kinetic
damping reset (``shell4_kernels.py`` describes the element)."""
from __future__ import annotations

from numba import njit, prange

from fesnow.chunks import chunk_range
from fesnow.linalg3 import quat_rotate

# rotation-update output columns
ROT_KE, ROT_DAMP, ROT_WINT_OLD, ROT_WINT_NEW, ROT_WEXT_OLD, ROT_WEXT_NEW = range(6)
ROT_OUT_WIDTH = 6


@njit(parallel=True, cache=True)
def rotation_update(inertia, mom, omega, quat, bc_map, bc_vel, alpha, dt_prev, dt, out):
    """Central difference for the nodal rotations (spherical scaled inertia, so no gyroscopic term):
    omega^(n+1/2) = ((1 - alpha dt_avg/2) omega^(n-1/2) - dt_avg mom/I) / (1 + alpha dt_avg/2), prescribed
    components from bc_vel; then R^(n+1) = exp([omega dt]x) R^n on the unit quaternions. Per chunk: the
    rotational kinetic energy at t^n, the damping dissipation and the internal and reaction work split in
    the half steps before and after t^n, as ``node_kernels.central_difference`` does."""
    nr = inertia.shape[0]
    nch = out.shape[0]
    dta = 0.5 * (dt_prev + dt)
    cd1 = 1.0 - 0.5 * alpha * dta
    cd2 = 1.0 / (1.0 + 0.5 * alpha * dta)
    for c in prange(nch):
        n0, n1 = chunk_range(c, nr, nch)
        ke = 0.0
        dd = 0.0
        io = 0.0
        inn = 0.0
        xo = 0.0
        xn = 0.0
        for i in range(n0, n1):
            I = inertia[i]
            for d in range(3):
                wo = omega[i, d]
                k = bc_map[i, d]
                mi = mom[i, d]
                if k < 0:
                    wn = (cd1 * wo - dta * mi / I) * cd2
                    wm = 0.5 * (wo + wn)
                    dd += alpha * I * wm * wm * dta
                else:
                    wn = bc_vel[k]
                    wm = 0.5 * (wo + wn)
                    r = I * (wn - wo) / dta + mi if dta > 0.0 else 0.0
                    xo += 0.5 * r * dt_prev * wo
                    xn += 0.5 * r * dt * wn
                io += 0.5 * mi * dt_prev * wo
                inn += 0.5 * mi * dt * wn
                ke += 0.5 * I * wm * wm
                omega[i, d] = wn
            quat_rotate(quat, i, omega[i, 0], omega[i, 1], omega[i, 2], dt)
        out[c, ROT_KE] = ke
        out[c, ROT_DAMP] = dd
        out[c, ROT_WINT_OLD] = io
        out[c, ROT_WINT_NEW] = inn
        out[c, ROT_WEXT_OLD] = xo
        out[c, ROT_WEXT_NEW] = xn


@njit(cache=True)
def kinetic_reset(inertia, mom, omega, quat, bc_map, dt):
    """Kinetic damping at a peak of the kinetic energy: rotate the free rotations back to the peak
    (Barnes' correction, theta -= 3/2 dt omega^(n+1/2) - 1/2 dt^2 alpha^n with alpha^n = -mom/I) and zero
    their angular velocities. Returns the kinetic energy 1/2 I |omega^(n+1/2)|^2 removed. (Zeroing alone, as
    for the translations, pumps energy into modes with omega dt in about (0.7, 1) and (1.8, 2).)"""
    removed = 0.0
    for i in range(inertia.shape[0]):
        I = inertia[i]
        w0 = w1 = w2 = 0.0
        for d in range(3):
            if bc_map[i, d] < 0:
                wd = omega[i, d]
                removed += 0.5 * I * wd * wd
                th = -(1.5 * dt * wd + 0.5 * dt * dt * mom[i, d] / I)
                if d == 0:
                    w0 = th
                elif d == 1:
                    w1 = th
                else:
                    w2 = th
                omega[i, d] = 0.0
        quat_rotate(quat, i, w0, w1, w2, 1.0)  # the rotation vector theta itself
    return removed
