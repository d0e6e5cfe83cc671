"""Internal-force kernels of the four-node shell S4R (pure numba functions over block arrays; the nodal
rotations are in ``shell4_rotation.py``).

Formulation: **Belytschko-Tsay co-rotational one-point shell** (Belytschko, Lin & Tsay 1984; Hallquist,
LS-DYNA Theory Manual ch. 7) written in *total* form so that hyperelastic laws get a deformation
gradient, with a **warping correction by exact spin projection** of the element forces (the effect of the
Belytschko-Wong-Chiang 1992 warping correction, in the "full projection" form: the element forces are
made exactly orthogonal to the rigid-body modes of the warped element).

Per element and step (state at t^n, velocities at t^(n-1/2)):

* **Co-rotational frame** from the current nodes: e3 = (x3 - x1) x (x4 - x2) / |..| (the normal of the
  bilinear surface at the centre), e1 along the side 1-2 projected on the plane, e2 = e3 x e1. Local nodal
  coordinates x^_a = R (x_a - x_c); the warp z^_a = +-w is a pure hourglass pattern in this frame.
* **Fibres** (the warping correction): the fibre of node a in element e is d_a = R_a N0_ea, with R_a the
  node's total rotation (shared by every element at the node) and N0_ea the normal of the element's
  bilinear reference surface at that corner, (X_a+1 - X_a) x (X_a-1 - X_a) / |..|. For a flat element
  N0_ea is its normal; for a warped one the corner normals carry the element's twist, and because a
  corner normal is perpendicular to both edges at the corner, neighbouring warped elements cannot fold
  about a shared edge through their drilling freedom (with the centre normal as fibre they can: a
  zero-energy mechanism of warped one-point shells). d^_a = R d_a; D^0_a the reference value.
* **Deformation gradient** at the centre, through the thickness (zeta from the node surface, offsets
  included): F2(zeta) = (F_m + zeta K) (I + zeta K0)^-1, F_m = sum_a x^_a (x) B0_a, K = sum_a d^_a (x) B0_a,
  K0 = sum_a D^0_a (x) B0_a (in-plane 2x2 parts; B0 the reference in-plane gradients at the centre,
  reference local frame), the reference volume weighted by det(I + zeta K0) (degenerated continuum at
  the centre point). F2 = I in the reference state; rigid rotations leave it unchanged exactly
  (objectivity).
* **Plane stress** at each thickness point: F = diag-block(F2, lambda3) and sigma33(lambda3) = 0 solved by a
  Newton iteration on the law's own point kernel (secant slope, started from the previous step's slope
  and the linear extrapolation of lambda3 in time); first Piola-Kirchhoff P2 = lambda3 sigma2 cof(F2). Resultants NP = int P2 dz,
  MP = int zeta P2 dz (Gauss or Lobatto points through the thickness).
* **Rebar layers**: smeared bars along a0 (reference, local frame) at depth zeta_r: lambda = |F2(zeta_r) a0|,
  axial force per bar N = E A ln(lambda) (hyperelastic in lambda: W = E A (lambda ln lambda - lambda + 1)),
  first Piola resultant (N/s) t (x) a0 added to NP, zeta_r times it to MP.
* **Transverse shear** (elastic, shear factor kappa): gamma = mean in-plane fibre tilt less its reference
  value, Q = kappa G h gamma.
* **Hourglass control** (stiffness form, total): membrane H_m = sum gamma0_a x^_a, normal
  H_w = sum gamma0_a (z^_a - Z^0_a) + 1/2 sum gamma0_a (X^0_a d^_a,x + Y^0_a d^_a,y) (the rotation term makes
  the constant-twist mode w = xy with Kirchhoff fibres hourglass-free), rotational H_t = sum gamma0_a d^_a
  (fibre terms less their reference values);
  energy k/2 |H|^2, gamma0 = h - (h.X^0) B0x - (h.Y^0) B0y, h = (1, -1, 1, -1).
* **Vortex mode**: the one-point rule also misses the fibre-tilt pattern d^ = c (Y, -X) (skew fibre gradient,
  zero strain at the centre, a linear transverse-shear field over the element). Its physical energy
  kappa G h int |gamma|^2 dA / 2 = kv/2 s^2, s = skew(F_m^T K), kv = kappa G h A0 sum|X^0_a|^2 / 12, is added
  (s vanishes for every Kirchhoff and every rigid motion, so it neither locks nor breaks objectivity).
* **Forces**: local forces f^, moments m^ as exact derivatives of the element energy at a fixed frame, then
  the frame-spin projection: with the frame spin Omega_x = B_y.v^z, Omega_y = -B_x.v^z (exact for the
  diagonal normal) and Omega_z = (v^_2y - v^_1y + z^_21 Omega_x)/L12 (exact for e1 along side 1-2), the
  power -Omega.M of the net moment M = sum x^_a x f^_a + sum m^_a becomes nodal forces. The result is the
  exact gradient of the element energy, in equilibrium for any warped geometry (this is the warping
  correction; for flat elements it reproduces the Belytschko-Tsay transverse-shear forces).
* **Stable time step** d = 2 / omega_max with an element bound omega_max^2 (``ShellBlock.prepare``): the
  in-plane block A0 lambda_max(D_m B B^T) / m_min (the exact largest eigenvalue of the one-point
  membrane stiffness, D_m the plane-stress matrix h E/(1 - nu^2) [..] plus the rebar E A/s v v^T) plus the
  membrane hourglass, and the normal-and-rotation block (transverse shear, bending D_b = int zeta^2 D dz
  plus rebar, hourglass and vortex terms over the scaled rotational inertia), whichever is larger; at
  run time times the largest in-plane stretch squared (stiffening of rubber) over the mass-scaling
  factor. The rotational inertia is scaled (see shell4.py) so the rotations never set the step.
* **Energy**: per element ``eint`` += 1/2 (f^(n-1) + f^n) . dt v + 1/2 (m^(n-1) + m^n) . dt omega less the
  change of the element's hourglass energy (its strain energy; the global internal work of the
  translations is the nodal trapezoid of the solver, that of the rotations ``shell4_rotation.rotation_update``'s).

As in hex8_kernels, a fixed number of element chunks (``out.shape[0]``) makes every reduction
bitwise reproducible whatever the thread count; elements write element-local fe, me and one ``out`` row
per chunk, the nodal gather is separate.
"""
from __future__ import annotations

import numpy as np
from numba import njit, prange

from fesnow.chunks import chunk_range
from fesnow.elements.scatter import gather_add as gather_moments  # noqa: F401 (the moments use the same CSR gather)

from fesnow.linalg3 import quat_to_matrix

from .hex8_kernels import ERR_INVERTED, ERR_MATERIAL, ERR_NAN, store_chunk_out
from .shell4_plane_stress import plane_stress

# section parameter vector `sec`
SEC_ECC, SEC_KGH, SEC_C0, SEC_NU, SEC_K33, SEC_G, SEC_HGF, SEC_PSTOL = range(8)
SEC_WIDTH = 8
# rebar parameter rows `rb` (nl, RB_WIDTH)
RB_EA, RB_INV_S, RB_ZETA, RB_ZMID, RB_COMP = range(5)
RB_WIDTH = 5
# reference fibre quantities `ref` (ne, REF_WIDTH): K0 (2x2), mean tilt, hourglass and vortex measures
REF_K00, REF_K01, REF_K10, REF_K11, REF_G0, REF_G1, REF_HT0, REF_HT1, REF_HW, REF_SV = range(10)
REF_WIDTH = 10
# resultant columns `res` (material axes 1, 2 carried by the element; per unit current length)
RES_N11, RES_N22, RES_N12, RES_M11, RES_M22, RES_M12, RES_Q1, RES_Q2 = range(8)
RES_WIDTH = 8


@njit(cache=True, inline="always")
def _ref_metric(z, r00, r01, r10, r11):
    """det and inverse of I + z K0."""
    m00 = 1.0 + z * r00
    m01 = z * r01
    m10 = z * r10
    m11 = 1.0 + z * r11
    j = m00 * m11 - m01 * m10
    return j, m11 / j, -m01 / j, -m10 / j, m00 / j


@njit(cache=True, inline="always")
def _f2(zt, r00, r01, r10, r11, f00, f01, f10, f11, k00, k01, k10, k11):
    """The in-plane deformation gradient F2 = (F_m + zeta K) C at depth zeta of the curved element, with
    C = (I + zeta K0)^-1: returns (det(I + zeta K0), C, F2), both 2x2 by components."""
    j0, c00, c01, c10, c11 = _ref_metric(zt, r00, r01, r10, r11)
    b00 = f00 + zt * k00
    b01 = f01 + zt * k01
    b10 = f10 + zt * k10
    b11 = f11 + zt * k11
    a00 = b00 * c00 + b01 * c10
    a01 = b00 * c01 + b01 * c11
    a10 = b10 * c00 + b11 * c10
    a11 = b10 * c01 + b11 * c11
    return j0, c00, c01, c10, c11, a00, a01, a10, a11


@njit(cache=True, inline="always")
def _corotational_frame(xa, xh):
    """The co-rotational frame of an element from its current nodes xa (module docstring): returns
    (cn, L12, e1, e2, e3 by components), cn = |(x3 - x1) x (x4 - x2)| and L12 the side 1-2 in the plane,
    and the nodes' local coordinates in xh. cn or L12 not > 0: a degenerate element (xh not set)."""
    p0 = xa[2, 0] - xa[0, 0]
    p1 = xa[2, 1] - xa[0, 1]
    p2 = xa[2, 2] - xa[0, 2]
    q0 = xa[3, 0] - xa[1, 0]
    q1 = xa[3, 1] - xa[1, 1]
    q2 = xa[3, 2] - xa[1, 2]
    c30 = p1 * q2 - p2 * q1
    c31 = p2 * q0 - p0 * q2
    c32 = p0 * q1 - p1 * q0
    cn = np.sqrt(c30 * c30 + c31 * c31 + c32 * c32)
    if not (cn > 0.0):
        return cn, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
    e30 = c30 / cn
    e31 = c31 / cn
    e32 = c32 / cn
    s0 = xa[1, 0] - xa[0, 0]
    s1 = xa[1, 1] - xa[0, 1]
    s2 = xa[1, 2] - xa[0, 2]
    t = s0 * e30 + s1 * e31 + s2 * e32
    s0 -= t * e30
    s1 -= t * e31
    s2 -= t * e32
    L12 = np.sqrt(s0 * s0 + s1 * s1 + s2 * s2)
    if not (L12 > 0.0):
        return cn, L12, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
    e10 = s0 / L12
    e11 = s1 / L12
    e12 = s2 / L12
    e20 = e31 * e12 - e32 * e11
    e21 = e32 * e10 - e30 * e12
    e22 = e30 * e11 - e31 * e10
    xc0 = 0.25 * (xa[0, 0] + xa[1, 0] + xa[2, 0] + xa[3, 0])
    xc1 = 0.25 * (xa[0, 1] + xa[1, 1] + xa[2, 1] + xa[3, 1])
    xc2 = 0.25 * (xa[0, 2] + xa[1, 2] + xa[2, 2] + xa[3, 2])
    for a in range(4):
        r0 = xa[a, 0] - xc0
        r1 = xa[a, 1] - xc1
        r2 = xa[a, 2] - xc2
        xh[a, 0] = e10 * r0 + e11 * r1 + e12 * r2
        xh[a, 1] = e20 * r0 + e21 * r1 + e22 * r2
        xh[a, 2] = e30 * r0 + e31 * r1 + e32 * r2
    return cn, L12, e10, e11, e12, e20, e21, e22, e30, e31, e32


@njit(cache=True, inline="always")
def _fibres(e, rconn, quat, N0, Rn, dh, e10, e11, e12, e20, e21, e22, e30, e31, e32):
    """dh = the fibres d^_a = R_e R_a N0_ea in the element frame; True when one does not point to the
    element's positive side (an inverted element)."""
    bad = False
    for a in range(4):
        r = rconn[e, a]
        quat_to_matrix(quat[r, 0], quat[r, 1], quat[r, 2], quat[r, 3], Rn)
        n0x = N0[e, a, 0]
        n0y = N0[e, a, 1]
        n0z = N0[e, a, 2]
        g0 = Rn[0, 0] * n0x + Rn[0, 1] * n0y + Rn[0, 2] * n0z
        g1 = Rn[1, 0] * n0x + Rn[1, 1] * n0y + Rn[1, 2] * n0z
        g2 = Rn[2, 0] * n0x + Rn[2, 1] * n0y + Rn[2, 2] * n0z
        dh[a, 0] = e10 * g0 + e11 * g1 + e12 * g2
        dh[a, 1] = e20 * g0 + e21 * g1 + e22 * g2
        dh[a, 2] = e30 * g0 + e31 * g1 + e32 * g2
        if not (dh[a, 2] > 0.0):
            bad = True
    return bad


@njit(cache=True, inline="always")
def _through_thickness(e, ecc, zq, wq, r00, r01, r10, r11, f00, f01, f10, f11, k00, k01, k10, k11, law_id, props,
                       lam3, dl3, k33, Fm3, s, ho, hn, w, G, pstol, sig, dt):
    """Plane stress at the thickness points (history ho -> hn per point, (nq, nh)) and the resultants:
    returns (failed, NP (2x2), MP (2x2), n11, n22, n12, m11, m22, m12); failed is an ERR_* code (0: all
    points converged)."""
    nq = zq.shape[0]
    np00 = np01 = np10 = np11 = 0.0
    mp00 = mp01 = mp10 = mp11 = 0.0
    n11 = n22 = n12 = 0.0
    m11 = m22 = m12 = 0.0
    failed = 0
    for q in range(nq):
        zt = ecc + zq[q]
        # reference metric I + zeta K0 of the curved (warped) element: F2 = (F_m + zeta K) C
        j0, c00, c01, c10, c11, a00, a01, a10, a11 = _f2(zt, r00, r01, r10, r11, f00, f01, f10, f11, k00, k01, k10, k11)
        if not (a00 * a11 - a01 * a10 > 0.0):
            failed = ERR_INVERTED
            break
        # start from the linear extrapolation of lambda3 in time (most points converge at once)
        st, lm, kk = plane_stress(law_id, props, a00, a01, a10, a11, lam3[e, q] + dl3[e, q], k33[e, q],
                                  Fm3, s, ho[q], hn[q], w, G, pstol, dt)
        if st != 0:
            failed = ERR_MATERIAL
            break
        dl3[e, q] = lm - lam3[e, q]
        lam3[e, q] = lm
        k33[e, q] = kk
        sq = sig[e, q]
        for i in range(6):
            sq[i] = s[i]
        s11 = s[0]
        s22 = s[1]
        s12 = s[3]
        if not (np.isfinite(s11) and np.isfinite(s22) and np.isfinite(s12)):
            failed = ERR_NAN
            break
        wt = wq[q] * j0
        # P2 = lam3 sigma2 cof(F2) = lam3 sigma2 [[a11, -a10], [-a01, a00]], then P2 C^T
        t00 = lm * (s11 * a11 - s12 * a01)
        t01 = lm * (-s11 * a10 + s12 * a00)
        t10 = lm * (s12 * a11 - s22 * a01)
        t11 = lm * (-s12 * a10 + s22 * a00)
        P00 = t00 * c00 + t01 * c01
        P01 = t00 * c10 + t01 * c11
        P10 = t10 * c00 + t11 * c01
        P11 = t10 * c10 + t11 * c11
        np00 += wt * P00
        np01 += wt * P01
        np10 += wt * P10
        np11 += wt * P11
        mp00 += wt * zt * P00
        mp01 += wt * zt * P01
        mp10 += wt * zt * P10
        mp11 += wt * zt * P11
        zm = zq[q]
        n11 += wt * lm * s11
        n22 += wt * lm * s22
        n12 += wt * lm * s12
        m11 += wt * lm * zm * s11
        m22 += wt * lm * zm * s22
        m12 += wt * lm * zm * s12
    return (failed, np00, np01, np10, np11, mp00, mp01, mp10, mp11, n11, n22, n12, m11, m22, m12)


@njit(cache=True, inline="always")
def _rebar(e, rb, a0, rbf, r00, r01, r10, r11, f00, f01, f10, f11, k00, k01, k10, k11,
           np00, np01, np10, np11, mp00, mp01, mp10, mp11, n11, n22, n12, m11, m22, m12):
    """The rebar layers' forces (rbf) added to the resultants NP, MP and n, m; returns them."""
    nl = rb.shape[0]
    for L in range(nl):
        zt = rb[L, RB_ZETA]
        j0, c00, c01, c10, c11, a00, a01, a10, a11 = _f2(zt, r00, r01, r10, r11, f00, f01, f10, f11, k00, k01, k10, k11)
        b0 = a0[e, L, 0]
        b1 = a0[e, L, 1]
        ax = a00 * b0 + a01 * b1
        ay = a10 * b0 + a11 * b1
        lmb = np.sqrt(ax * ax + ay * ay)
        Nr = rb[L, RB_EA] * np.log(lmb)
        if lmb < 1.0:  # a cord in compression: the layer's compression ratio of E A (1: linear)
            Nr *= rb[L, RB_COMP]
        rbf[e, L] = Nr
        cf = Nr * rb[L, RB_INV_S] / lmb
        t00 = cf * ax * b0
        t01 = cf * ax * b1
        t10 = cf * ay * b0
        t11 = cf * ay * b1
        P00 = t00 * c00 + t01 * c01
        P01 = t00 * c10 + t01 * c11
        P10 = t10 * c00 + t11 * c01
        P11 = t10 * c10 + t11 * c11
        np00 += P00
        np01 += P01
        np10 += P10
        np11 += P11
        mp00 += zt * P00
        mp01 += zt * P01
        mp10 += zt * P10
        mp11 += zt * P11
        cc = cf / (a00 * a11 - a01 * a10)
        zm = rb[L, RB_ZMID]
        n11 += cc * ax * ax
        n22 += cc * ay * ay
        n12 += cc * ax * ay
        m11 += zm * cc * ax * ax
        m22 += zm * cc * ay * ay
        m12 += zm * cc * ax * ay
    return np00, np01, np10, np11, mp00, mp01, mp10, mp11, n11, n22, n12, m11, m22, m12


@njit(cache=True, inline="always")
def _hourglass(e, gam0, Xh0, ref, hgk, xh, dh, fl, ml, kv, sv):
    """Hourglass forces and moments (stiffness, total form) added to fl, ml; returns the element's
    hourglass energy (with the vortex mode's kv/2 sv^2)."""
    eh = 0.5 * kv * sv * sv
    km = hgk[e, 0]
    kw = hgk[e, 1]
    kt = hgk[e, 2]
    if km > 0.0 or kw > 0.0 or kt > 0.0:
        hm0 = hm1 = 0.0
        hw = -ref[e, REF_HW]
        ht0 = -ref[e, REF_HT0]
        ht1 = -ref[e, REF_HT1]
        for a in range(4):
            ga = gam0[e, a]
            hm0 += ga * xh[a, 0]
            hm1 += ga * xh[a, 1]
            hw += ga * (xh[a, 2] - Xh0[e, a, 2]) + 0.5 * ga * (Xh0[e, a, 0] * dh[a, 0]
                                                              + Xh0[e, a, 1] * dh[a, 1])
            ht0 += ga * dh[a, 0]
            ht1 += ga * dh[a, 1]
        eh = 0.5 * (km * (hm0 * hm0 + hm1 * hm1) + kw * hw * hw + kt * (ht0 * ht0 + ht1 * ht1))
        for a in range(4):
            ga = gam0[e, a]
            fl[a, 0] += km * hm0 * ga
            fl[a, 1] += km * hm1 * ga
            fl[a, 2] += kw * hw * ga
            T0 = ga * (kt * ht0 + 0.5 * kw * hw * Xh0[e, a, 0])
            T1 = ga * (kt * ht1 + 0.5 * kw * hw * Xh0[e, a, 1])
            ml[a, 0] += -dh[a, 2] * T1
            ml[a, 1] += dh[a, 2] * T0
            ml[a, 2] += dh[a, 0] * T1 - dh[a, 1] * T0
    return eh


@njit(cache=True, inline="always")
def _spin_projection(xh, fl, ml, cn):
    """The power of the net moment under the frame spin as nodal forces (exact gradient, equilibrium of
    the warped element), added to fl."""
    Mx = My = Mz = 0.0
    for a in range(4):
        Mx += xh[a, 1] * fl[a, 2] - xh[a, 2] * fl[a, 1] + ml[a, 0]
        My += xh[a, 2] * fl[a, 0] - xh[a, 0] * fl[a, 2] + ml[a, 1]
        Mz += xh[a, 0] * fl[a, 1] - xh[a, 1] * fl[a, 0] + ml[a, 2]
    L12h = xh[1, 0] - xh[0, 0]
    z21 = xh[1, 2] - xh[0, 2]
    inv2a = 1.0 / (cn)
    # current projected gradients (x^, y^): Bx = [y24, y31, y42, y13]/2A, By = [x42, x13, x24, x31]/2A
    bxc0 = (xh[1, 1] - xh[3, 1]) * inv2a
    bxc1 = (xh[2, 1] - xh[0, 1]) * inv2a
    bxc2 = (xh[3, 1] - xh[1, 1]) * inv2a
    bxc3 = (xh[0, 1] - xh[2, 1]) * inv2a
    byc0 = (xh[3, 0] - xh[1, 0]) * inv2a
    byc1 = (xh[0, 0] - xh[2, 0]) * inv2a
    byc2 = (xh[1, 0] - xh[3, 0]) * inv2a
    byc3 = (xh[2, 0] - xh[0, 0]) * inv2a
    cz = Mz * z21 / L12h
    fl[0, 2] += -Mx * byc0 + My * bxc0 - cz * byc0
    fl[1, 2] += -Mx * byc1 + My * bxc1 - cz * byc1
    fl[2, 2] += -Mx * byc2 + My * bxc2 - cz * byc2
    fl[3, 2] += -Mx * byc3 + My * bxc3 - cz * byc3
    fl[0, 1] += Mz / L12h
    fl[1, 1] -= Mz / L12h


@njit(cache=True, inline="always")
def _to_global(e, fe, me, fl, ml, va, wa, e10, e11, e12, e20, e21, e22, e30, e31, e32, dt):
    """fe, me of element e = the local forces and moments in global axes; returns their trapezoid work over
    the step with the nodal velocities va, wa."""
    de = 0.0
    for a in range(4):
        fn0 = e10 * fl[a, 0] + e20 * fl[a, 1] + e30 * fl[a, 2]
        fn1 = e11 * fl[a, 0] + e21 * fl[a, 1] + e31 * fl[a, 2]
        fn2 = e12 * fl[a, 0] + e22 * fl[a, 1] + e32 * fl[a, 2]
        mn0 = e10 * ml[a, 0] + e20 * ml[a, 1] + e30 * ml[a, 2]
        mn1 = e11 * ml[a, 0] + e21 * ml[a, 1] + e31 * ml[a, 2]
        mn2 = e12 * ml[a, 0] + e22 * ml[a, 1] + e32 * ml[a, 2]
        de += 0.5 * dt * ((fe[e, a, 0] + fn0) * va[a, 0] + (fe[e, a, 1] + fn1) * va[a, 1]
                            + (fe[e, a, 2] + fn2) * va[a, 2]
                            + (me[e, a, 0] + mn0) * wa[a, 0] + (me[e, a, 1] + mn1) * wa[a, 1]
                            + (me[e, a, 2] + mn2) * wa[a, 2])
        fe[e, a, 0] = fn0
        fe[e, a, 1] = fn1
        fe[e, a, 2] = fn2
        me[e, a, 0] = mn0
        me[e, a, 1] = mn1
        me[e, a, 2] = mn2
    return de


@njit(cache=True, inline="always")
def _resultants(e, res, cpsi, f00, f01, f10, f11, n11, n22, n12, m11, m22, m12, Qx, Qy):
    """res[e] = the resultants in the convected material axes m1 = F_m (cos psi0, sin psi0) / |.|."""
    ca = cpsi[e, 0]
    sa = cpsi[e, 1]
    u0 = f00 * ca + f01 * sa
    u1 = f10 * ca + f11 * sa
    un = np.sqrt(u0 * u0 + u1 * u1)
    ca = u0 / un
    sa = u1 / un
    cc2 = ca * ca
    ss2 = sa * sa
    cs = ca * sa
    res[e, RES_N11] = cc2 * n11 + ss2 * n22 + 2.0 * cs * n12
    res[e, RES_N22] = ss2 * n11 + cc2 * n22 - 2.0 * cs * n12
    res[e, RES_N12] = cs * (n22 - n11) + (cc2 - ss2) * n12
    res[e, RES_M11] = cc2 * m11 + ss2 * m22 + 2.0 * cs * m12
    res[e, RES_M22] = ss2 * m11 + cc2 * m22 - 2.0 * cs * m12
    res[e, RES_M12] = cs * (m22 - m11) + (cc2 - ss2) * m12
    res[e, RES_Q1] = ca * Qx + sa * Qy
    res[e, RES_Q2] = -sa * Qx + ca * Qy


@njit(cache=True, inline="always")
def _stable_step(f00, f01, f10, f11, detm, om20e, mse):
    """The element's stable step: the reference bound om20 times the largest in-plane stretch squared,
    over the mass-scaling factor."""
    trc = f00 * f00 + f01 * f01 + f10 * f10 + f11 * f11
    disc = trc * trc - 4.0 * detm * detm
    smax2 = 0.5 * (trc + np.sqrt(disc if disc > 0.0 else 0.0))
    if smax2 < 1.0:
        smax2 = 1.0
    om2 = om20e * smax2 / mse
    d = 2.0 / np.sqrt(om2)
    return d


@njit(parallel=True, cache=True)
def shell4_forces(conn, rconn, alive, X, u, v, omega, quat, B0, gam0, Xh0, N0, ref, A0, law_id, props, sec,
                  zq, wq, rb, a0, cpsi, hgk, om20, lam3, dl3, k33, hist_o, hist_n, sig, res, rbf, fe, me, dte, eint,
                  ehge, ms, dt, F3, s6, mw, loc, out):
    """Co-rotational S4R element forces (see the module docstring).

    hist_o, hist_n: the points' history at t^n and t^(n+1), (ne, nq, nh); (1, nq, 1) for a law without
    history (every element then shares the one unused row). loc: per-chunk scratch (nch, 8, 4, 3): x,
    xhat, dhat, f^, m^, v, omega, R."""
    ne = conn.shape[0]
    nch = out.shape[0]
    ecc = sec[SEC_ECC]
    kgh = sec[SEC_KGH]
    G = sec[SEC_G]
    pstol = sec[SEC_PSTOL]  # (SEC_C0, SEC_NU, SEC_HGF: section constants for reports; the step uses om20)
    hw = 1 if hist_o.shape[0] == ne else 0  # history rows per element: one each, or the shared unused row
    for c in prange(nch):
        e0, e1 = chunk_range(c, ne, nch)
        xa = loc[c, 0]
        xh = loc[c, 1]
        dh = loc[c, 2]
        fl = loc[c, 3]
        ml = loc[c, 4]
        va = loc[c, 5]
        wa = loc[c, 6]
        Rn = loc[c, 7, :3, :]
        Fm3 = F3[c]
        s = s6[c]
        w = mw[c]
        dtmin = 1e300
        work = 0.0
        ehg = 0.0
        err_e = -1
        err_c = 0
        for e in range(e0, e1):
            if not alive[e]:
                continue
            for a in range(4):
                n = conn[e, a]
                r = rconn[e, a]
                for i in range(3):
                    xa[a, i] = X[n, i] + u[n, i]
                    va[a, i] = v[n, i]
                    wa[a, i] = omega[r, i]
            cn, L12, e10, e11, e12, e20, e21, e22, e30, e31, e32 = _corotational_frame(xa, xh)
            if not (cn > 0.0 and L12 > 0.0):
                if err_e < 0:
                    err_e, err_c = e, ERR_INVERTED
                continue
            bad = _fibres(e, rconn, quat, N0, Rn, dh, e10, e11, e12, e20, e21, e22, e30, e31, e32)
            # --- membrane F_m and fibre gradient K (2x2, local)
            f00 = f01 = f10 = f11 = 0.0
            k00 = k01 = k10 = k11 = 0.0
            gx = -ref[e, REF_G0]
            gy = -ref[e, REF_G1]
            r00 = ref[e, REF_K00]
            r01 = ref[e, REF_K01]
            r10 = ref[e, REF_K10]
            r11 = ref[e, REF_K11]
            for a in range(4):
                bx = B0[e, a, 0]
                by = B0[e, a, 1]
                f00 += xh[a, 0] * bx
                f01 += xh[a, 0] * by
                f10 += xh[a, 1] * bx
                f11 += xh[a, 1] * by
                k00 += dh[a, 0] * bx
                k01 += dh[a, 0] * by
                k10 += dh[a, 1] * bx
                k11 += dh[a, 1] * by
                gx += 0.25 * dh[a, 0]
                gy += 0.25 * dh[a, 1]
            detm = f00 * f11 - f01 * f10
            if bad or not (detm > 0.0):
                if err_e < 0:
                    err_e, err_c = e, ERR_INVERTED
                continue
            (failed, np00, np01, np10, np11, mp00, mp01, mp10, mp11, n11, n22, n12, m11, m22,
             m12) = _through_thickness(e, ecc, zq, wq, r00, r01, r10, r11, f00, f01, f10, f11, k00, k01, k10, k11,
                                       law_id, props, lam3, dl3, k33, Fm3, s, hist_o[e * hw], hist_n[e * hw], w, G,
                                       pstol, sig, dt)
            if failed:
                if err_e < 0:
                    err_e, err_c = e, failed
                continue
            np00, np01, np10, np11, mp00, mp01, mp10, mp11, n11, n22, n12, m11, m22, m12 = _rebar(
                e, rb, a0, rbf, r00, r01, r10, r11, f00, f01, f10, f11, k00, k01, k10, k11,
                np00, np01, np10, np11, mp00, mp01, mp10, mp11, n11, n22, n12, m11, m22, m12)
            # --- transverse shear
            Qx = kgh * gx
            Qy = kgh * gy
            # --- vortex mode: the skew part of F_m^T K (zero for every Kirchhoff or rigid motion) carries the
            # linear transverse-shear field the centre point misses; energy kv/2 sv^2 (physical stiffness)
            kv = hgk[e, 3]
            sv = 0.5 * ((f00 * k01 + f10 * k11) - (f01 * k00 + f11 * k10)) - ref[e, REF_SV]
            if kv > 0.0:
                cv = 0.5 * kv * sv / A0[e]
                np00 += cv * k01
                np10 += cv * k11
                np01 -= cv * k00
                np11 -= cv * k10
                mp00 -= cv * f01
                mp10 -= cv * f11
                mp01 += cv * f00
                mp11 += cv * f10
            # --- local forces and moments at a fixed frame
            ar = A0[e]
            for a in range(4):
                bx = B0[e, a, 0]
                by = B0[e, a, 1]
                fl[a, 0] = ar * (np00 * bx + np01 * by)
                fl[a, 1] = ar * (np10 * bx + np11 * by)
                fl[a, 2] = 0.0
                G0 = ar * (mp00 * bx + mp01 * by + 0.25 * Qx)
                G1 = ar * (mp10 * bx + mp11 * by + 0.25 * Qy)
                ml[a, 0] = -dh[a, 2] * G1
                ml[a, 1] = dh[a, 2] * G0
                ml[a, 2] = dh[a, 0] * G1 - dh[a, 1] * G0
            eh = _hourglass(e, gam0, Xh0, ref, hgk, xh, dh, fl, ml, kv, sv)
            _spin_projection(xh, fl, ml, cn)
            de = _to_global(e, fe, me, fl, ml, va, wa, e10, e11, e12, e20, e21, e22, e30, e31, e32, dt)
            # element strain energy: its work less the change of its hourglass energy
            de -= eh - ehge[e]
            ehge[e] = eh
            ehg += eh
            eint[e] += de
            work += de
            _resultants(e, res, cpsi, f00, f01, f10, f11, n11, n22, n12, m11, m22, m12, Qx, Qy)
            d = _stable_step(f00, f01, f10, f11, detm, om20[e], ms[e])
            dte[e] = d
            if d < dtmin:
                dtmin = d
        store_chunk_out(out, c, dtmin, work, ehg, 0.0, 0.0, err_e, err_c)
