"""drucker_prager_cap: the return mapping in the p-q plane, one bracketed scalar equation for log-strain
(Hencky) and for porous elasticity (materials/dp_cap.py describes the law and the return)."""
from numba import njit

from .dp_cap_layout import P_A, P_C, P_D, P_E0, P_MAXIT, P_N, P_NEXP, P_NU, P_PT, P_R, P_TAB, P_TANB
from .dp_cap_porous import _por_ev, _por_g, _por_kt, _por_p, _solve_por
from .dp_cap_surface import _active_surface, _graph, _pb


@njit(cache=True)
def _solve_lin(props, c0, kk, evp0, acoef):
    """Root x of g(x) = c0 - kk x - acoef pb(evp0 + x) (strictly decreasing, piecewise linear): exact."""
    pb0, _ = _pb(props, evp0)
    g0 = c0 - acoef * pb0
    if g0 == 0.0:
        return 0.0
    n = int(props[P_N])
    o = P_TAB
    xp = 0.0
    gp = g0
    if g0 > 0.0:
        for j in range(n):
            ej = props[o + j]
            if ej <= evp0:
                continue
            xj = ej - evp0
            gj = c0 - kk * xj - acoef * props[o + n + j]
            if gj <= 0.0:
                return xp + gp * (xj - xp) / (gp - gj)
            xp = xj
            gp = gj
        return xp + gp / kk
    for jj in range(n):
        j = n - 1 - jj
        ej = props[o + j]
        if ej >= evp0:
            continue
        xj = ej - evp0
        gj = c0 - kk * xj - acoef * props[o + n + j]
        if gj >= 0.0:
            return xp + gp * (xj - xp) / (gp - gj)
        xp = xj
        gp = gj
    return xp + gp / kk


@njit(cache=True)
def _resid(props, porous, x, a_tr, b_tr, evp0, kk, gg):
    """Flow-rule residual h(x) = x g_q - de_s g_p on the surface point reached with d eps_vol_pl = x.

    Log-strain elasticity: (a_tr, b_tr) = (p_tr, q_tr), p = p_tr - K x, d eps_s = (q_tr - q)/(3 G).
    Porous: (a_tr, b_tr) = (ev_tr, es_tr), p = p(ev_tr + x), d eps_s = es_tr - q/(3 G(p)).
    Returns (h, dh/dx, p, q, pb, de_s, u, ds, ok_derivative, G)."""
    d, tb, R, c = props[P_D], props[P_TANB], props[P_R], props[P_C]
    a = props[P_A]
    pb, hh = _pb(props, evp0 + x)
    pa = a * (pb - R * d)
    dpa = a * hh
    ds = d + pa * tb
    dds = tb * dpa
    if porous:
        ev = a_tr + x
        p = _por_p(props, ev)
        kt = _por_kt(props, p, ev)
        gg = _por_g(props, p, ev)
    else:
        p = a_tr - kk * x
        kt = kk
    u = p - pa
    du = -kt - dpa
    q, dq, mp, dmp, okd = _graph(props, p, u, du, ds, dds, pb, kt)
    ic2 = 1.0 / (c * c)
    mq = q * ic2
    dmq = dq * ic2
    if not porous:
        des = (b_tr - q) / (3.0 * gg)
        ddes = -dq / (3.0 * gg)
    elif gg > 0.0:
        des = b_tr - q / (3.0 * gg)
        ddes = -dq / (3.0 * gg)  # dG/dx left out: Newton is safeguarded
    else:
        des = 0.0
        ddes = 0.0
    h = x * mq - des * mp
    dh = mq + x * dmq - ddes * mp - des * dmp
    return h, dh, p, q, pb, des, u, ds, okd, gg


@njit(cache=True)
def _return(props, porous, a_tr, b_tr, evp0, kk, gg):
    """Backward-Euler return of a trial that lies outside the surface; (a_tr, b_tr) as in ``_resid``.

    Returns (p, q, eps_vol_pl, pb, d_eps_shear, active_surface, status, x, G at the end) with status 0
    converged, 1 not converged in props[P_MAXIT] iterations (the state is still on the surface)."""
    d, tb, R = props[P_D], props[P_TANB], props[P_R]
    a = props[P_A]
    pb0, _ = _pb(props, evp0)
    pa0 = a * (pb0 - R * d)
    p_tr = _por_p(props, a_tr) if porous else a_tr
    u0 = p_tr - pa0
    # bracket [lo, hi] with h(lo) <= 0 <= h(hi); the ends solve p - pa = 0 (and p = pb, p = p_apex)
    cu = p_tr + a * R * d
    if u0 > 0.0:  # cap side: compaction, 0 <= x <= x(p = pa)
        hi = _solve_por(props, a_tr, evp0, a, -a * R * d) if porous else _solve_lin(props, cu, kk, evp0, a)
        lo = 0.0
        if p_tr > pb0:  # p = pb (q = 0)
            lo = _solve_por(props, a_tr, evp0, 1.0, 0.0) if porous else _solve_lin(props, p_tr, kk, evp0, 1.0)
            if lo > hi:
                lo = hi
    elif u0 < 0.0:  # shear side: dilation, x(p = pa) <= x <= 0
        lo = _solve_por(props, a_tr, evp0, a, -a * R * d) if porous else _solve_lin(props, cu, kk, evp0, a)
        hi = 0.0
        if tb > 0.0 and (not porous or -d / tb > -props[P_PT]):
            xap = _por_ev(props, -d / tb) - a_tr if porous else (p_tr + d / tb) / kk  # x where p = p_apex
            if xap < hi:
                hi = xap
                if hi < lo:
                    hi = lo
    else:
        lo = 0.0
        hi = 0.0
    maxit = int(props[P_MAXIT])
    status = 1
    # h(lo) <= 0 <= h(hi) holds by construction (see the sign argument in the docstring), so only
    # points inside the bracket are evaluated, starting from the trial end. x cannot be resolved below
    # the rounding of the elastic strains themselves (xtol).
    x = lo if u0 >= 0.0 else hi
    xtol = 1e-15 * (abs(a_tr) + b_tr) if porous else 1e-15 * (abs(p_tr) / kk + b_tr / (3.0 * gg))
    hscale = -1.0
    habs_prev = 1e300
    xe = x
    h, dh, p, q, pb, des, u, ds, okd, gg = _resid(props, porous, x, a_tr, b_tr, evp0, kk, gg)
    # at the corner end xc of the bracket (p = pa) h = xc q/c^2 with q = c ds: no evaluation needed
    xc = hi if u0 >= 0.0 else lo
    pbc, _ = _pb(props, evp0 + xc)
    hc = xc * (d + a * (pbc - R * d) * tb) / props[P_C]
    for it in range(maxit):
        if it > 0:
            h, dh, p, q, pb, des, u, ds, okd, gg = _resid(props, porous, x, a_tr, b_tr, evp0, kk, gg)
        xe = x  # the point p, q, pb, ... belong to
        habs = abs(h)
        if hscale < 0.0:
            hscale = habs
        if habs <= 1e-13 * hscale:  # includes h = 0 (e.g. hydrostatic: q_tr = 0 at the cap end)
            status = 0
            break
        if h < 0.0:
            lo = x
        else:
            hi = x
        if hi - lo <= xtol + 4e-16 * abs(x):
            status = 0
            break
        xn = 0.5 * (lo + hi)
        if it == 0 and hc != h:  # regula falsi between the trial end and the corner end
            xt = x - h * (xc - x) / (hc - h)
            if lo < xt < hi:
                xn = xt
        elif okd and dh > 0.0 and habs <= 0.5 * habs_prev:
            step = h / dh
            if abs(step) <= xtol + 4e-16 * abs(x):
                status = 0
                break
            xt = x - step
            if lo < xt < hi:
                xn = xt
        habs_prev = habs
        x = xn
    x = xe
    q_tr = 3.0 * gg * b_tr if porous else b_tr  # the trial q at the end's G
    if status == 0 and u > 0.7 * R * ds and gg > 0.0:
        # near the cap end q = Y(p) is ill-conditioned (vertical tangent): take q from the flow rule
        # at the converged x instead, q (x/c^2 + u/(3 G R^2)) = q_tr u/(3 G R^2); 0 <= q <= q_tr
        aa = u / (3.0 * gg * R * R)
        cc = props[P_C]
        q = q_tr * aa / (x / (cc * cc) + aa)
        des = b_tr - q / (3.0 * gg) if porous else (q_tr - q) / (3.0 * gg)
    if des < 0.0:
        des = 0.0
    if q > q_tr:  # rounding only: the root has 0 <= q <= q_tr
        q = q_tr
        des = 0.0
    return p, q, evp0 + x, pb, des, _active_surface(props, u, ds), status, x, gg


@njit(cache=True)
def _moduli_k_g(props, J):
    e = props[P_E0]
    if props[P_NEXP] != 0.0:
        e = e * J ** (-props[P_NEXP])
    nu = props[P_NU]
    return e / (3.0 * (1.0 - 2.0 * nu)), e / (2.0 * (1.0 + nu))

