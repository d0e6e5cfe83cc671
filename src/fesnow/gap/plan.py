"""The runs of a diagnosis (docs/gap.md): which points the model runs at, and the signature columns built
from their results. Pure apart from :func:`applicable_effects` (which validates cases)."""
from __future__ import annotations

import copy

import numpy as np

from fesnow.errors import CaseError

#: the largest x-axis shift the measurement candidate fits, as a fraction of the measured x range
SHIFT_SPAN = 0.4
#: channels of the tread-block model whose measured values scale with the friction force (gain/offset)
FORCE_CHANNELS = ("mu_apparent", "Fx_N", "drive_Fx_N", "Fx_Fz", "DP_Fz", "RR_Fz", "My_Nm")


def applicable_effects(raw: dict, case_path, which: str | list[str]) -> tuple[dict, dict]:
    """({name: reference strength} of the registry effects that this model accepts, {name: why not}).
    An effect applies when the case validates with it switched on (its real solver switch)."""
    from fesnow.case.load import validate_case
    from fesnow.effects.registry import effects
    reg = effects()
    names = list(reg) if which == "all" else list(which)
    for n in names:
        if n not in reg:
            raise CaseError(f"--effects: unknown effect {n!r}; known: {sorted(reg)} (fesnow effects list)")
    strengths = ((raw.get("gap") or {}).get("signature_strength") or {})
    ok, no = {}, {}
    for n in names:
        e = reg[n]
        s = float(strengths.get(n, e.strength.default))
        r = copy.deepcopy(raw)
        r.setdefault("effects", {})[n] = {e.strength.name: s}
        try:
            validate_case(r, case_path)
        except (CaseError, ValueError) as ex:
            no[n] = " ".join(str(ex).split())[:200]
            continue
        ok[n] = s
    return ok, no


def effect_key(raw: dict, name: str) -> str:
    from fesnow.effects.registry import effects
    return f"effects.{name}.{effects()[name].strength.name}"


def points(cond_keys: list[dict], raw: dict, spec, effects: dict) -> dict[str, list[dict]]:
    """label -> one point per condition group: ``base``, ``num:<name>``, ``recal:<name>``, ``effect:<name>``."""
    out = {"base": [dict(k) for k in cond_keys]}
    for name, keys in spec_numerics(raw).items():
        out[f"num:{name}"] = [{**k, **keys} for k in cond_keys]
    for name, p in active_recal(spec).items():  # central differences: the response and its curvature
        out[f"recal:{name}"] = [{**k, **param_keys(p, p["nominal"] + recal_step(p))} for k in cond_keys]
        out[f"recal-:{name}"] = [{**k, **param_keys(p, p["nominal"] - recal_step(p))} for k in cond_keys]
    for name, s in effects.items():
        out[f"effect:{name}"] = [{**k, effect_key(raw, name): s} for k in cond_keys]
    return out


def param_keys(p: dict, value: float) -> dict:
    """The case keys that set one calibration parameter to ``value``."""
    return {k: float(value) for k in p["keys"]}


def active_recal(spec) -> dict:
    """The calibration parameters with a range (lo < hi); lo = hi holds a parameter fixed."""
    return {k: p for k, p in spec.recalibrate.items() if p["hi"] > p["lo"]}


def spec_numerics(raw: dict) -> dict:
    return dict(((raw.get("gap") or {}).get("numerics") or {}))


def recal_step(p: dict) -> float:
    """The finite-difference step of a calibration parameter: a quarter of its stated range, at most
    the distance from the nominal value to the nearer end of the range that is not at the nominal."""
    h = 0.25 * (p["hi"] - p["lo"])
    room = [d for d in (p["hi"] - p["nominal"], p["nominal"] - p["lo"]) if d > 0]
    return min([h] + room)


def quadratic(m_minus, m0, m_plus, h):
    """First and second-order coefficients of m(p0 + dp) = m0 + a dp + b dp^2 through the three runs."""
    return (m_plus - m_minus) / (2.0 * h), (m_plus - 2.0 * m0 + m_minus) / (2.0 * h * h)


def shifted_model(curves: list[dict], channel, x, group, m0, x_name):
    """f(dx, gain, offset; rows): the measurement model's change of the model values: measured =
    (1 + gain [force channel]) m(x - dx) + offset [force channel], m(x - dx) the bin means of the model's
    own curves (one per condition group) at the shifted bins; returns (theta tail, rows) -> change."""
    ch = np.asarray(channel)
    x = np.asarray(x, float)
    g = np.asarray(group)
    xn = np.asarray(x_name)
    force = np.isin(ch, FORCE_CHANNELS).astype(float)
    from .model import curve_at

    span = float(np.ptp(x)) if len(x) > 1 else 1.0
    grid = np.linspace(-SHIFT_SPAN * span, SHIFT_SPAN * span, 61)
    table = np.empty((len(grid), len(x)))  # bin means at every shift of the grid: smooth (linear) in dx
    for k in np.unique(g):
        for c in np.unique(ch):
            sel = (g == k) & (ch == c)
            if not sel.any():
                continue
            cx, cy = curves[int(k)][c]
            for i, d in enumerate(grid):
                v = curve_at(cx, cy, x[sel] - d, xn[sel][0])
                table[i, sel] = np.where(np.isfinite(v), v, m0[sel])

    def shifted(dx: float, rows: np.ndarray) -> np.ndarray:
        j = np.clip(np.searchsorted(grid, dx) - 1, 0, len(grid) - 2)
        t = (dx - grid[j]) / (grid[j + 1] - grid[j])
        return (1.0 - t) * table[j, rows] + t * table[j + 1, rows]

    def f(tail, rows):
        dx, gain, off = tail
        s = shifted(dx, rows)
        return (s - m0[rows]) + gain * force[rows] * s + off * force[rows]
    return f


def discrepancy_columns(channel, region) -> tuple[np.ndarray, list[str]]:
    """One indicator column per channel x region cell (shared by the conditions): ``unexplained``."""
    keys = [f"{c}|{r}" for c, r in zip(channel, region)]
    cells = list(dict.fromkeys(keys))
    J = np.array([[1.0 if k == c else 0.0 for c in cells] for k in keys])
    return J, [f"delta[{c}]" for c in cells]
