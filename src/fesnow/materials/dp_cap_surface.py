"""drucker_prager_cap: the yield surface as a graph q = Y(p) in the p-q plane, the hardening pb and the
classification of a returned state (materials/dp_cap.py describes the law)."""
import math

from numba import njit

from .dp_cap_layout import (CAP, CORNER, P_A, P_ALPHA, P_C, P_COSB, P_D, P_N, P_R, P_SINB, P_TAB, P_TANB, SHEAR,
                            _CORNER_TOL, _YIELD_TOL)


@njit(cache=True)
def _pb(props, e):
    """Hydrostatic cap yield pb(eps_vol_pl) and its slope (piecewise linear, constant outside)."""
    n = int(props[P_N])
    o = P_TAB
    if n == 1 or e <= props[o]:
        return props[o + n], 0.0
    if e >= props[o + n - 1]:
        return props[o + 2 * n - 1], 0.0
    lo = 0
    hi = n - 1
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if props[o + mid] <= e:
            lo = mid
        else:
            hi = mid
    e0 = props[o + lo]
    p0 = props[o + n + lo]
    s = (props[o + n + hi] - p0) / (props[o + hi] - e0)
    return p0 + s * (e - e0), s


@njit(cache=True)
def _inside(props, p, q, evp):
    """True when (p, q) lies on or inside the yield surface at eps_vol_pl = evp (relative tol)."""
    d, tb, R, al, c = props[P_D], props[P_TANB], props[P_R], props[P_ALPHA], props[P_C]
    pb, _ = _pb(props, evp)
    pa = props[P_A] * (pb - R * d)
    ds = d + pa * tb
    u = p - pa
    tol = 1.0 + _YIELD_TOL
    if u >= 0.0:  # cap: (u/R)^2 + (q/c)^2 <= ds^2
        a = u / R
        b = q / c
        return a * a + b * b <= ds * ds * tol * tol
    if al > 0.0 and u >= -al * ds * props[P_SINB]:  # transition
        b = q - (1.0 - al / props[P_COSB]) * ds
        return u * u + b * b <= (al * ds * tol) ** 2 or b <= 0.0
    return q <= d + p * tb + _YIELD_TOL * ds  # shear (false beyond the apex)


@njit(cache=True)
def _surface_q(props, p, evp):
    """Largest admissible q of the shear/transition/cap graph at pressure p (0 outside [p_apex, pb])."""
    d, tb, R, al, c = props[P_D], props[P_TANB], props[P_R], props[P_ALPHA], props[P_C]
    pb, _ = _pb(props, evp)
    pa = props[P_A] * (pb - R * d)
    ds = d + pa * tb
    u = p - pa
    if u >= 0.0:
        ww = R * R * ds * ds - u * u
        return (c / R) * math.sqrt(ww) if ww > 0.0 else 0.0
    if al > 0.0 and u >= -al * ds * props[P_SINB]:
        ww = (al * ds) ** 2 - u * u
        return (1.0 - al / props[P_COSB]) * ds + (math.sqrt(ww) if ww > 0.0 else 0.0)
    q = d + p * tb
    return q if q > 0.0 else 0.0


@njit(cache=True, inline="always")
def _root(ww, hdw):
    """sqrt(ww) and its rate hdw / sqrt(ww) (hdw = d(ww)/2); (0, 0, False) where ww <= 0."""
    if ww > 0.0:
        sq = math.sqrt(ww)
        return sq, hdw / sq, True
    return 0.0, 0.0, False


@njit(cache=True)
def _graph(props, p, u, du, ds, dds, pb, kt):
    """Surface point q = Y(p) reached at u = p - pa, its slope along the return (du, dds: d/dx of u and
    ds, kt = -dp/dx) and the flow direction (g_p, dg_p/dx) up to the common factor (docstring of dp_cap).

    Returns (q, dq, g_p, dg_p, ok_derivative)."""
    d, tb, R, al, c = props[P_D], props[P_TANB], props[P_R], props[P_ALPHA], props[P_C]
    okd = True
    if u >= 0.0:  # cap, associated: g ~ ((p - pa)/R^2, q/c^2)
        w = R * ds
        wmu = pb - p  # = w - u (pa + R ds = pb), computed without cancellation near the cap end
        sq, dsq, okd = _root(wmu * (w + u), w * R * dds - u * du)
        q = (c / R) * sq
        dq = (c / R) * dsq
        return q, dq, u / (R * R), du / (R * R), okd
    if al > 0.0 and u >= -al * ds * props[P_SINB]:  # transition
        rad = al * ds
        k1 = 1.0 - al / props[P_COSB]
        sq, dsq, okd = _root(rad * rad - u * u, rad * al * dds - u * du)
        q = k1 * ds + sq
        dq = k1 * dds + dsq
    else:  # shear line
        q = d + p * tb
        dq = -kt * tb
    if q < 0.0:
        q = 0.0
    return q, dq, u * tb * tb, du * tb * tb, okd  # Gs: g ~ ((p - pa) tan^2(beta), q/c^2)


@njit(cache=True)
def _active_surface(props, u, ds):
    """Value of history 'active_surface' for a returned state at u = p - pa."""
    R, al = props[P_R], props[P_ALPHA]
    if u >= 0.0:
        if al == 0.0 and u <= _CORNER_TOL * R * ds:
            return CORNER
        return CAP
    if al > 0.0 and u >= -al * ds * props[P_SINB]:
        return CORNER
    if al == 0.0 and -u <= _CORNER_TOL * R * ds:
        return CORNER
    return SHEAR
