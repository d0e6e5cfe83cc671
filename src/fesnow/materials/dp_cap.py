"""Modified Drucker-Prager/cap plasticity for snow (Abaqus form), finite strain, point level.

Yield surface (docs/snow_cap.md section 1; Abaqus Analysis User's Guide, "Modified Drucker-Prager/Cap model"),
with p = -tr(sigma)/3 (compression positive), q the Mises stress and t = q (K = 1, see below):

* shear failure  Fs = t - p tan(beta) - d                          (p <= pa - alpha ds sin(beta))
* transition     Ft = sqrt((p - pa)^2 + (t - (1 - alpha/cos(beta)) ds)^2) - alpha ds  (alpha > 0)
* cap            Fc = sqrt((p - pa)^2 + (R t / c)^2) - R ds        (p >= pa)

with ds = d + pa tan(beta), c = 1 + alpha - alpha/cos(beta), pa = (pb - R d)/(1 + R tan(beta)) and
pb = pb(eps_vol_pl) piecewise linear in the hardening table (held constant outside it). The cap's
hydrostatic yield pb is reached at t = 0 (p = pa + R ds = pb exactly). The surfaces together are the
graph q = Y(p) over p in [p_apex, pb], p_apex = -d/tan(beta).

Plastic flow (Abaqus): associated on the cap, Gc = sqrt((p - pa)^2 + (R t / c)^2); non-associated on the
shear and transition surfaces, Gs = sqrt(((pa - p) tan(beta))^2 + (t / c)^2). dGs/dp < 0 for p < pa, so
flow on the shear surface dilates (eps_vol_pl decreases, the cap softens); the shear surface itself does
not harden. Gc and Gs both have dG/dp = 0 at p = pa, so with alpha = 0 the two flow directions coincide
at the cap/shear corner (pure shear there): the corner is a point of the potential with a single normal,
and the corner return (multipliers lambda_c, lambda_s on the two surfaces) reduces to that common
direction. The return below treats cap, corner, transition and shear in one bracketed scalar equation
(see ``_return``), which cannot jump past the corner, and flags a state that ends within
1e-6 R ds of the corner as the corner (active_surface = 3).

Finite strain (choice made here): multiplicative split F = Fe Fp with the elastic left Cauchy-Green
tensor b_e = Fe Fe^T as history (initial identity, or an initial elastic strain for a geostatic state,
``initial_history_from_stress``). Each step: f = F1 F0^-1, trial b_e = f b_e f^T, spectral decomposition
(allocation-free closed form, ``linalg3.eig_sym3``), principal elastic log strains eps_i = ln(lambda_i)/2, return
mapping in principal log strains with the principal directions fixed (isotropic model; exponential map
of Simo 1992, backward Euler), new b_e = sum exp(2 eps_i) n_i n_i^T. Elasticity is Hencky: the Kirchhoff
stress tau = J [K tr(eps) I + 2 G dev(eps)] and sigma = tau / J, with K, G from the current E and nu.
The factor J in tau makes E the modulus of Cauchy stress against elastic log strain at the current
density (as Abaqus's log-strain elasticity), so E keeps its meaning under compaction; with constant
Kirchhoff moduli the snow would stiffen as 1/J (4.5 times at 909 kg/m^3) with no parameter saying so.
Optional E = E0 (rho/rho0)^n (``E_density_exponent`` n, default 0). The yield function is evaluated on
the Cauchy stress; J is fixed during the return, so the return is an ordinary backward-Euler return with
the moduli K, G.

Return mapping (K = 1 makes it exact in the p-q plane: the deviatoric direction of the trial is kept):
unknown x = increment of eps_vol_pl; p = p_tr - K x, q = Y(p; eps_vol_pl0 + x), plastic shear strain
increment (q_tr - q)/(3 G); the residual is the flow rule x g_q - de_s g_p = 0 with g the gradient of
Gc or Gs at the end state. Its root is bracketed exactly (between the trial, the corner p = pa, the cap
end p = pb and the apex; the brackets are solved exactly because pb is piecewise linear) and found by
regula falsi from the two ends, then Newton's method safeguarded by bisection (typically 2-5
evaluations, independent of the step size). If it does not converge in ``return_max_iterations`` the step
is split into 2, 4, 8, 16 sub-steps (F interpolated linearly); if that fails too, history
``return_failed`` is set to 1 (it stays 1) and the last iterate is kept: it lies on the surface by
construction. A non-finite F or det F <= 0 sets ``return_failed`` and returns -1 (the caller stops).

Tension cutoff (``tension_cutoff_pa`` t, default 0; inf = off): F_t = -p - t <= 0, a hydrostatic
(mean-stress) cutoff as Abaqus *TENSILE FAILURE / COMSOL "mean stress" cutoff (docs/snow_cap.md 1a).
Associated, purely volumetric flow: p = -t, d eps_vol_pl = (p_tr + t)/K (booked, the cap softens),
q = min(q_tr, Y(-t)) (corner with the shear line or the cap); used when the trial has p_tr < -t or the
shear/cap return ends below -t. Off, the law is bit-identical to the law without it.

Porous elasticity (``elasticity = "porous"``, Abaqus "Elastic behavior of porous materials"):
kappa/(1 + e0) ln((p0 + pt)/(p + pt)) = J^el - 1 with p0 = 0, ev = ln J^el, i.e.
p = -pt + pt exp((1 + e0)/kappa (1 - J^el)), K_t = (1 + e0)/kappa (p + pt) J^el, S = 2 G e^el with G
constant or G = 3 (1 - 2 nu)/(2 (1 + nu)) K_t; e0 = 917/rho0 - 1 by default. Same return with p(x)
nonlinear (``_return`` with ``porous``); wave speed from K_t at the end of the step (docs/snow_cap.md 1b).

Age hardening (``cohesion_scale`` s_d, ``hardening_scale`` s_b, default 1): the packed law uses d s_d and
the table's pb column times s_b; the surface is homogeneous of degree one in (d, pb), so s_d = s_b = 1 + b
scales every yield stress at a given eps_vol_pl by 1 + b (effect ``snow_sintering``, docs/effects.md).

Viscoplasticity (``viscous_relaxation_s`` eta, default 0 = off): Duvaut-Lions overstress (Duvaut & Lions
1972; Simo & Hughes 1998, Computational Inelasticity, section 2.7), eps_dot_vp = C^-1 (sigma - sigma_inv)
/ eta with sigma_inv the closest-point projection of sigma on the surface. Backward Euler from the trial:
with r = dt/eta, sigma = (sigma_tr + r sigma_inv)/(1 + r) and the internal variables
kappa = (kappa_n + r kappa_inv)/(1 + r) (kappa = eps_vol_pl, eps_shear_pl), sigma_inv and kappa_inv the
inviscid return of this trial. The blend is done in the principal elastic log strains (for Hencky
elasticity it is the stress blend above; for porous elasticity the stress follows from the blended
strain). A step with dt = 0 is elastic; at held strain the overstress decays as (1 + r)^-k ->
exp(-t/eta); eta -> 0 is the inviscid law. The overstress dissipation is part of the stress power
sigma : D, so the solver's internal work books it as it books plastic work. ``active_surface`` names
the surface of the inviscid return.

K (the Lode-angle parameter of t) must be 1: t = q, as in Abaqus/Explicit, which the thesis used.

Wave speed c = sqrt((K + 4 G/3) / rho) with K, G from the current E and rho = rho0 / J (the Cauchy
tangent of the Hencky law above).
"""
from __future__ import annotations

import math

from numba import njit

from fesnow.linalg3 import det9, eig_sym3

from .base import Law, Param, number, poisson, positive
from .dp_cap_layout import (ELASTIC, HISTORY, H_BE, H_ESH, H_EVP, H_FAIL, H_PB, H_RHO, H_SURF, P_EL, P_ETA,
                            P_PC, P_RHO0, TENSION, W_F, W_FA, W_FB)
from .dp_cap_params import (_check_alpha, _check_beta, _check_cutoff, _check_d, _check_elasticity, _check_eta,
                            _check_K, _check_maxit, _check_nexp, _check_nonneg, _check_scale, _check_table,
                            _check_void_ratio, _cross_check, _init_history, _moduli, _pack, _thesis,
                            _thesis_porous, initial_history_from_stress)
from .dp_cap_porous import _por_ev, _por_g, _por_kt, _por_p
from .dp_cap_return import _moduli_k_g, _return
from .dp_cap_surface import _inside, _pb, _surface_q

LAW_ID = 4


@njit(cache=True)
def _incr(w, oa, ob):
    """w[W_F:W_F+9] = B A^-1 for the 3x3 A = w[oa:], B = w[ob:] (row major); returns det A."""
    da = det9(w, oa)
    ia = 1.0 / da
    # inverse of A by cofactors, kept in scalars
    i00 = (w[oa + 4] * w[oa + 8] - w[oa + 5] * w[oa + 7]) * ia
    i01 = (w[oa + 2] * w[oa + 7] - w[oa + 1] * w[oa + 8]) * ia
    i02 = (w[oa + 1] * w[oa + 5] - w[oa + 2] * w[oa + 4]) * ia
    i10 = (w[oa + 5] * w[oa + 6] - w[oa + 3] * w[oa + 8]) * ia
    i11 = (w[oa] * w[oa + 8] - w[oa + 2] * w[oa + 6]) * ia
    i12 = (w[oa + 2] * w[oa + 3] - w[oa] * w[oa + 5]) * ia
    i20 = (w[oa + 3] * w[oa + 7] - w[oa + 4] * w[oa + 6]) * ia
    i21 = (w[oa + 1] * w[oa + 6] - w[oa] * w[oa + 7]) * ia
    i22 = (w[oa] * w[oa + 4] - w[oa + 1] * w[oa + 3]) * ia
    for i in range(3):
        b0 = w[ob + 3 * i]
        b1 = w[ob + 3 * i + 1]
        b2 = w[ob + 3 * i + 2]
        w[W_F + 3 * i] = b0 * i00 + b1 * i10 + b2 * i20
        w[W_F + 3 * i + 1] = b0 * i01 + b1 * i11 + b2 * i21
        w[W_F + 3 * i + 2] = b0 * i02 + b1 * i12 + b2 * i22
    return da


@njit(cache=True)
def _step(props, J, h_in, h_out, sig, w, dt):
    """One return-mapped step of duration dt with the increment f = w[W_F:W_F+9] ending at det F = J.

    Reads everything from h_in before writing h_out (they may be the same array). Returns 0 when
    converged, 1 when not. With props[P_ETA] = eta > 0 the inviscid return is blended with the trial
    (Duvaut-Lions, see the module docstring); eta = 0 skips that branch."""
    b0 = h_in[H_BE]
    b1 = h_in[H_BE + 1]
    b2 = h_in[H_BE + 2]
    b3 = h_in[H_BE + 3]
    b4 = h_in[H_BE + 4]
    b5 = h_in[H_BE + 5]
    evp0 = h_in[H_EVP]
    esh0 = h_in[H_ESH]
    fail0 = h_in[H_FAIL]
    # trial b_e = f b f^T (symmetric)
    f00 = w[W_F]
    f01 = w[W_F + 1]
    f02 = w[W_F + 2]
    f10 = w[W_F + 3]
    f11 = w[W_F + 4]
    f12 = w[W_F + 5]
    f20 = w[W_F + 6]
    f21 = w[W_F + 7]
    f22 = w[W_F + 8]
    t00 = f00 * b0 + f01 * b3 + f02 * b5
    t01 = f00 * b3 + f01 * b1 + f02 * b4
    t02 = f00 * b5 + f01 * b4 + f02 * b2
    t10 = f10 * b0 + f11 * b3 + f12 * b5
    t11 = f10 * b3 + f11 * b1 + f12 * b4
    t12 = f10 * b5 + f11 * b4 + f12 * b2
    t20 = f20 * b0 + f21 * b3 + f22 * b5
    t21 = f20 * b3 + f21 * b1 + f22 * b4
    t22 = f20 * b5 + f21 * b4 + f22 * b2
    bt0 = t00 * f00 + t01 * f01 + t02 * f02
    bt1 = t10 * f10 + t11 * f11 + t12 * f12
    bt2 = t20 * f20 + t21 * f21 + t22 * f22
    bt3 = t00 * f10 + t01 * f11 + t02 * f12
    bt4 = t10 * f20 + t11 * f21 + t12 * f22
    bt5 = t00 * f20 + t01 * f21 + t02 * f22
    status = 0
    mb, db0, db1, db2, v00, v01, v02, v10, v11, v12, v20, v21, v22 = eig_sym3(bt0, bt1, bt2, bt3, bt4, bt5)
    if not (mb > 0.0 and mb + db0 > 0.0 and mb + db1 > 0.0 and mb + db2 > 0.0):
        status = 1  # not positive definite: cannot happen for f b f^T with det f > 0 but for rounding
        mb = max(mb, 1e-300)
        db0 = max(db0, -mb * (1.0 - 1e-15))
        db1 = max(db1, -mb * (1.0 - 1e-15))
        db2 = max(db2, -mb * (1.0 - 1e-15))
    # principal elastic log strains, eps_k = ln(m + d_k)/2 = (ln m + log1p(d_k/m))/2
    lm = 0.5 * math.log(mb)
    e0 = lm + 0.5 * math.log1p(db0 / mb)
    e1 = lm + 0.5 * math.log1p(db1 / mb)
    e2 = lm + 0.5 * math.log1p(db2 / mb)
    kk, gg = _moduli_k_g(props, J)
    ev = e0 + e1 + e2
    m = ev / 3.0
    d0 = e0 - m
    d1 = e1 - m
    d2 = e2 - m
    dn = math.sqrt(1.5 * (d0 * d0 + d1 * d1 + d2 * d2))
    por = props[P_EL] != 0.0
    if por:
        p_tr = _por_p(props, ev)
        gg = _por_g(props, p_tr, ev)
    else:
        p_tr = -kk * ev
    q_tr = 2.0 * gg * dn
    pc = props[P_PC]
    if p_tr >= pc and _inside(props, p_tr, q_tr, evp0):
        p = p_tr
        evp = evp0
        pb, _ = _pb(props, evp0)
        des = 0.0
        surf = ELASTIC
        nb0, nb1, nb2, nb3, nb4, nb5 = bt0, bt1, bt2, bt3, bt4, bt5
    else:
        es_tr = 2.0 * dn / 3.0  # equivalent deviatoric elastic strain of the trial, q = 3 G es
        xx = 0.0
        g_end = gg
        cut = False
        if p_tr < pc and _inside(props, p_tr, q_tr, evp0):
            cut = True  # only the tension cutoff is violated
        else:
            p, q, evp, pb, des, surf, st, xr, gr = _return(props, por, ev if por else p_tr, es_tr if por else q_tr,
                                                           evp0, kk, gg)
            if por:
                xx = xr
                g_end = gr
            if p < pc:
                cut = True  # the shear/cap return ends beyond the cutoff: corner with the cutoff
            elif st != 0:
                status = 1
        if cut:
            # tension cutoff p >= pc (associated: purely volumetric flow), closed form: p = pc,
            # d eps_vol_pl = (p_tr - pc)/K (log strain) or ev(pc) - ev_tr (porous); q limited by the
            # shear/cap graph at pc (corner of the cutoff with the shear line or the cap)
            if por:
                ev_c = _por_ev(props, pc)
                xx = ev_c - ev
                g_end = _por_g(props, pc, ev_c)
                qt = 3.0 * g_end * es_tr
            else:
                xx = (p_tr - pc) / kk
                qt = q_tr
            evp = evp0 + xx
            pb, _ = _pb(props, evp)
            ql = _surface_q(props, pc, evp)
            q = qt if qt <= ql else ql
            des = (qt - q) / (3.0 * g_end) if g_end > 0.0 else 0.0
            p = pc
            surf = TENSION
        if por:
            sc = q / (2.0 * g_end * dn) if (dn > 0.0 and g_end > 0.0) else 0.0
            m = (ev + xx) / 3.0
            gg = g_end
        else:
            sc = q / q_tr if q_tr > 0.0 else 0.0
            m = -p / (3.0 * kk)
        if props[P_ETA] > 0.0:
            # Duvaut-Lions viscoplasticity (Simo & Hughes 1998, section 2.7): the state moves the
            # fraction wv = (dt/eta)/(1 + dt/eta) of the way from the trial to the inviscid return,
            # in the elastic log strains (= in the stress for Hencky elasticity with K, G fixed in the
            # step) and in the internal variables eps_vol_pl, eps_shear_pl.
            wv = dt / (props[P_ETA] + dt) if dt > 0.0 else 0.0
            sc = 1.0 + wv * (sc - 1.0)
            evp = evp0 + wv * (evp - evp0)
            des = wv * des
            pb, _ = _pb(props, evp)
            if por:
                ev_vp = ev + wv * xx
                m = ev_vp / 3.0
                p = _por_p(props, ev_vp)
                gg = _por_g(props, p, ev_vp)
            else:
                p = p_tr + wv * (p - p_tr)
                m = -p / (3.0 * kk)
        d0 *= sc
        d1 *= sc
        d2 *= sc
        x0 = math.exp(2.0 * (d0 + m))
        x1 = math.exp(2.0 * (d1 + m))
        x2 = math.exp(2.0 * (d2 + m))
        nb0 = x0 * v00 * v00 + x1 * v01 * v01 + x2 * v02 * v02
        nb1 = x0 * v10 * v10 + x1 * v11 * v11 + x2 * v12 * v12
        nb2 = x0 * v20 * v20 + x1 * v21 * v21 + x2 * v22 * v22
        nb3 = x0 * v00 * v10 + x1 * v01 * v11 + x2 * v02 * v12
        nb4 = x0 * v10 * v20 + x1 * v11 * v21 + x2 * v12 * v22
        nb5 = x0 * v00 * v20 + x1 * v01 * v21 + x2 * v02 * v22
    # sigma = -p I + 2 G sum d_k n_k n_k (the deviatoric part through the eigenvectors)
    s0 = 2.0 * gg * d0
    s1 = 2.0 * gg * d1
    s2 = 2.0 * gg * d2
    sig[0] = s0 * v00 * v00 + s1 * v01 * v01 + s2 * v02 * v02 - p
    sig[1] = s0 * v10 * v10 + s1 * v11 * v11 + s2 * v12 * v12 - p
    sig[2] = s0 * v20 * v20 + s1 * v21 * v21 + s2 * v22 * v22 - p
    sig[3] = s0 * v00 * v10 + s1 * v01 * v11 + s2 * v02 * v12
    sig[4] = s0 * v10 * v20 + s1 * v11 * v21 + s2 * v12 * v22
    sig[5] = s0 * v00 * v20 + s1 * v01 * v21 + s2 * v02 * v22
    h_out[H_EVP] = evp
    h_out[H_PB] = pb
    h_out[H_ESH] = esh0 + des
    h_out[H_RHO] = props[P_RHO0] / J
    h_out[H_SURF] = surf
    h_out[H_FAIL] = 1.0 if (fail0 != 0.0 or status != 0) else 0.0
    h_out[H_BE] = nb0
    h_out[H_BE + 1] = nb1
    h_out[H_BE + 2] = nb2
    h_out[H_BE + 3] = nb3
    h_out[H_BE + 4] = nb4
    h_out[H_BE + 5] = nb5
    return status


@njit(cache=True)
def update(props, F0, F1, dt, h_old, h_new, sig, work):
    w = work
    for i in range(3):
        for j in range(3):
            w[W_FA + 3 * i + j] = F0[i, j]
            w[W_FB + 3 * i + j] = F1[i, j]
    J1 = det9(w, W_FB)
    J0 = det9(w, W_FA)
    if not (J1 > 0.0 and J0 > 0.0 and J1 < 1e300 and J0 < 1e300):  # also catches NaN
        for i in range(h_old.shape[0]):
            h_new[i] = h_old[i]
        h_new[H_FAIL] = 1.0
        for i in range(6):
            sig[i] = 0.0
        return -1.0
    _incr(w, W_FA, W_FB)
    st = _step(props, J1, h_old, h_new, sig, w, dt)
    if st != 0:  # sub-step the increment: F linear between F0 and F1
        ok = False
        broke = False
        nsub = 2
        while nsub <= 16 and not ok:
            ok = True
            broke = False
            dts = dt / nsub
            for k in range(nsub):
                sa = k / nsub
                sb = (k + 1) / nsub
                for i in range(3):
                    for j in range(3):
                        dF = F1[i, j] - F0[i, j]
                        w[W_FA + 3 * i + j] = F0[i, j] + sa * dF
                        w[W_FB + 3 * i + j] = F0[i, j] + sb * dF
                jb = det9(w, W_FB)
                if not (jb > 0.0 and det9(w, W_FA) > 0.0):
                    ok = False
                    broke = True
                    break
                _incr(w, W_FA, W_FB)
                if k == 0:
                    st = _step(props, jb, h_old, h_new, sig, w, dts)
                else:
                    st = _step(props, jb, h_new, h_new, sig, w, dts)
                if st != 0:
                    ok = False
            nsub *= 2
        if broke:  # interpolated F inverted: fall back to the single (unconverged) step
            for i in range(3):
                for j in range(3):
                    w[W_FA + 3 * i + j] = F0[i, j]
                    w[W_FB + 3 * i + j] = F1[i, j]
            _incr(w, W_FA, W_FB)
            _step(props, J1, h_old, h_new, sig, w, dt)
        if not ok:
            h_new[H_FAIL] = 1.0
    if props[P_EL] != 0.0:  # porous: the current tangent K_t = A (p + pt) J^el at the end state
        p = -(sig[0] + sig[1] + sig[2]) / 3.0
        b0, b1, b2 = h_new[H_BE], h_new[H_BE + 1], h_new[H_BE + 2]
        b3, b4, b5 = h_new[H_BE + 3], h_new[H_BE + 4], h_new[H_BE + 5]
        detb = b0 * (b1 * b2 - b4 * b4) - b3 * (b3 * b2 - b4 * b5) + b5 * (b3 * b4 - b1 * b5)
        ev = 0.5 * math.log(detb) if detb > 0.0 else 0.0
        kt = _por_kt(props, p, ev)
        gt = _por_g(props, p, ev)
        if kt < 0.0:
            kt = 0.0
        return math.sqrt((kt + 4.0 * gt / 3.0) * J1 / props[P_RHO0])
    kk, gg = _moduli_k_g(props, J1)
    return math.sqrt((kk + 4.0 * gg / 3.0) * J1 / props[P_RHO0])


# ---- python side -------------------------------------------------------------------------------


LAW = Law(
    name="drucker_prager_cap",
    law_id=LAW_ID,
    params={
        "density": Param("reference density rho0 (kg/m^3)", check=positive),
        "E": Param("Young's modulus (Pa): Cauchy stress vs elastic log strain, at rho0", check=positive),
        "nu": Param("Poisson's ratio", check=poisson),
        "E_density_exponent": Param("n in E = E0 (rho/rho0)^n; 0 keeps E constant", default=0.0,
                                    check=_check_nexp),
        "d": Param("cohesion d (Pa) in the p-t plane", check=_check_d),
        "beta": Param("friction angle beta (degrees) in the p-t plane", check=_check_beta),
        "R": Param("cap eccentricity R (> 0)", check=positive),
        "eps_vol_pl0": Param("initial cap position: initial volumetric plastic strain (compression +)",
                             check=number),
        "alpha": Param("transition surface radius parameter alpha (0 = corner)", default=0.0,
                       check=_check_alpha),
        "K": Param("flow-stress ratio K of t; only 1 (t = q) is implemented", default=1.0, check=_check_K),
        "hardening": Param("cap hardening table, rows [pb (Pa), eps_vol_pl (log strain, compression +)], "
                           "pb strictly increasing", check=_check_table),
        "return_max_iterations": Param("Newton/bisection iterations of the return before sub-stepping",
                                       default=60, check=_check_maxit),
        "tension_cutoff_pa": Param("hydrostatic tension cutoff p >= -tension_cutoff_pa (Pa); 0: no mean "
                                   "tension (default); inf: off (the shear apex bounds tension)",
                                   default=0.0, check=_check_cutoff),
        "elasticity": Param("'log_strain' (Hencky, E and nu; default) or 'porous' (Abaqus logarithmic "
                            "porous elasticity: porous_kappa, porous_tensile_limit_pa, e0, nu or G)",
                            default="log_strain", check=_check_elasticity),
        "porous_kappa": Param("logarithmic bulk modulus kappa of porous elasticity (dimensionless)",
                              default=0.0, check=_check_nonneg),
        "porous_tensile_limit_pa": Param("elastic tensile limit p_t^el of porous elasticity (Pa)",
                                         default=0.0, check=_check_nonneg),
        "porous_void_ratio": Param("initial void ratio e0 of porous elasticity, or 'from_density' "
                                   "(e0 = 917/rho0 - 1)", default="from_density", check=_check_void_ratio),
        "porous_shear_modulus": Param("constant shear modulus G of porous elasticity (Pa); 0: "
                                      "G = 3(1-2nu)/(2(1+nu)) K_t from nu (default)", default=0.0,
                                      check=_check_nonneg),
        "cohesion_scale": Param("factor on the cohesion d (age hardening, docs/effects.md); 1: d as given",
                                default=1.0, check=_check_scale),
        "hardening_scale": Param("factor on the pb column of the hardening table (age hardening); 1: the "
                                 "table as given", default=1.0, check=_check_scale),
        "viscous_relaxation_s": Param("Duvaut-Lions relaxation time eta (s) of the viscoplastic overstress; "
                                      "0: rate-independent (default)", default=0.0, check=_check_eta),
    },
    pack=_pack,
    moduli=_moduli,
    history=HISTORY,
    init_history=_init_history,
    presets={"thesis_fresh_snow": _thesis,  # thesis Tables 3.6 and 3.7
             "thesis_fresh_snow_porous": _thesis_porous},
    check=_cross_check,
    history_from_stress=initial_history_from_stress,
    description="modified Drucker-Prager/cap (Abaqus form), Hencky finite strain, snow",
)
