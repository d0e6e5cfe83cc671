"""Steady-slip points: the window mean of each channel with its standard error, and the studded against
non-studded comparison point by point (ratio and difference, with 95 % intervals).

Standard error of a window mean of n serially correlated samples (AR(1), lag-1 autocorrelation rho):
se = sd / sqrt(n / tau), tau = (1 + rho) / (1 - rho) the integrated autocorrelation time (the same
correction as the fits', :mod:`fesnow.report.fit`; e.g. Wilks, *Statistical Methods in the Atmospheric
Sciences*, 3rd ed., eq. 5.12). The interval is Student's t with n / tau - 1 degrees of freedom
(``scipy.stats.t``). A ratio's interval is Fieller's (Fieller 1954) for two independent means; it is
None (unbounded) where the denominator's interval holds zero. These intervals are the sampling noise of
the windows only; the mesh and time-step uncertainty is in docs/tire_on_snow.md ("Convergence study"),
and a window that drifts (``steady`` false) has a bias of the order of its trend that they do not hold.
"""
from __future__ import annotations

import math

import numpy as np
from scipy import stats

from fesnow.traction import window_trend

from .fit import _lag1

__all__ = ["CHANNELS", "window_stats", "mean_se", "point_pairs", "SLIP_MATCH", "STEADY_TREND"]

#: the channels compared point by point
CHANNELS = ("Fx_Fz", "DP_Fz", "RR_Fz")
#: two points are the same slip point where their mean slips differ by less than this
SLIP_MATCH = 0.02
#: a window whose straight-line fit changes a coefficient (H/Fz, DP/Fz, RR/Fz) by more than this over
#: the window is not steady: its mean depends on where the window lies
STEADY_TREND = 0.02
LEVEL = 0.95


def window_stats(t: dict[str, np.ndarray], stage: str, run: str) -> dict:
    """One steady point from its measuring-window samples ``t``: the mean slip and, per channel of
    :data:`CHANNELS`, ``{mean, se, n_eff, trend, steady}``. ``trend`` is the change of a straight-line
    fit over the window and ``steady`` is |trend| <= :data:`STEADY_TREND`; a drift also counts as noise
    in se (conservative: a drifting window's mean is uncertain, and its interval says so)."""
    out = {"run": run, "stage": stage, "slip": float(np.nanmean(t["slip"])), "n": int(len(t["slip"]))}
    time = np.asarray(t.get("time_s", np.arange(len(t["slip"]))), float)
    for c in CHANNELS:
        if c not in t:
            continue
        y = np.asarray(t[c], float)
        ok = np.isfinite(y)
        y, x = y[ok], time[ok]
        if y.size < 3:
            continue
        mean, se, n_eff = mean_se(y)
        trend = window_trend(x, y) or 0.0
        out[c] = {"mean": mean, "se": se, "n_eff": n_eff, "trend": trend, "steady": bool(abs(trend) <= STEADY_TREND)}
    return out


def mean_se(y: np.ndarray) -> tuple[float, float, float]:
    """(mean, standard error, effective sample size) of serially correlated samples (AR(1), module docstring)."""
    y = np.asarray(y, float)
    tau = (1.0 + (rho := _lag1(y))) / (1.0 - rho)
    n_eff = max(y.size / tau, 2.0)
    return float(y.mean()), float(y.std(ddof=1) / math.sqrt(n_eff)), float(n_eff)


def _tq(a: dict, b: dict) -> float:
    """Two-sided t quantile for the pair's smaller effective sample."""
    return float(stats.t.ppf(0.5 + LEVEL / 2, max(min(a["n_eff"], b["n_eff"]) - 1.0, 1.0)))


def _fieller(a: dict, b: dict, q: float) -> list[float] | None:
    """Interval of mean_a / mean_b (independent): the r with (m_a - r m_b)^2 <= q^2 (se_a^2 + r^2 se_b^2)."""
    ma, mb, sa, sb = a["mean"], b["mean"], a["se"], b["se"]
    A = mb * mb - q * q * sb * sb
    if A <= 0.0:
        return None  # the denominator's interval holds zero: unbounded
    B = -2.0 * ma * mb
    C = ma * ma - q * q * sa * sa
    disc = B * B - 4.0 * A * C
    if disc < 0.0:
        return None
    r = math.sqrt(disc)
    return [(-B - r) / (2.0 * A), (-B + r) / (2.0 * A)]


def point_pairs(studded: list[dict], non: list[dict]) -> list[dict]:
    """Per slip point both series have (mean slips within :data:`SLIP_MATCH`), per channel: the ratio
    studded / non-studded and the difference studded - non-studded, with 95 % intervals."""
    rows = []
    for a in studded:
        b = min(non, key=lambda p: abs(p["slip"] - a["slip"]), default=None)
        if b is None or abs(b["slip"] - a["slip"]) >= SLIP_MATCH:
            continue
        row = {"slip": a["slip"], "slip_non_studded": b["slip"], "studded": f"{a['run']}/{a['stage']}",
               "non_studded": f"{b['run']}/{b['stage']}"}
        for c in CHANNELS:
            if c not in a or c not in b:
                continue
            sa, sb = a[c], b[c]
            q = _tq(sa, sb)
            d = sa["mean"] - sb["mean"]
            hw = q * math.hypot(sa["se"], sb["se"])
            row[c] = {"studded": sa["mean"], "non_studded": sb["mean"], "steady": sa["steady"] and sb["steady"],
                      "trend_studded": sa["trend"], "trend_non_studded": sb["trend"],
                      "ratio": sa["mean"] / sb["mean"] if sb["mean"] != 0 else None,
                      "ratio_ci95": _fieller(sa, sb, q), "difference": d, "difference_ci95": [d - hw, d + hw]}
        rows.append(row)
    return sorted(rows, key=lambda r: r["slip"])
