"""Internal-force kernels of the 8-node hexahedron (pure numba functions over block arrays).

Both kernels loop over a fixed number of element chunks (``out.shape[0]``, set by the element count,
not by the thread count), so every reduction is summed in the same order whatever the threads:
results are bitwise reproducible across thread counts. Each chunk writes element-local forces
``fe`` and one row of ``out``; the nodal scatter is a separate gather (``scatter.py``).

Per element and step (state at t^n, velocities at t^(n-1/2), increment dt = t^n - t^(n-1)):

* F = I + sum_a u_a (x) G_a, Fdot = sum_a v_a (x) G_a, D = sym(Fdot F^-1);
* Cauchy stress from the material point kernel (the point-kernel contract of docs/snow_cap.md);
* bulk viscosity (Abaqus Analysis Manual 6.3.3): p_bv = b1 rho c Le tr D - rho (b2 Le tr D)^2 [tr D < 0],
  added to sigma as p_bv I;
* internal force f_a = V0 P G_a, P = J sigma F^-T (one point) or f_a = sum_g sigma_g grad_x N_a dv_g
  with the mean-dilatation F-bar F_g (J_bar/J_g)^(1/3), J_bar = v/V0 (Hughes 1980; eight points);
* Flanagan-Belytschko hourglass control for the one-point element in total (stiffness) form,
  f_a += k gamma_a h, h = sum_b u_b gamma_b, energy k|h|^2/2, and/or viscous form c gamma_a hdot;
* element stable time step Le / (Q + sqrt(Q^2 + c^2)), Q = b1 c + b2 Le |tr D| (compression), c the wave
  speed over sqrt(mass-scaling factor), Le = V / sqrt(2 sum_a |b_a|^2) with b_a = int grad_x N_a dv, the
  Flanagan-Belytschko bound omega_max^2 <= 8 c^2 sum|b_a|^2 / V^2 (Le = L/sqrt(3) for a cube of side L:
  the one-point hexahedron's dilatational mode of a nearly incompressible solid needs it);
* per-element strain energy ``eint`` += dt V (sigma^(n-1) + sigma^n)/2 : D (the block's share of the internal
  energy, and what erosion books when an element leaves; the global internal work is the nodal trapezoid
  sum in ``node_kernels.central_difference``).

Eroded elements (``alive[e] == 0``) are skipped; whoever erodes an element zeroes its ``fe``,
sets its ``dte`` to infinity and books its energy (``fesnow.explicit.erosion``).
"""
from __future__ import annotations

import numpy as np
from numba import njit, prange

from fesnow.chunks import chunk_range
from fesnow.materials.dispatch import material_update

from fesnow.linalg3 import det3, inv3

#: kernel compile flags: strict IEEE arithmetic. With FMA contraction ("contract", "arcp") LLVM fuses
#: differently when a callee (the material laws) was compiled in the same process and inlined or was
#: loaded from the numba cache and linked, so the last bits of a result depended on which process had
#: filled the cache (docs/verification.md, "Bitwise reproducibility"). Division by zero yields Inf
#: instead of raising (numpy error model).
FAST = False

# columns of the per-chunk output row
OUT_DT, OUT_WORK, OUT_EHG, OUT_DHG, OUT_DBV, OUT_ERR_ELEM, OUT_ERR_CODE = range(7)
OUT_WIDTH = 8
ERR_NONE, ERR_INVERTED, ERR_NAN, ERR_MATERIAL, ERR_OUTSIDE = 0, 1, 2, 3, 4  # ERR_OUTSIDE: a material point left its grid


@njit(cache=True, inline="always")
def _gather(conn, e, u, v, ue, ve):
    for a in range(8):
        n = conn[e, a]
        for i in range(3):
            ue[a, i] = u[n, i]
            ve[a, i] = v[n, i]


@njit(cache=True, inline="always")
def _power(s, pbv, Fd, Fi):
    """(sigma + p_bv I) : D with D = sym(Fdot F^-1)."""
    return _power6(s[0] + pbv, s[1] + pbv, s[2] + pbv, s[3], s[4], s[5], Fd, Fi)


@njit(cache=True, inline="always")
def _power6(s0, s1, s2, s3, s4, s5, Fd, Fi):
    l00 = Fd[0, 0] * Fi[0, 0] + Fd[0, 1] * Fi[1, 0] + Fd[0, 2] * Fi[2, 0]
    l11 = Fd[1, 0] * Fi[0, 1] + Fd[1, 1] * Fi[1, 1] + Fd[1, 2] * Fi[2, 1]
    l22 = Fd[2, 0] * Fi[0, 2] + Fd[2, 1] * Fi[1, 2] + Fd[2, 2] * Fi[2, 2]
    l01 = Fd[0, 0] * Fi[0, 1] + Fd[0, 1] * Fi[1, 1] + Fd[0, 2] * Fi[2, 1]
    l10 = Fd[1, 0] * Fi[0, 0] + Fd[1, 1] * Fi[1, 0] + Fd[1, 2] * Fi[2, 0]
    l12 = Fd[1, 0] * Fi[0, 2] + Fd[1, 1] * Fi[1, 2] + Fd[1, 2] * Fi[2, 2]
    l21 = Fd[2, 0] * Fi[0, 1] + Fd[2, 1] * Fi[1, 1] + Fd[2, 2] * Fi[2, 1]
    l02 = Fd[0, 0] * Fi[0, 2] + Fd[0, 1] * Fi[1, 2] + Fd[0, 2] * Fi[2, 2]
    l20 = Fd[2, 0] * Fi[0, 0] + Fd[2, 1] * Fi[1, 0] + Fd[2, 2] * Fi[2, 0]
    return s0 * l00 + s1 * l11 + s2 * l22 + s3 * (l01 + l10) + s4 * (l12 + l21) + s5 * (l02 + l20)


@njit(cache=True, inline="always")
def _bulk_viscosity(rho, c, Le, trD, b1, b2):
    p = b1 * rho * c * Le * trD
    q = b1 * c
    if trD < 0.0:
        p -= rho * (b2 * Le * trD) ** 2
        q += b2 * b2 * Le * (-trD)
    return p, q


@njit(cache=True, inline="always")
def store_chunk_out(out, c, dtmin, work, ehg, dhg, dbv, err_e, err_c):
    """Row c of a force kernel's per-chunk output (the element kernels share its columns)."""
    out[c, OUT_DT] = dtmin
    out[c, OUT_WORK] = work
    out[c, OUT_EHG] = ehg
    out[c, OUT_DHG] = dhg
    out[c, OUT_DBV] = dbv
    out[c, OUT_ERR_ELEM] = err_e
    out[c, OUT_ERR_CODE] = err_c


@njit(parallel=True, cache=True, fastmath=FAST, error_model="numpy")
def hex8r_forces(conn, alive, u, v, G, gam, V0, law_id, props, store_F, F_old, F_new, h_old, h_new, sig,
                 fe, dte, eint, hgk, hgc, b1, b2, ms, dt, scr, xs, hs, mw, out):
    """One-point hexahedron with FB hourglass control (see module docstring).

    ``store_F``: keep F per element (laws with history need F at the start of the step). The
    kinematics live in scalars (registers); only the material call sees F through chunk scratch."""
    ne = conn.shape[0]
    nch = out.shape[0]
    nh = h_old.shape[2] if store_F else 0
    for c in prange(nch):
        e0, e1 = chunk_range(c, ne, nch)
        F = scr[c, 0]
        F0 = scr[c, 1]
        ue = xs[c, 0]
        ve = xs[c, 1]
        ho = hs[c, 0]
        hn = hs[c, 1]
        s = hs[c, 2]
        w = mw[c]
        dtmin = 1e300
        work = 0.0
        ehg = 0.0
        dhg = 0.0
        dbv = 0.0
        err_e = -1
        err_c = 0
        for e in range(e0, e1):
            if not alive[e]:
                continue  # eroded: fe stays zero, dte stays infinite
            f00 = f11 = f22 = 1.0
            f01 = f02 = f10 = f12 = f20 = f21 = 0.0
            d00 = d01 = d02 = d10 = d11 = d12 = d20 = d21 = d22 = 0.0
            for a in range(8):
                n = conn[e, a]
                g0 = G[e, a, 0]
                g1 = G[e, a, 1]
                g2 = G[e, a, 2]
                u0 = u[n, 0]
                u1 = u[n, 1]
                u2 = u[n, 2]
                v0 = v[n, 0]
                v1 = v[n, 1]
                v2 = v[n, 2]
                ue[a, 0] = u0
                ue[a, 1] = u1
                ue[a, 2] = u2
                ve[a, 0] = v0
                ve[a, 1] = v1
                ve[a, 2] = v2
                f00 += u0 * g0
                f01 += u0 * g1
                f02 += u0 * g2
                f10 += u1 * g0
                f11 += u1 * g1
                f12 += u1 * g2
                f20 += u2 * g0
                f21 += u2 * g1
                f22 += u2 * g2
                d00 += v0 * g0
                d01 += v0 * g1
                d02 += v0 * g2
                d10 += v1 * g0
                d11 += v1 * g1
                d12 += v1 * g2
                d20 += v2 * g0
                d21 += v2 * g1
                d22 += v2 * g2
            c00 = f11 * f22 - f12 * f21
            c01 = f12 * f20 - f10 * f22
            c02 = f10 * f21 - f11 * f20
            J = f00 * c00 + f01 * c01 + f02 * c02
            if not (J > 0.0):
                if err_e < 0:  # J is NaN when a nodal displacement is not finite
                    err_e, err_c = e, (ERR_INVERTED if J <= 0.0 else ERR_NAN)
                continue
            r = 1.0 / J
            # Fi = F^-1
            i00 = c00 * r
            i10 = c01 * r
            i20 = c02 * r
            i01 = (f02 * f21 - f01 * f22) * r
            i11 = (f00 * f22 - f02 * f20) * r
            i21 = (f01 * f20 - f00 * f21) * r
            i02 = (f01 * f12 - f02 * f11) * r
            i12 = (f02 * f10 - f00 * f12) * r
            i22 = (f00 * f11 - f01 * f10) * r
            F[0, 0] = f00
            F[0, 1] = f01
            F[0, 2] = f02
            F[1, 0] = f10
            F[1, 1] = f11
            F[1, 2] = f12
            F[2, 0] = f20
            F[2, 1] = f21
            F[2, 2] = f22
            if store_F:
                for i in range(3):
                    for j in range(3):
                        F0[i, j] = F_old[e, 0, i, j]
                for k in range(nh):
                    ho[k] = h_old[e, 0, k]
            cw = material_update(law_id, props, F0, F, dt, ho, hn, s, w)
            s0 = s[0]
            s1 = s[1]
            s2 = s[2]
            s3 = s[3]
            s4 = s[4]
            s5 = s[5]
            if not (cw > 0.0):
                if err_e < 0:
                    err_e, err_c = e, ERR_MATERIAL
                continue
            if not (np.isfinite(s0 + s1 + s2) and np.isfinite(s3 + s4 + s5)):
                if err_e < 0:
                    err_e, err_c = e, ERR_NAN
                continue
            if store_F:
                for i in range(3):
                    for j in range(3):
                        F_new[e, 0, i, j] = F[i, j]
                for k in range(nh):
                    h_new[e, 0, k] = hn[k]
            # L = Fdot F^-1
            l00 = d00 * i00 + d01 * i10 + d02 * i20
            l11 = d10 * i01 + d11 * i11 + d12 * i21
            l22 = d20 * i02 + d21 * i12 + d22 * i22
            l01 = d00 * i01 + d01 * i11 + d02 * i21
            l10 = d10 * i00 + d11 * i10 + d12 * i20
            l12 = d10 * i02 + d11 * i12 + d12 * i22
            l21 = d20 * i01 + d21 * i11 + d22 * i21
            l02 = d00 * i02 + d01 * i12 + d02 * i22
            l20 = d20 * i00 + d21 * i10 + d22 * i20
            trD = l00 + l11 + l22
            if not np.isfinite(trD):  # a nodal velocity is not finite
                if err_e < 0:
                    err_e, err_c = e, ERR_NAN
                continue
            vol = J * V0[e]
            # strain power by the trapezoid rule on the stress (sig still holds the previous stress)
            m0 = 0.5 * (s0 + sig[e, 0, 0])
            m1 = 0.5 * (s1 + sig[e, 0, 1])
            m2 = 0.5 * (s2 + sig[e, 0, 2])
            m3 = 0.5 * (s3 + sig[e, 0, 3])
            m4 = 0.5 * (s4 + sig[e, 0, 4])
            m5 = 0.5 * (s5 + sig[e, 0, 5])
            de = dt * vol * (m0 * l00 + m1 * l11 + m2 * l22 + m3 * (l01 + l10) + m4 * (l12 + l21)
                             + m5 * (l02 + l20))
            eint[e] += de
            work += de
            sig[e, 0, 0] = s0
            sig[e, 0, 1] = s1
            sig[e, 0, 2] = s2
            sig[e, 0, 3] = s3
            sig[e, 0, 4] = s4
            sig[e, 0, 5] = s5
            # b_a / vol = F^-T G_a; the force f_a = vol (sigma + p_bv I) F^-T G_a
            bb = 0.0
            for a in range(8):
                g0 = G[e, a, 0]
                g1 = G[e, a, 1]
                g2 = G[e, a, 2]
                t0 = i00 * g0 + i10 * g1 + i20 * g2
                t1 = i01 * g0 + i11 * g1 + i21 * g2
                t2 = i02 * g0 + i12 * g1 + i22 * g2
                bb += t0 * t0 + t1 * t1 + t2 * t2
            Le = 1.0 / np.sqrt(2.0 * bb)
            rho = props[0] * r
            pbv, q = _bulk_viscosity(rho, cw, Le, trD, b1, b2)
            dbv += dt * pbv * trD * vol
            rms = 1.0 / np.sqrt(ms[e])
            ceff = cw * rms
            qe = q * rms
            dd = Le / (qe + np.sqrt(qe * qe + ceff * ceff))
            dte[e] = dd
            if dd < dtmin:
                dtmin = dd
            p00 = vol * (s0 + pbv)
            p11 = vol * (s1 + pbv)
            p22 = vol * (s2 + pbv)
            p01 = vol * s3
            p12 = vol * s4
            p02 = vol * s5
            for a in range(8):
                g0 = G[e, a, 0]
                g1 = G[e, a, 1]
                g2 = G[e, a, 2]
                t0 = i00 * g0 + i10 * g1 + i20 * g2
                t1 = i01 * g0 + i11 * g1 + i21 * g2
                t2 = i02 * g0 + i12 * g1 + i22 * g2
                fe[e, a, 0] = p00 * t0 + p01 * t1 + p02 * t2
                fe[e, a, 1] = p01 * t0 + p11 * t1 + p12 * t2
                fe[e, a, 2] = p02 * t0 + p12 * t1 + p22 * t2
            k = hgk[e]
            cv = hgc[e]
            if cv > 0.0 or k > 0.0:
                for m in range(4):
                    h0 = h1 = h2 = 0.0
                    r0 = r1 = r2 = 0.0
                    for a in range(8):
                        ga = gam[e, m, a]
                        h0 += ue[a, 0] * ga
                        h1 += ue[a, 1] * ga
                        h2 += ue[a, 2] * ga
                        r0 += ve[a, 0] * ga
                        r1 += ve[a, 1] * ga
                        r2 += ve[a, 2] * ga
                    ehg += 0.5 * k * (h0 * h0 + h1 * h1 + h2 * h2)
                    dhg += dt * cv * (r0 * r0 + r1 * r1 + r2 * r2)
                    q0 = k * h0 + cv * r0
                    q1 = k * h1 + cv * r1
                    q2 = k * h2 + cv * r2
                    for a in range(8):
                        ga = gam[e, m, a]
                        fe[e, a, 0] += ga * q0
                        fe[e, a, 1] += ga * q1
                        fe[e, a, 2] += ga * q2
        store_chunk_out(out, c, dtmin, work, ehg, dhg, dbv, err_e, err_c)


@njit(parallel=True, cache=True, fastmath=FAST, error_model="numpy")
def hex8f_forces(conn, alive, u, v, dNdX, dvol, V0, law_id, props, F_old, F_new, h_old, h_new, sig,
                 fe, dte, eint, b1, b2, ms, dt, scr, xs, mw, out):
    """Fully integrated hexahedron (2x2x2) with the mean-dilatation F-bar (see module docstring)."""
    ne = conn.shape[0]
    nch = out.shape[0]
    for c in prange(nch):
        e0, e1 = chunk_range(c, ne, nch)
        Fd = scr[c, 0]
        Fi = scr[c, 1]
        Fb = scr[c, 2]
        xe = xs[c, 0]
        ue = xs[c, 1]
        ve = xs[c, 2]
        fa = xs[c, 3]
        w = mw[c]
        dtmin = 1e300
        work = 0.0
        dbv = 0.0
        err_e = -1
        err_c = 0
        for e in range(e0, e1):
            if not alive[e]:
                continue  # eroded: fe stays zero, dte stays infinite
            _gather(conn, e, u, v, ue, ve)
            # current volume from the Gauss-point Jacobians
            vol = 0.0
            bad = 0
            for g in range(8):
                F = F_new[e, g]
                for i in range(3):
                    for j in range(3):
                        acc = 1.0 if i == j else 0.0
                        for a in range(8):
                            acc += ue[a, i] * dNdX[e, g, a, j]
                        F[i, j] = acc
                Jg = det3(F)
                if not (Jg > 0.0):
                    bad = ERR_INVERTED if (Jg <= 0.0 or bad == ERR_INVERTED) else ERR_NAN
                vol += Jg * dvol[e, g]
            if bad:
                if err_e < 0:
                    err_e, err_c = e, bad
                continue
            Jbar = vol / V0[e]
            for a in range(8):
                for i in range(3):
                    fa[a, i] = 0.0
                    xe[a, i] = 0.0  # accumulates b_a = int grad_x N_a dv
            cmax = 0.0
            trDm = 0.0
            psum = 0.0  # sum_g Jbar dvol_g p_g: the mean pressure times the current volume
            failed = 0
            for g in range(8):
                F = F_new[e, g]
                Jg = det3(F)
                inv3(F, Jg, Fi)
                f = (Jbar / Jg) ** (1.0 / 3.0)
                for i in range(3):
                    for j in range(3):
                        Fb[i, j] = f * F[i, j]
                s = sig[e, g]
                o0, o1, o2, o3, o4, o5 = s[0], s[1], s[2], s[3], s[4], s[5]
                # F_old holds the previous F-bar of this point
                cw = material_update(law_id, props, F_old[e, g], Fb, dt, h_old[e, g], h_new[e, g], s, w)
                if not (cw > 0.0):
                    failed = ERR_MATERIAL
                    break
                if cw > cmax:
                    cmax = cw
                for i in range(3):
                    for j in range(3):
                        acc = 0.0
                        for a in range(8):
                            acc += ve[a, i] * dNdX[e, g, a, j]
                        Fd[i, j] = acc
                trD = 0.0
                for i in range(3):
                    for k in range(3):
                        trD += Fd[i, k] * Fi[k, i]
                trDm += trD * Jg * dvol[e, g]
                de = 0.5 * dt * Jg * dvol[e, g] * (_power(s, 0.0, Fd, Fi) + _power6(o0, o1, o2, o3, o4, o5, Fd, Fi))
                eint[e] += de
                work += de
                # store F-bar for the next step's F_old (swap keeps F_new as the new "old")
                for i in range(3):
                    for j in range(3):
                        F[i, j] = Fb[i, j]
                if not (np.isfinite(s[0]) and np.isfinite(s[1]) and np.isfinite(s[2])
                        and np.isfinite(s[3]) and np.isfinite(s[4]) and np.isfinite(s[5])):
                    failed = ERR_NAN
                    break
                # f_a = d/du_a sum_g W(Fbar_g) dvol_g = sum_g Jbar dvol_g dev(sigma_g) grad_x N_a(F_g)
                #       + (sum_g Jbar dvol_g p_g) / v  int grad_x N_a dv   (grad_x N = dN/dX F^-1)
                sc = Jg * dvol[e, g]
                sd = Jbar * dvol[e, g]
                pm = (s[0] + s[1] + s[2]) / 3.0
                psum += sd * pm
                d0 = s[0] - pm
                d1 = s[1] - pm
                d2 = s[2] - pm
                for a in range(8):
                    g0 = dNdX[e, g, a, 0]
                    g1 = dNdX[e, g, a, 1]
                    g2 = dNdX[e, g, a, 2]
                    b0 = g0 * Fi[0, 0] + g1 * Fi[1, 0] + g2 * Fi[2, 0]
                    bb1 = g0 * Fi[0, 1] + g1 * Fi[1, 1] + g2 * Fi[2, 1]
                    bb2 = g0 * Fi[0, 2] + g1 * Fi[1, 2] + g2 * Fi[2, 2]
                    xe[a, 0] += sc * b0
                    xe[a, 1] += sc * bb1
                    xe[a, 2] += sc * bb2
                    fa[a, 0] += sd * (d0 * b0 + s[3] * bb1 + s[5] * bb2)
                    fa[a, 1] += sd * (s[3] * b0 + d1 * bb1 + s[4] * bb2)
                    fa[a, 2] += sd * (s[5] * b0 + s[4] * bb1 + d2 * bb2)
            if failed:
                if err_e < 0:
                    err_e, err_c = e, failed
                continue
            pv = psum / vol
            for a in range(8):
                for i in range(3):
                    fa[a, i] += pv * xe[a, i]
            bsq = 0.0
            for a in range(8):
                bsq += xe[a, 0] ** 2 + xe[a, 1] ** 2 + xe[a, 2] ** 2
            Le = vol / np.sqrt(2.0 * bsq)
            # bulk viscosity on the mean dilatation rate, as a uniform pressure over the element
            trD = trDm / vol
            if not np.isfinite(trD):  # a nodal velocity is not finite
                if err_e < 0:
                    err_e, err_c = e, ERR_NAN
                continue
            rho = props[0] / Jbar
            pbv, q = _bulk_viscosity(rho, cmax, Le, trD, b1, b2)
            dbv += dt * pbv * trD * vol
            if pbv != 0.0:
                for g in range(8):
                    F = F_new[e, g]  # holds F-bar now; grad_x N needs the true F_g: rebuild it
                    for i in range(3):
                        for j in range(3):
                            acc = 1.0 if i == j else 0.0
                            for a in range(8):
                                acc += ue[a, i] * dNdX[e, g, a, j]
                            Fd[i, j] = acc
                    Jg = det3(Fd)
                    inv3(Fd, Jg, Fi)
                    sc = pbv * Jg * dvol[e, g]
                    for a in range(8):
                        for i in range(3):
                            fa[a, i] += sc * (dNdX[e, g, a, 0] * Fi[0, i] + dNdX[e, g, a, 1] * Fi[1, i]
                                              + dNdX[e, g, a, 2] * Fi[2, i])
            ceff = cmax / np.sqrt(ms[e])
            qe = q / np.sqrt(ms[e])
            d = Le / (qe + np.sqrt(qe * qe + ceff * ceff))
            dte[e] = d
            if d < dtmin:
                dtmin = d
            for a in range(8):
                for i in range(3):
                    fe[e, a, i] = fa[a, i]
        store_chunk_out(out, c, dtmin, work, 0.0, 0.0, dbv, err_e, err_c)


# --- corner Jacobians (element health) ---------------------------------------------------------
# The one-point element checks J only at its centre, where a hexahedron folded through one face or
# collapsed onto a corner can still read J ~ 1. The trilinear map's Jacobian at corner a is
# J_a = det[x_i - x_a, x_j - x_a, x_k - x_a] / 8 with i, j, k the corner's three edge neighbours in
# right-handed order (Knupp 2000, "Achieving finite element mesh quality via optimization of the
# Jacobian matrix norm and associated quantities", Part II, Int. J. Numer. Meth. Eng. 48); the map is
# invertible only if every J_a > 0. The scaled corner Jacobian J_a / (|e_i| |e_j| |e_k|) is 1 at the
# corners of a cube and <= 0 at an inverted corner: its minimum is the distortion health number.
#: edge neighbours (right-handed) of each corner of the VTK/Abaqus hexahedron
CORNER_NB = np.array([[1, 3, 4], [2, 0, 5], [3, 1, 6], [0, 2, 7],
                      [7, 5, 0], [4, 6, 1], [5, 7, 2], [6, 4, 3]], np.int64)
# columns of the per-chunk corner output row
CC_MIN_SJ, CC_MIN_ELEM, CC_BAD_ELEM, CC_BAD_CORNER, CC_BAD_SJ = range(5)
CC_WIDTH = 5


@njit(cache=True, inline="always")
def _corner_sj(X, u, conn, e, a, nb):
    n0 = conn[e, a]
    na = conn[e, nb[a, 0]]
    nb_ = conn[e, nb[a, 1]]
    nc = conn[e, nb[a, 2]]
    x0 = X[n0, 0] + u[n0, 0]
    y0 = X[n0, 1] + u[n0, 1]
    z0 = X[n0, 2] + u[n0, 2]
    a0 = X[na, 0] + u[na, 0] - x0
    a1 = X[na, 1] + u[na, 1] - y0
    a2 = X[na, 2] + u[na, 2] - z0
    b0 = X[nb_, 0] + u[nb_, 0] - x0
    b1 = X[nb_, 1] + u[nb_, 1] - y0
    b2 = X[nb_, 2] + u[nb_, 2] - z0
    c0 = X[nc, 0] + u[nc, 0] - x0
    c1 = X[nc, 1] + u[nc, 1] - y0
    c2 = X[nc, 2] + u[nc, 2] - z0
    det = a0 * (b1 * c2 - b2 * c1) + a1 * (b2 * c0 - b0 * c2) + a2 * (b0 * c1 - b1 * c0)
    ln = np.sqrt((a0 * a0 + a1 * a1 + a2 * a2) * (b0 * b0 + b1 * b1 + b2 * b2) * (c0 * c0 + c1 * c1 + c2 * c2))
    if ln == 0.0:
        return 0.0
    return det / ln  # NaN coordinates give NaN (reported as such)


@njit(parallel=True, cache=True, fastmath=FAST, error_model="numpy")
def hex8_corner_check(conn, alive, X, u, cmask, nb, out):
    """Scaled corner Jacobians of every live element at x = X + u (see the comment above).

    ``cmask[e]`` bit a set: corner a is checked (corners positive in the reference mesh; a corner
    collapsed in the mesh itself, a wedge as a degenerate hexahedron, is not). Per chunk row of ``out``:
    the minimum scaled Jacobian over checked corners and its element, and the first element with a
    checked corner <= 0 (or NaN), its corner and value (element -1: none)."""
    ne = conn.shape[0]
    nch = out.shape[0]
    for c in prange(nch):
        e0, e1 = chunk_range(c, ne, nch)
        smin = 1e300
        emin = -1
        bad = -1
        badc = -1
        bads = 0.0
        for e in range(e0, e1):
            if not alive[e]:
                continue
            m = cmask[e]
            for a in range(8):
                if not (m >> a) & 1:
                    continue
                sj = _corner_sj(X, u, conn, e, a, nb)
                if sj < smin:
                    smin = sj
                    emin = e
                if not (sj > 0.0) and bad < 0:
                    bad, badc, bads = e, a, sj
        out[c, CC_MIN_SJ] = smin
        out[c, CC_MIN_ELEM] = emin
        out[c, CC_BAD_ELEM] = bad
        out[c, CC_BAD_CORNER] = badc
        out[c, CC_BAD_SJ] = bads


@njit(parallel=True, cache=True)
def hex8_corner_mask(conn, X, u, nb, tol, cmask):
    """Bit a of ``cmask[e]``: the scaled Jacobian of corner a at X + u exceeds ``tol``."""
    for e in prange(conn.shape[0]):
        m = 0
        for a in range(8):
            if _corner_sj(X, u, conn, e, a, nb) > tol:
                m |= 1 << a
        cmask[e] = m
