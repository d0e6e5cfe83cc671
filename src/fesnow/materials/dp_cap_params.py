"""drucker_prager_cap, the Python side: parameter checks, packing, presets (thesis Tables 3.6-3.7) and
the initial history of a prestressed point (materials/dp_cap.py describes the law)."""
from __future__ import annotations

import math

import numpy as np

from .base import MaterialError, number, poisson, positive
from .dp_cap_layout import (ELASTICITY, HISTORY, H_BE, H_EVP, H_PB, H_RHO, P_A, P_ALPHA, P_C, P_COSB, P_D,
                            P_EL, P_EPS0, P_N, P_PC, P_PT, P_R, P_RHO0, P_SINB, P_TAB, P_TANB, RHO_ICE)
from .dp_cap_porous import _por_ev, _por_g
from .dp_cap_return import _moduli_k_g
from .dp_cap_surface import _inside, _pb

THESIS_HARDENING = (  # thesis Table 3.7: pb (Pa), eps_vol_pl (log strain)
    (113.76, 0.0), (0.05e6, 0.593), (0.1e6, 0.669), (0.2e6, 0.806), (0.5e6, 0.944), (1.0e6, 1.083),
    (2.0e6, 1.299), (2.8e6, 1.455), (3.25e6, 1.475), (6.0e6, 1.50), (6.0e7, 1.514))


def _as_table(v) -> np.ndarray | None:
    try:
        a = np.asarray(v, dtype=np.float64)
    except (TypeError, ValueError):
        return None
    if a.ndim != 2 or a.shape[1] != 2 or a.shape[0] < 1:
        return None
    return a


def _check_table(v) -> str | None:
    a = _as_table(v)
    if a is None or isinstance(v, (str, bytes)):
        return "must be a table of [pb (Pa), eps_vol_pl] rows, at least one row"
    if not np.all(np.isfinite(a)):
        return "all entries must be finite numbers"
    pb, e = a[:, 0], a[:, 1]
    n = len(a)
    for i in range(n):
        if pb[i] <= 0.0:
            return f"row {i + 1} of {n}: pb = {pb[i]!r} Pa must be > 0"
    for i in range(1, n):
        if e[i] <= e[i - 1]:
            return (f"row {i + 1} of {n}: eps_vol_pl = {e[i]!r} must be greater than the previous row's "
                    f"{e[i - 1]!r} (table not monotone)")
        if pb[i] <= pb[i - 1]:
            return (f"row {i + 1} of {n}: pb = {pb[i]!r} Pa must be greater than the previous row's "
                    f"{pb[i - 1]!r} (table not monotone: pb must increase strictly with eps_vol_pl)")
    return None


def _check_beta(v) -> str | None:
    ok = isinstance(v, (int, float)) and not isinstance(v, bool) and np.isfinite(v) and 0.0 <= v < 90.0
    return None if ok else "friction angle beta must be a number of degrees in [0, 90)"


def _check_alpha(v) -> str | None:
    ok = isinstance(v, (int, float)) and not isinstance(v, bool) and np.isfinite(v) and 0.0 <= v < 1.0
    return None if ok else "transition radius alpha must lie in [0, 1) (Abaqus: small compared to 1)"


def _check_K(v) -> str | None:
    ok = isinstance(v, (int, float)) and not isinstance(v, bool) and v == 1.0
    return None if ok else ("only K = 1 (t = q, no third-invariant dependence) is implemented, as in "
                            "Abaqus/Explicit and the thesis")


def _check_nexp(v) -> str | None:
    ok = isinstance(v, (int, float)) and not isinstance(v, bool) and np.isfinite(v) and 0.0 <= v <= 20.0
    return None if ok else "density exponent of E must be a number in [0, 20]"


def _check_maxit(v) -> str | None:
    ok = (isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) and v == int(v)
          and 1 <= v <= 1000)
    return None if ok else "must be an integer in [1, 1000]"


def _check_cutoff(v) -> str | None:
    ok = isinstance(v, (int, float)) and not isinstance(v, bool) and not math.isnan(v) and v >= 0.0
    return None if ok else ("mean tension limit must be a number of Pa >= 0 (0: no mean tension; inf: no "
                            "cutoff, the shear apex p = -d/tan(beta) bounds tension)")


def _check_elasticity(v) -> str | None:
    return None if v in ELASTICITY else f"must be one of {list(ELASTICITY)}"


def _check_nonneg(v) -> str | None:
    ok = isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) and v >= 0.0
    return None if ok else "must be a finite number >= 0"


def _check_void_ratio(v) -> str | None:
    if v == "from_density":
        return None
    ok = isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) and v > 0.0
    return None if ok else "initial void ratio must be a number > 0 or \"from_density\" (e0 = 917/rho0 - 1)"


def _void_ratio(p: dict) -> float:
    v = p["porous_void_ratio"]
    return RHO_ICE / float(p["density"]) - 1.0 if v == "from_density" else float(v)


def _check_scale(v) -> str | None:
    ok = isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) and 0.0 < v <= 100.0
    return None if ok else "scale factor must be a number in (0, 100] (1: the table's values)"


def _check_eta(v) -> str | None:
    ok = isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) and v >= 0.0
    return None if ok else "relaxation time must be a finite number of seconds >= 0 (0: rate-independent)"


def _check_d(v) -> str | None:
    return None if (number(v) is None and v >= 0) else "cohesion must be a number >= 0"


def _cross_check(p: dict) -> str | None:
    """Checks that involve several keys of a resolved set (the message names the key and value)."""
    tab = _as_table(p["hardening"])
    cb = math.cos(math.radians(float(p["beta"])))
    e0, al, d = float(p["eps_vol_pl0"]), float(p["alpha"]), float(p["d"])
    if not tab[0, 1] <= e0 <= tab[-1, 1]:
        return (f"eps_vol_pl0 = {e0!r}: the initial cap position must lie inside the hardening table's "
                f"eps_vol_pl range [{tab[0, 1]!r}, {tab[-1, 1]!r}]")
    if al >= cb:
        return f"alpha = {al!r}: must be < cos(beta) = {cb:.4g} (transition radius too large)"
    if d + tab[0, 0] * math.tan(math.radians(float(p["beta"]))) <= 0.0:
        return f"d = {d!r}: with beta = 0 the cohesion d must be > 0 (the surface has no size)"
    if p["elasticity"] == "porous":
        if not float(p["porous_kappa"]) > 0.0:
            return (f"porous_kappa = {p['porous_kappa']!r}: elasticity = 'porous' needs the logarithmic "
                    "bulk modulus kappa > 0 (thesis Table 3.6: 0.005)")
        if not float(p["porous_tensile_limit_pa"]) > 0.0:
            return (f"porous_tensile_limit_pa = {p['porous_tensile_limit_pa']!r}: elasticity = 'porous' "
                    "needs the elastic tensile limit p_t^el > 0 Pa (thesis Table 3.6: 11.376)")
        e0 = _void_ratio(p)
        if not e0 > 0.0:
            return (f"porous_void_ratio = {p['porous_void_ratio']!r}: the initial void ratio e0 = {e0:.4g} "
                    f"must be > 0 (density {p['density']!r} kg/m^3 is not below ice, {RHO_ICE} kg/m^3)")
    return None


def _pack(p: dict) -> np.ndarray:
    """props of a parameter set; repeats the checks so that an unresolved dict cannot slip through."""
    msg = _check_table(p["hardening"])
    if msg:
        raise MaterialError(f"hardening = {p['hardening']!r}: {msg}")
    for key, chk in (("E", positive), ("nu", poisson), ("density", positive), ("R", positive),
                     ("d", _check_d), ("beta", _check_beta), ("alpha", _check_alpha), ("K", _check_K),
                     ("eps_vol_pl0", number), ("E_density_exponent", _check_nexp),
                     ("return_max_iterations", _check_maxit), ("tension_cutoff_pa", _check_cutoff),
                     ("elasticity", _check_elasticity), ("porous_kappa", _check_nonneg),
                     ("porous_tensile_limit_pa", _check_nonneg), ("porous_void_ratio", _check_void_ratio),
                     ("porous_shear_modulus", _check_nonneg), ("cohesion_scale", _check_scale),
                     ("hardening_scale", _check_scale), ("viscous_relaxation_s", _check_eta)):
        m = chk(p[key])
        if m:
            raise MaterialError(f"{key} = {p[key]!r}: {m}")
    msg = _cross_check(p)
    if msg:
        raise MaterialError(msg)
    tab = _as_table(p["hardening"]).copy()
    tab[:, 0] *= float(p["hardening_scale"])  # pb column; a factor of exactly 1 changes no bit
    beta = math.radians(float(p["beta"]))
    tb, sb, cb = math.tan(beta), math.sin(beta), math.cos(beta)
    d, R, al = float(p["d"]) * float(p["cohesion_scale"]), float(p["R"]), float(p["alpha"])
    e0 = float(p["eps_vol_pl0"])
    n = len(tab)
    head = [float(p["density"]), float(p["E"]), float(p["nu"]), float(p["E_density_exponent"]), d, tb, R,
            al, 1.0 + al - al / cb, sb, cb, 1.0 / (1.0 + R * tb), float(p["return_max_iterations"]), e0,
            float(n)]
    nu = float(p["nu"])
    por = p["elasticity"] == "porous"
    kap = float(p["porous_kappa"])
    head += [-float(p["tension_cutoff_pa"]), 1.0 if por else 0.0, kap, float(p["porous_tensile_limit_pa"]),
             (1.0 + _void_ratio(p)) / kap if por else 0.0, float(p["porous_shear_modulus"]),
             3.0 * (1.0 - 2.0 * nu) / (2.0 * (1.0 + nu)), float(p["viscous_relaxation_s"])]
    assert len(head) == P_TAB
    return np.concatenate([np.array(head), tab[:, 1], tab[:, 0]])


def _moduli(p: dict) -> tuple[float, float]:
    E, nu = float(p["E"]), float(p["nu"])
    return E / (3 * (1 - 2 * nu)), E / (2 * (1 + nu))


def pb_of(props: np.ndarray, eps_vol_pl: float) -> float:
    """Hydrostatic cap yield pb (Pa) at eps_vol_pl from the packed table."""
    return float(_pb(props, float(eps_vol_pl))[0])


def surface_q(props: np.ndarray, p: float, eps_vol_pl: float) -> float:
    """The yield surface as a graph: the largest admissible q at pressure p (NaN outside [p_apex, pb])."""
    d, tb, R, al, c = props[P_D], props[P_TANB], props[P_R], props[P_ALPHA], props[P_C]
    pb = pb_of(props, eps_vol_pl)
    pa = props[P_A] * (pb - R * d)
    ds = d + pa * tb
    u = p - pa
    if p < props[P_PC]:
        return math.nan  # beyond the tension cutoff
    if u >= 0.0:
        return float((c / R) * math.sqrt(max(R * R * ds * ds - u * u, 0.0))) if u <= R * ds else math.nan
    if al > 0.0 and u >= -al * ds * props[P_SINB]:
        return float((1.0 - al / props[P_COSB]) * ds + math.sqrt(max((al * ds) ** 2 - u * u, 0.0)))
    q = d + p * tb
    return float(q) if (q >= 0.0 and p >= props[P_PC]) else math.nan


def _init_history(props: np.ndarray) -> np.ndarray:
    h = np.zeros(len(HISTORY))
    h[H_EVP] = props[P_EPS0]
    h[H_PB] = pb_of(props, props[P_EPS0])
    h[H_RHO] = props[P_RHO0]
    h[H_BE:H_BE + 3] = 1.0
    return h


def initial_history_from_stress(props: np.ndarray, sigma_voigt, adjust_cap: bool = True) -> np.ndarray:
    """History for a point that carries the Cauchy stress ``sigma_voigt`` (11, 22, 33, 12, 23, 13;
    tension positive) in its reference configuration (F = I, density rho0), e.g. a geostatic state.

    b_e is built from the elastic log strain eps = C^-1 : sigma (moduli at J = 1). A stress outside the
    initial yield surface cannot be carried elastically: with ``adjust_cap`` (default) the cap is moved
    out (eps_vol_pl raised, normally consolidated snow) to the smallest position that holds the stress;
    otherwise, or when the stress lies beyond the shear surface (which does not harden), ValueError."""
    props = np.asarray(props, dtype=np.float64)
    s = np.asarray(sigma_voigt, dtype=np.float64).reshape(6)
    if not np.all(np.isfinite(s)):
        raise ValueError(f"initial stress {s.tolist()} is not finite")
    S = np.array([[s[0], s[3], s[5]], [s[3], s[1], s[4]], [s[5], s[4], s[2]]])
    lam, V = np.linalg.eigh(S)
    kk, gg = _moduli_k_g(props, 1.0)
    p = -lam.mean()
    dev = lam + p
    q = float(math.sqrt(1.5 * float(dev @ dev)))
    if p < props[P_PC]:
        raise ValueError(f"initial stress {s.tolist()} (p = {p:.6g} Pa) lies beyond the tension cutoff "
                         f"p >= {props[P_PC]:.6g} Pa (tension_cutoff_pa)")
    if props[P_EL] != 0.0:  # porous: invert p(ev) and S = 2 G(p) e
        if not p > -props[P_PT]:
            raise ValueError(f"initial stress {s.tolist()}: p = {p:.6g} Pa is below the porous elastic "
                             f"tensile limit -{props[P_PT]:.6g} Pa")
        ev = float(_por_ev(props, p))
        gg = float(_por_g(props, p, ev))
        eps = dev / (2.0 * gg) + ev / 3.0
    else:
        eps = dev / (2.0 * gg) - p / (3.0 * kk)
    h = _init_history(props)
    be = (V * np.exp(2.0 * eps)) @ V.T
    h[H_BE:H_BE + 6] = [be[0, 0], be[1, 1], be[2, 2], be[0, 1], be[1, 2], be[0, 2]]
    e0 = float(props[P_EPS0])
    if not _inside(props, p, q, e0):
        n = int(props[P_N])
        e_max = float(props[P_TAB + n - 1])
        where = f"initial stress {s.tolist()} (p = {p:.6g} Pa, q = {q:.6g} Pa)"
        if not adjust_cap:
            raise ValueError(f"{where} lies outside the initial yield surface")
        if not _inside(props, p, q, e_max):
            raise ValueError(f"{where} lies outside the yield surface even with the cap fully hardened "
                             "(beyond the shear failure surface, the apex or the last pb of the table)")
        lo, hi = e0, e_max
        for _ in range(200):
            mid = 0.5 * (lo + hi)
            if _inside(props, p, q, mid):
                hi = mid
            else:
                lo = mid
            if hi - lo <= 1e-15 * max(1.0, abs(hi)):
                break
        h[H_EVP] = hi
        h[H_PB] = pb_of(props, hi)
    return h


_thesis = {
    "density": 200.0, "E": 13.79e6, "nu": 0.3, "d": 30000.0, "beta": 22.53, "R": 0.022,
    "eps_vol_pl0": 0.001, "alpha": 0.0, "K": 1.0, "hardening": [list(r) for r in THESIS_HARDENING],
    # Table 3.6's "Elastic" column also lists kappa = 0.005 and Pt = 11.376 Pa: the data line of Abaqus
    # *POROUS ELASTIC (kappa, nu, p_t^el); kept here, used only with elasticity = "porous"
    "porous_kappa": 0.005, "porous_tensile_limit_pa": 11.376,
}
_thesis_porous = {**_thesis, "elasticity": "porous"}
