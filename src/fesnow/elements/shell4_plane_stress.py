"""Plane stress at a shell thickness point (the S4R kernels' point step, elements/shell4_kernels.py):
sigma33 = 0 solved for the thickness stretch lambda3 on the matrix law's own point kernel
(materials.dispatch.material_update), docs/shells.md "Plane stress"."""
from __future__ import annotations

import numpy as np
from numba import njit

from fesnow.materials.dispatch import material_update

PS_MAXIT = 40  #: plane-stress iterations before a point is declared failed
PS_RTOL = 1e-7  #: default: |sigma33| <= rtol (|sigma11| + |sigma22| + |sigma12|) + 1e-12 G (sec[SEC_PSTOL])


@njit(cache=True)
def plane_stress(law_id, props, f00, f01, f10, f11, lam, k, F, s, h0, h1, w, G, rtol=PS_RTOL, dt=0.0):
    """sigma33 = 0 for F = [[f00, f01, 0], [f10, f11, 0], [0, 0, lam]] by a Newton iteration on the law's
    point kernel (secant slope, start slope k) over the step dt from the point's history h0 (a law with
    history writes h1 at every iterate, so the converged one is the point's new history). Returns
    (status, lambda3, slope); the stress is in ``s`` (status 0 converged, 1 kernel failure, 2 no
    convergence)."""
    for i in range(3):
        for j in range(3):
            F[i, j] = 0.0
    F[0, 0] = f00
    F[0, 1] = f01
    F[1, 0] = f10
    F[1, 1] = f11
    lam_prev = lam
    r_prev = 0.0
    for it in range(PS_MAXIT):
        F[2, 2] = lam
        c = material_update(law_id, props, F, F, dt, h0, h1, s, w)
        if not (c > 0.0):
            return 1, lam, k
        r = s[2]
        tol = rtol * (abs(s[0]) + abs(s[1]) + abs(s[3])) + 1e-12 * G
        if abs(r) <= tol:
            return 0, lam, k
        if it > 0:
            dl = lam - lam_prev
            if dl != 0.0:
                ks = (r - r_prev) / dl
                if ks > 0.0 and np.isfinite(ks):
                    k = ks
        step = -r / k
        if step > 0.25 * lam:
            step = 0.25 * lam
        elif step < -0.25 * lam:
            step = -0.25 * lam
        lam_prev = lam
        r_prev = r
        lam = lam + step
    return 2, lam, k
