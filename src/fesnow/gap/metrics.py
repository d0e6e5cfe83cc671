"""Validation metrics (pure): the area metric of a deterministic prediction against a measured
distribution (Oberkampf & Roy 2010, Verification and Validation in Scientific Computing, §12.8: the area
between the two cumulative distributions), the signed gap per region and its significance against the
combined numerical and measurement uncertainty (k = 2, ASME V&V 20-2009 validation uncertainty)."""
from __future__ import annotations

import numpy as np
from scipy import stats

K_SIGNIFICANT = 2.0  # coverage factor: |gap| > k u_val is significant


def area_metric(y, sigma, m):
    """Area between the CDF of N(y, sigma) and the step CDF of the prediction m: E|Y - m|."""
    y, s, m = (np.asarray(a, float) for a in (y, sigma, m))
    d = y - m
    s = np.maximum(s, 1e-300)
    z = d / s
    return s * np.sqrt(2.0 / np.pi) * np.exp(-0.5 * z * z) + d * (1.0 - 2.0 * stats.norm.cdf(-z))


def region_table(channel, region, group, labels, y, sigma, m, u_num, scale) -> list[dict]:
    """One row per channel x region x condition group: signed mean gap (measured - model), its
    uncertainty u_val = sqrt(u_meas^2 + u_num^2) (means of the region's points), the area metric (also
    relative to the channel scale), the standardized gap z = gap/u_val and ``significant`` (|z| > k)."""
    channel, region = np.asarray(channel), np.asarray(region)
    group = np.asarray(group)
    rows = []
    for ch in dict.fromkeys(channel):
        for rg in dict.fromkeys(region[channel == ch]):
            for g in dict.fromkeys(group[(channel == ch) & (region == rg)]):
                sel = (channel == ch) & (region == rg) & (group == g)
                n = int(sel.sum())
                gap = float(np.mean(y[sel] - m[sel]))
                u_meas = float(np.sqrt(np.sum(sigma[sel] ** 2)) / n)
                u_n = float(np.sqrt(np.mean(u_num[sel] ** 2)))
                u = float(np.hypot(u_meas, u_n))
                area = float(np.mean(area_metric(y[sel], sigma[sel], m[sel])))
                z = gap / u if u > 0 else np.inf * np.sign(gap)
                rows.append({"channel": str(ch), "region": str(rg), "condition": labels[int(g)], "points": n,
                             "gap": gap, "uncertainty": u, "u_measurement": u_meas, "u_numerical": u_n,
                             "area_metric": area, "area_relative": area / scale[str(ch)], "z": float(z),
                             "significant": bool(abs(z) > K_SIGNIFICANT)})
    return rows


def cell_rms(v, channel, region, group) -> np.ndarray:
    """Per point: the RMS of ``v`` over its channel x region x condition cell."""
    _, cell = np.unique(np.array([f"{c}|{r}|{g}" for c, r, g in zip(channel, region, group)]), return_inverse=True)
    v = np.asarray(v, float)
    ms = np.bincount(cell, weights=v * v) / np.bincount(cell)
    return np.sqrt(ms[cell])


def gap_size(y, m, channel, scale: dict, sel=None) -> float:
    """One number for a gap: RMS over the points of (measured - model) / channel scale."""
    y, m = np.asarray(y, float), np.asarray(m, float)
    sc = np.array([scale[c] for c in channel])
    r = (y - m) / sc
    if sel is not None:
        r = r[sel]
    return float(np.sqrt(np.mean(r * r))) if len(r) else float("nan")
