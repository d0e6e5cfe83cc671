"""drucker_prager_cap: Abaqus logarithmic porous elasticity, p(ev), its tangent and the brackets of the
return with it (materials/dp_cap.py describes the law)."""
import math

from numba import njit

from .dp_cap_layout import P_AE, P_GAM, P_GP, P_PT, _POR_ARG_MAX
from .dp_cap_surface import _pb


# ---- porous elasticity (Abaqus "Elastic behavior of porous materials", logarithmic form) -----------
# kappa/(1 + e0) ln((p0 + pt)/(p + pt)) = J^el - 1 with p0 = 0 (b_e = I is stress free), so with
# ev = ln J^el (elastic volumetric log strain, tension +) and A = (1 + e0)/kappa:
#   p(ev) = -pt + pt exp(A (1 - e^ev)),   K_t = -dp/dev = A (p + pt) e^ev,
#   G = 3 (1 - 2 nu)/(2 (1 + nu)) K_t (Abaqus SHEAR=POISSON, used here in total form S = 2 G(p) e^el)
#   or a constant G (SHEAR=G).
@njit(cache=True)
def _por_p(props, ev):
    arg = -props[P_AE] * math.expm1(ev)
    if arg > _POR_ARG_MAX:
        arg = _POR_ARG_MAX
    pt = props[P_PT]
    return pt * math.expm1(arg)  # = -pt + pt exp(arg), exact at ev = 0


@njit(cache=True)
def _por_kt(props, p, ev):
    return props[P_AE] * (p + props[P_PT]) * math.exp(ev)


@njit(cache=True)
def _por_g(props, p, ev):
    if props[P_GP] > 0.0:
        return props[P_GP]
    return props[P_GAM] * _por_kt(props, p, ev)


@njit(cache=True)
def _por_ev(props, p):
    """Inverse of _por_p: ev = ln(1 - ln(1 + p/pt)/A) (p > -pt)."""
    return math.log1p(-math.log1p(p / props[P_PT]) / props[P_AE])


@njit(cache=True)
def _solve_por(props, ev_tr, evp0, acoef, bconst):
    """Root x of g(x) = p(ev_tr + x) - acoef pb(evp0 + x) - bconst (strictly decreasing): bracket
    expansion from x = 0, then bisection safeguarded Newton to rounding."""
    pb0, _ = _pb(props, evp0)
    g0 = _por_p(props, ev_tr) - acoef * pb0 - bconst
    if g0 == 0.0:
        return 0.0
    p0 = _por_p(props, ev_tr)
    k0 = _por_kt(props, p0, ev_tr)
    dx = abs(g0) / max(k0, 1e-300)
    if dx > 1.0:
        dx = 1.0
    if dx < 1e-14:
        dx = 1e-14
    sg = 1.0 if g0 > 0.0 else -1.0
    lo = 0.0
    hi = sg * dx
    for _ in range(200):
        pbh, _ = _pb(props, evp0 + hi)
        gh = _por_p(props, ev_tr + hi) - acoef * pbh - bconst
        if gh * g0 <= 0.0:
            break
        lo = hi
        hi = hi * 2.0
    a = min(lo, hi)
    b = max(lo, hi)
    x = 0.5 * (a + b)
    for _ in range(200):
        pbx, sx = _pb(props, evp0 + x)
        px = _por_p(props, ev_tr + x)
        gx = px - acoef * pbx - bconst
        if gx == 0.0:
            return x
        if gx > 0.0:
            a = x
        else:
            b = x
        if b - a <= 4e-16 * max(abs(a), abs(b)) + 1e-300:
            break
        dg = -_por_kt(props, px, ev_tr + x) - acoef * sx
        xn = 0.5 * (a + b)
        if dg < 0.0:
            xt = x - gx / dg
            if a < xt < b:
                xn = xt
        x = xn
    return x
