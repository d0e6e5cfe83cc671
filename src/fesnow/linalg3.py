"""Small dense linear algebra for numba kernels, allocation-free: 3x3 determinants and inverses,
symmetric 3x3 eigenvalues (trigonometric form) and eigen decomposition (closed form), the rotation
exp([phi]x) (Rodrigues) and unit-quaternion updates.

Shared by the elements, the material laws, the rigid bodies and the contact couplings (a module below
all of them, importing no other fesnow module).
"""
import math

import numpy as np
from numba import njit


@njit(cache=True, inline="always")
def det3(F):
    return (F[0, 0] * (F[1, 1] * F[2, 2] - F[1, 2] * F[2, 1])
            - F[0, 1] * (F[1, 0] * F[2, 2] - F[1, 2] * F[2, 0])
            + F[0, 2] * (F[1, 0] * F[2, 1] - F[1, 1] * F[2, 0]))


@njit(cache=True, inline="always")
def inv3(F, J, out):
    """out = F^-1 given J = det F."""
    r = 1.0 / J
    out[0, 0] = (F[1, 1] * F[2, 2] - F[1, 2] * F[2, 1]) * r
    out[0, 1] = (F[0, 2] * F[2, 1] - F[0, 1] * F[2, 2]) * r
    out[0, 2] = (F[0, 1] * F[1, 2] - F[0, 2] * F[1, 1]) * r
    out[1, 0] = (F[1, 2] * F[2, 0] - F[1, 0] * F[2, 2]) * r
    out[1, 1] = (F[0, 0] * F[2, 2] - F[0, 2] * F[2, 0]) * r
    out[1, 2] = (F[0, 2] * F[1, 0] - F[0, 0] * F[1, 2]) * r
    out[2, 0] = (F[1, 0] * F[2, 1] - F[1, 1] * F[2, 0]) * r
    out[2, 1] = (F[0, 1] * F[2, 0] - F[0, 0] * F[2, 1]) * r
    out[2, 2] = (F[0, 0] * F[1, 1] - F[0, 1] * F[1, 0]) * r


@njit(cache=True, inline="always")
def eigvals_sym3(b00, b11, b22, b01, b02, b12):
    """Eigenvalues x1 >= x2 >= x3 of a symmetric 3x3 (trigonometric form on the deviator; the trace is
    kept exactly, x2 = tr - x1 - x3)."""
    m = (b00 + b11 + b22) / 3.0
    d0, d1, d2 = b00 - m, b11 - m, b22 - m
    p2 = (d0 * d0 + d1 * d1 + d2 * d2 + 2.0 * (b01 * b01 + b02 * b02 + b12 * b12)) / 6.0
    if p2 == 0.0:
        return m, m, m
    p = np.sqrt(p2)
    det = (d0 * (d1 * d2 - b12 * b12) - b01 * (b01 * d2 - b12 * b02) + b02 * (b01 * b12 - d1 * b02))
    r = det / (2.0 * p2 * p)
    r = min(1.0, max(-1.0, r))
    phi = np.arccos(r) / 3.0
    x1 = m + 2.0 * p * np.cos(phi)
    x3 = m + 2.0 * p * np.cos(phi + 2.0943951023931957)  # + 2 pi / 3
    return x1, 3.0 * m - x1 - x3, x3



@njit(cache=True)
def eig_sym3(a00, a11, a22, a01, a12, a02):
    """Eigen decomposition of a symmetric 3x3 matrix, closed form, no iteration, no allocation.

    Returns (m, d0, d1, d2, v00, v01, v02, v10, v11, v12, v20, v21, v22): eigenvalues m + d_k with
    m = tr/3, eigenvectors the columns v_.k. Works on the deviator scaled to unit size, so the d_k carry
    full relative precision near the identity (b_e). The eigenvalue farthest from the other two (its gap
    is >= sqrt(3) in these units) comes from the trigonometric formula, its vector from the largest
    cross product of two rows of (B - l I) (as in D. Eberly, "A robust eigensolver for 3x3 symmetric
    matrices", Geometric Tools, 2014); the remaining 2x2 problem in the orthogonal plane is solved
    exactly by one Jacobi rotation, which keeps double and triple eigenvalues accurate (the
    trigonometric formula alone loses half the digits of a near-double pair)."""
    m = (a00 + a11 + a22) / 3.0
    b00 = a00 - m
    b11 = a11 - m
    b22 = a22 - m
    m2 = (b00 + b11 + b22) / 3.0  # second shift: the trigonometric formula needs a trace-free B
    m += m2
    b00 -= m2
    b11 -= m2
    b22 -= m2
    p2 = (b00 * b00 + b11 * b11 + b22 * b22 + 2.0 * (a01 * a01 + a02 * a02 + a12 * a12)) / 6.0
    if not (p2 > 1e-290):  # a multiple of the identity (or NaN)
        return m, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0
    p = math.sqrt(p2)
    ip = 1.0 / p
    b00 *= ip
    b11 *= ip
    b22 *= ip
    c01 = a01 * ip
    c12 = a12 * ip
    c02 = a02 * ip
    hd = 0.5 * (b00 * (b11 * b22 - c12 * c12) - c01 * (c01 * b22 - c12 * c02)
                + c02 * (c01 * c12 - b11 * c02))
    if hd > 1.0:
        hd = 1.0
    elif hd < -1.0:
        hd = -1.0
    ang = math.acos(hd) / 3.0
    if hd >= 0.0:
        bi = 2.0 * math.cos(ang)
    else:
        bi = 2.0 * math.cos(ang + 2.0943951023931957)
    r00 = b00 - bi
    r11 = b11 - bi
    r22 = b22 - bi
    x0 = c01 * c12 - c02 * r11
    x1 = c02 * c01 - r00 * c12
    x2 = r00 * r11 - c01 * c01
    y0 = c01 * r22 - c02 * c12
    y1 = c02 * c02 - r00 * r22
    y2 = r00 * c12 - c01 * c02
    z0 = r11 * r22 - c12 * c12
    z1 = c12 * c02 - c01 * r22
    z2 = c01 * c12 - r11 * c02
    dx = x0 * x0 + x1 * x1 + x2 * x2
    dy = y0 * y0 + y1 * y1 + y2 * y2
    dz = z0 * z0 + z1 * z1 + z2 * z2
    if not (max(dx, max(dy, dz)) > 0.0):  # cannot happen for a trace-free B; keep finite regardless
        return m, b00 * p, b11 * p, b22 * p, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0
    if dx >= dy and dx >= dz:
        s = 1.0 / math.sqrt(dx)
        w0 = x0 * s
        w1 = x1 * s
        w2 = x2 * s
    elif dy >= dz:
        s = 1.0 / math.sqrt(dy)
        w0 = y0 * s
        w1 = y1 * s
        w2 = y2 * s
    else:
        s = 1.0 / math.sqrt(dz)
        w0 = z0 * s
        w1 = z1 * s
        w2 = z2 * s
    if abs(w0) > abs(w1):
        s = 1.0 / math.sqrt(w0 * w0 + w2 * w2)
        u0 = -w2 * s
        u1 = 0.0
        u2 = w0 * s
    else:
        s = 1.0 / math.sqrt(w1 * w1 + w2 * w2)
        u0 = 0.0
        u1 = w2 * s
        u2 = -w1 * s
    t0 = w1 * u2 - w2 * u1
    t1 = w2 * u0 - w0 * u2
    t2 = w0 * u1 - w1 * u0
    au0 = b00 * u0 + c01 * u1 + c02 * u2
    au1 = c01 * u0 + b11 * u1 + c12 * u2
    au2 = c02 * u0 + c12 * u1 + b22 * u2
    at0 = b00 * t0 + c01 * t1 + c02 * t2
    at1 = c01 * t0 + b11 * t1 + c12 * t2
    at2 = c02 * t0 + c12 * t1 + b22 * t2
    m00 = u0 * au0 + u1 * au1 + u2 * au2
    m01 = u0 * at0 + u1 * at1 + u2 * at2
    m11 = t0 * at0 + t1 * at1 + t2 * at2
    if m01 != 0.0:
        theta = (m11 - m00) / (2.0 * m01)
        if abs(theta) > 1e150:
            tt = 0.5 / theta
        else:
            tt = 1.0 / (abs(theta) + math.sqrt(theta * theta + 1.0))
            if theta < 0.0:
                tt = -tt
        c = 1.0 / math.sqrt(tt * tt + 1.0)
        sn = tt * c
        l0 = m00 - tt * m01
        l1 = m11 + tt * m01
        e0 = c * u0 - sn * t0
        e1 = c * u1 - sn * t1
        e2 = c * u2 - sn * t2
        f0 = sn * u0 + c * t0
        f1 = sn * u1 + c * t1
        f2 = sn * u2 + c * t2
    else:
        l0 = m00
        l1 = m11
        e0 = u0
        e1 = u1
        e2 = u2
        f0 = t0
        f1 = t1
        f2 = t2
    return m, p * l0, p * l1, p * bi, e0, f0, w0, e1, f1, w1, e2, f2, w2


@njit(cache=True)
def det9(w, o):
    """det of the 3x3 matrix stored row major in w[o:o+9]."""
    return (w[o] * (w[o + 4] * w[o + 8] - w[o + 5] * w[o + 7])
            - w[o + 1] * (w[o + 3] * w[o + 8] - w[o + 5] * w[o + 6])
            + w[o + 2] * (w[o + 3] * w[o + 7] - w[o + 4] * w[o + 6]))


@njit(cache=True)
def rotate_rodrigues(phi, Q, Qn, Rt):
    """Qn = exp([phi]x) Q (Rodrigues, as fesnow.rigid.body.rotation); Rt is scratch (3, 3)."""
    th = np.sqrt(phi[0] * phi[0] + phi[1] * phi[1] + phi[2] * phi[2])
    if th < 1e-300:
        for i in range(3):
            for k in range(3):
                Qn[i, k] = Q[i, k]
        return
    k0 = phi[0] / th
    k1 = phi[1] / th
    k2 = phi[2] / th
    s = np.sin(th)
    c = 1.0 - np.cos(th)
    # K = [k]x, K^2 = k k^T - I
    Rt[0, 0] = 1.0 + c * (k0 * k0 - 1.0)
    Rt[1, 1] = 1.0 + c * (k1 * k1 - 1.0)
    Rt[2, 2] = 1.0 + c * (k2 * k2 - 1.0)
    Rt[0, 1] = -s * k2 + c * k0 * k1
    Rt[1, 0] = s * k2 + c * k0 * k1
    Rt[0, 2] = s * k1 + c * k0 * k2
    Rt[2, 0] = -s * k1 + c * k0 * k2
    Rt[1, 2] = -s * k0 + c * k1 * k2
    Rt[2, 1] = s * k0 + c * k1 * k2
    for i in range(3):
        for k in range(3):
            Qn[i, k] = Rt[i, 0] * Q[0, k] + Rt[i, 1] * Q[1, k] + Rt[i, 2] * Q[2, k]


@njit(cache=True, inline="always")
def quat_to_matrix(q0, q1, q2, q3, R):
    """R = the rotation matrix of the unit quaternion (q0; q1, q2, q3)."""
    R[0, 0] = 1.0 - 2.0 * (q2 * q2 + q3 * q3)
    R[0, 1] = 2.0 * (q1 * q2 - q0 * q3)
    R[0, 2] = 2.0 * (q1 * q3 + q0 * q2)
    R[1, 0] = 2.0 * (q1 * q2 + q0 * q3)
    R[1, 1] = 1.0 - 2.0 * (q1 * q1 + q3 * q3)
    R[1, 2] = 2.0 * (q2 * q3 - q0 * q1)
    R[2, 0] = 2.0 * (q1 * q3 - q0 * q2)
    R[2, 1] = 2.0 * (q2 * q3 + q0 * q1)
    R[2, 2] = 1.0 - 2.0 * (q1 * q1 + q2 * q2)


@njit(cache=True, inline="always")
def quat_rotate(quat, i, w0, w1, w2, dt):
    """quat[i] <- d quat[i]: the incremental rotation by the rotation vector w dt (exponential map,
    d = (cos(phi/2), sin(phi/2) w/|w|), phi = |w| dt), as a Hamilton product, renormalised."""
    wn = np.sqrt(w0 * w0 + w1 * w1 + w2 * w2)
    phi = wn * dt
    if not (phi > 0.0):
        return
    sh = np.sin(0.5 * phi) / wn
    d0 = np.cos(0.5 * phi)
    d1 = sh * w0
    d2 = sh * w1
    d3 = sh * w2
    a0 = quat[i, 0]
    a1 = quat[i, 1]
    a2 = quat[i, 2]
    a3 = quat[i, 3]
    r0 = d0 * a0 - d1 * a1 - d2 * a2 - d3 * a3
    r1 = d0 * a1 + a0 * d1 + (d2 * a3 - d3 * a2)
    r2 = d0 * a2 + a0 * d2 + (d3 * a1 - d1 * a3)
    r3 = d0 * a3 + a0 * d3 + (d1 * a2 - d2 * a1)
    nq = 1.0 / np.sqrt(r0 * r0 + r1 * r1 + r2 * r2 + r3 * r3)
    quat[i, 0] = r0 * nq
    quat[i, 1] = r1 * nq
    quat[i, 2] = r2 * nq
    quat[i, 3] = r3 * nq
