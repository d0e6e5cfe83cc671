"""The measured-data CSV format of `fesnow gap` (docs/gap.md, "Measured data"): read, check, write.

One row is one measured value: ``channel, x_name, x, value, sigma`` and the condition columns
(:data:`CONDITIONS`); further columns are extra conditions (a tire row's ``stage``), except the
descriptive :data:`META` columns. ``sigma`` is one standard deviation; rows
with a ``replicate`` column and otherwise equal keys are replicates, averaged here (their scatter gives
the sigma of the mean where ``sigma`` is empty). Every bad row is reported with its line number in one
:class:`GapDataError`; nothing is dropped silently.
"""
from __future__ import annotations

import csv
import io
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from fesnow.errors import CaseError, did_you_mean
from fesnow.io.atomic import atomic_write_text

#: channel -> the x axes it may be measured against (docs/gap.md)
CHANNELS = {
    # tire traction (traction.csv, docs/tire_on_snow.md)
    "Fx_Fz": ("slip",), "DP_Fz": ("slip",), "RR_Fz": ("slip",), "My_Nm": ("slip",),
    "sinkage_m": ("slip", "displacement_m", "slip_speed_mps", "contact_pressure_pa", "none"),
    "contact_area_m2": ("slip", "load_N", "displacement_m", "slip_speed_mps", "none"),
    "deflection_m": ("load_N", "none"),
    "rut_density_kgpm3": ("none", "slip", "contact_pressure_pa"),
    "Fx_ratio_studs": ("slip",),  # studded over non-studded Fx_Fz (data/thesis_stud_ratio.csv)
    # tread block (block.csv, docs/effects.md "Sub-model: tread block on snow")
    "Fx_N": ("displacement_m", "slip_speed_mps", "none"),
    "Fz_N": ("displacement_m", "slip_speed_mps", "none"),
    "mu_apparent": ("displacement_m", "slip_speed_mps", "none"),
    "drive_Fx_N": ("displacement_m", "slip_speed_mps", "none"),
}
BASE_COLUMNS = ("channel", "x_name", "x", "value", "sigma")
CONDITIONS = ("load_N", "inflation_pa", "speed_mps", "temperature_c", "snow_density_kgpm3", "snow_depth_m",
              "studs")
STUDS = ("none", "retracted", "extended")
REPLICATE = "replicate"
#: extra columns that describe a row without being a condition (an exported run's health)
META = ("energy_error",)


class GapDataError(CaseError):
    """Bad measured data: ``str(err)`` lists every bad row as ``FILE:LINE: column = value: why``."""


@dataclass
class Measured:
    """The checked measurements: one entry per (channel, x, condition), replicates averaged."""

    path: str
    channel: list[str]
    x_name: list[str]
    x: np.ndarray
    value: np.ndarray
    sigma: np.ndarray
    conditions: list[dict]  # per point: condition column -> value (float, or str for studs/extras)
    lines: list[list[int]]  # per point: the CSV lines it came from
    columns: list[str] = field(default_factory=list)
    extra_columns: list[str] = field(default_factory=list)

    def __len__(self) -> int:
        return len(self.value)

    def condition_groups(self) -> list[dict]:
        """The distinct conditions, in order of first appearance."""
        out = []
        for c in self.conditions:
            if c not in out:
                out.append(c)
        return out

    def group_index(self) -> np.ndarray:
        groups = self.condition_groups()
        return np.array([groups.index(c) for c in self.conditions], int)


def _num(s: str) -> float | None:
    try:
        v = float(s)
    except ValueError:
        return None
    return v if math.isfinite(v) else None


def _cond_value(col: str, s: str):
    if col == "studs":
        return s
    v = _num(s)
    return v if v is not None else s


def check_conditions(cond: dict, mapped: set[str], fixed: dict) -> str | None:
    """Why a row's conditions cannot be put to the model, or None: a standard condition column with a
    value is either mapped to case keys (``[gap.conditions]``) or equal to the model's fixed value
    (``[gap.fixed]``)."""
    for col in CONDITIONS:
        v = cond.get(col)
        if v is None or col in mapped:
            continue
        if col not in fixed:
            return (f"{col} = {v!r}: no model key maps this condition (the case's [gap.conditions] maps "
                    f"{sorted(mapped)}; [gap.fixed] holds {sorted(fixed)})")
        f = fixed[col]
        same = (v == f) if isinstance(v, str) or isinstance(f, str) else math.isclose(v, float(f), rel_tol=1e-9)
        if not same:
            return f"{col} = {v!r}: the model holds {col} = {f!r} ([gap.fixed]) and no key maps it"
    return None


def parse_measured(text: str, path: str = "<measured>", mapped: set[str] | None = None,
                   fixed: dict | None = None) -> Measured:
    """Parse and check the CSV text; raise :class:`GapDataError` listing every bad row. ``mapped`` and
    ``fixed``: the case's ``[gap]`` condition mapping (None: conditions not checked against a model)."""
    rows = list(csv.reader(io.StringIO(text)))
    errors: list[str] = []
    if not rows:
        raise GapDataError(f"{path}: empty file (expected a header {', '.join(BASE_COLUMNS)}, ...)")
    header = [h.strip() for h in rows[0]]
    missing = [c for c in BASE_COLUMNS if c not in header]
    if missing:
        raise GapDataError(f"{path}:1: header lacks the column(s) {missing}; the header is {header}")
    dup = sorted({h for h in header if header.count(h) > 1})
    if dup:
        raise GapDataError(f"{path}:1: column(s) {dup} appear more than once")
    col = {h: i for i, h in enumerate(header)}
    extra = [h for h in header if h not in BASE_COLUMNS and h not in CONDITIONS and h != REPLICATE and h not in META]
    cond_cols = [h for h in header if h in CONDITIONS] + extra
    acc: dict[tuple, dict] = {}
    order: list[tuple] = []
    for ln, r in enumerate(rows[1:], start=2):
        if not r or all(not c.strip() for c in r):
            continue  # blank line
        if len(r) != len(header):
            errors.append(f"{path}:{ln}: {len(r)} fields, the header has {len(header)}")
            continue
        get = {h: r[i].strip() for h, i in col.items()}
        ch, xn = get["channel"], get["x_name"]
        bad = []
        if ch not in CHANNELS:
            bad.append(f"channel = {ch!r}: unknown channel{did_you_mean(ch, CHANNELS)}; known: {sorted(CHANNELS)}")
        elif xn not in CHANNELS[ch] and xn != "none":  # a single value (x_name = none) of any channel
            bad.append(f"x_name = {xn!r}: channel {ch!r} is measured against {list(CHANNELS[ch])} or none")
        x = 0.0 if xn == "none" and get["x"] in ("", "none") else _num(get["x"])
        if x is None:
            bad.append(f"x = {get['x']!r}: not a finite number")
        v = _num(get["value"])
        if v is None:
            bad.append(f"value = {get['value']!r}: not a finite number")
        s = None
        if get["sigma"] != "":
            s = _num(get["sigma"])
            if s is None:
                bad.append(f"sigma = {get['sigma']!r}: not a finite number")
            elif s < 0:
                bad.append(f"sigma = {get['sigma']!r}: a standard deviation cannot be negative")
        cond = {}
        for c in cond_cols:
            raw = get[c]
            if raw == "":
                continue
            cv = _cond_value(c, raw)
            if c in CONDITIONS and c != "studs" and isinstance(cv, str):
                bad.append(f"{c} = {raw!r}: not a finite number")
            if c == "studs" and cv not in STUDS:
                bad.append(f"studs = {raw!r}: expected one of {list(STUDS)}")
            cond[c] = cv
        if mapped is not None and not bad:
            why = check_conditions(cond, mapped, fixed or {})
            if why:
                bad.append(why)
        if bad:
            errors.extend(f"{path}:{ln}: {b}" for b in bad)
            continue
        key = (ch, xn, x, tuple(sorted((k, str(w)) for k, w in cond.items())))
        if key not in acc:
            acc[key] = {"values": [], "sigmas": [], "lines": [], "cond": cond}
            order.append(key)
        a = acc[key]
        a["values"].append(v)
        a["sigmas"].append(s)
        a["lines"].append(ln)
    for key in order:
        a = acc[key]
        if len(a["values"]) == 1 and a["sigmas"][0] is None:
            errors.append(f"{path}:{a['lines'][0]}: sigma is empty and the row has no replicates: "
                          "give sigma (one standard deviation) or replicate rows")
    if errors:
        n = len(errors)
        raise GapDataError(f"{path}: {n} bad row{'s' if n > 1 else ''} (nothing was used):\n  " + "\n  ".join(errors))
    if not order:
        raise GapDataError(f"{path}: no data rows")
    ch, xn, xs, vs, ss, cs, ls = [], [], [], [], [], [], []
    for key in order:
        a = acc[key]
        vals = np.array(a["values"], float)
        given = [q for q in a["sigmas"] if q is not None]
        if len(vals) > 1:  # replicates: their mean; sigma of the mean from the scatter (and any given sigmas)
            scatter = float(np.std(vals, ddof=1)) if len(vals) > 1 else 0.0
            point = float(np.sqrt(np.mean(np.square(given)))) if given else 0.0
            sig = math.hypot(scatter, point) / math.sqrt(len(vals))
        else:
            sig = float(given[0])
        ch.append(key[0])
        xn.append(key[1])
        xs.append(key[2])
        vs.append(float(vals.mean()))
        ss.append(sig)
        cs.append(a["cond"])
        ls.append(a["lines"])
    return Measured(path, ch, xn, np.array(xs), np.array(vs), np.array(ss), cs, ls, header, extra)


def read_measured(path, mapped: set[str] | None = None, fixed: dict | None = None) -> Measured:
    """Read a measured-data CSV file (see :func:`parse_measured`)."""
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8-sig")
    except UnicodeDecodeError as e:
        raise GapDataError(f"{path}: not a UTF-8 text file ({e.reason} at byte {e.start})") from None
    return parse_measured(text, str(path), mapped, fixed)


def write_measured(path, rows: list[dict], extra: tuple[str, ...] = ()) -> None:
    """Write rows (dicts with the base columns, conditions and optional ``replicate``) atomically."""
    cols = list(BASE_COLUMNS) + list(CONDITIONS) + [c for c in extra if c not in CONDITIONS]
    if any(REPLICATE in r for r in rows):
        cols.append(REPLICATE)
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(cols)
    for r in rows:
        w.writerow(["" if r.get(c) is None else (repr(r[c]) if isinstance(r[c], float) else r[c]) for c in cols])
    atomic_write_text(path, buf.getvalue())
