"""``fesnow gap export``: fesnow runs written in the measured-data format (docs/gap.md), so that a
simulated run can serve as a measurement. Tread-block runs: ``block.csv`` of the drag stage, binned along
the displacement; plate runs ([gap.plate]): the compaction curves binned along the contact pressure; tire
runs: each rolling stage's ``traction.csv`` binned along the slip (a steady-slip stage: its measuring
window's mean), with the stage name (extra column ``stage``) and its health
(energy-balance error, the extra column ``energy_error``, which is not a condition);
the studs count as ``extended`` from the first stage with a ``[[stage.extend]]`` table on.
Optional Gaussian noise (``noise_frac`` of each channel's mean magnitude, also written as sigma).
"""
from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from fesnow.errors import CaseError

from .data import CONDITIONS, write_measured
from .model import bin_means, block_curves, curve_at
from .plate import CHANNELS as PLATE_CHANNELS
from .plate import X_NAME as PLATE_X
from .plate import is_plate_model, plate_curves
from .tire import CHANNELS as TIRE_CHANNELS
from .tire import rolling_stages, stage_samples

#: tread-block channels exported (columns of block.csv)
BLOCK_CHANNELS = ("mu_apparent", "sinkage_m", "contact_area_m2")
SIGMA_FLOOR = 1e-3  # of the channel's mean magnitude, when no noise is asked for


def _case(run: Path) -> dict:
    """The run's case: case.toml (fesnow run) or case.json (a sweep point's resolved case)."""
    p = run / "case.toml"
    if p.is_file():
        from fesnow.case.load import read_raw_case
        return read_raw_case(p)
    if (run / "case.json").is_file():
        return json.loads((run / "case.json").read_text())
    raise CaseError(f"{run}: not a run directory (no case.toml or case.json)")


def run_conditions(raw: dict) -> dict:
    """The measured-data conditions of a run's case: from its ``[gap]`` mapping where it has one (the first
    key of each condition, inverted), else what the tread block or the wheel table says."""
    from fesnow.sweep.keys import parse_key
    out: dict = {}
    g = raw.get("gap") or {}
    for name, m in (g.get("conditions") or {}).items():
        v = _get(raw, m["keys"][0], parse_key)
        if isinstance(v, (int, float)):
            out[name] = (float(v) - float(m.get("offset", 0.0))) / float(m.get("scale", 1.0))
    for name, v in (g.get("fixed") or {}).items():
        out.setdefault(name, v)
    env = raw.get("environment") or {}
    if "temperature_c" in env:
        out.setdefault("temperature_c", float(env["temperature_c"]))
    w = raw.get("wheel")
    if isinstance(w, dict) and "load_N" not in out:
        for st in raw.get("stage", []):
            sw = st.get("wheel") or {}
            if "vertical_load_N" in sw:
                out["load_N"] = float(sw["vertical_load_N"])
        st = (raw.get("mesh") or {}).get("studs", "retracted")  # the tire mesher's default: retracted
        out.setdefault("studs", {True: "retracted", False: "none", None: "retracted"}.get(st, st))
    return {k: out[k] for k in CONDITIONS if k in out} | {k: v for k, v in out.items() if k not in CONDITIONS}


def _get(raw, key, parse_key):
    cur = raw
    for tok in parse_key(key):
        try:
            if tok.kind == "name":
                cur = cur[tok.name] if isinstance(cur, dict) else next(t for t in cur if t.get("name") == tok.name)
            elif tok.kind == "index":
                cur = cur[tok.index]
            else:
                cur = next(t for t in cur if str(t.get(tok.name)) == tok.value)
        except (KeyError, IndexError, StopIteration, TypeError):
            return None
    return cur


def block_rows(run: Path, bins: int = 8) -> list[dict]:
    """One row per channel and displacement bin of a tread-block run (bins over the drag's range)."""
    curves = block_curves(run)
    x = curves["mu_apparent"][0]
    edges = np.linspace(0.0, float(x.max()), bins + 1)
    centres = 0.5 * (edges[1:] + edges[:-1])
    cond = run_conditions(_case(run))
    rows = []
    for ch in BLOCK_CHANNELS:
        xs, ys = curves[ch]
        vals = bin_means(xs, ys, centres)
        for c, v in zip(centres, vals):
            if math.isfinite(v):
                rows.append({"channel": ch, "x_name": "displacement_m", "x": float(c), "value": float(v), **cond})
    return rows


def plate_rows(run: Path, bins: int = 8) -> list[dict]:
    """One row per channel and contact-pressure bin of a plate run (bins over its loading path)."""
    raw = _case(run)
    curves = plate_curves(run, raw)
    p = curves["rut_density_kgpm3"][0]
    edges = np.linspace(0.0, float(p.max()), bins + 1)
    centres = 0.5 * (edges[1:] + edges[:-1])
    cond = run_conditions(raw)
    rows = []
    for ch in PLATE_CHANNELS:
        xs, ys = curves[ch]
        for c, v in zip(centres, curve_at(xs, ys, centres, PLATE_X)):
            if math.isfinite(v):
                rows.append({"channel": ch, "x_name": PLATE_X, "x": float(c), "value": float(v), **cond})
    return rows


def tire_rows(run: Path, slip_bin: float = 0.1) -> list[dict]:
    """One row per channel and slip bin of each rolling stage's traction.csv, with the stage and its
    health; a steady-slip stage is one row per channel at its window's mean slip."""
    info = json.loads((run / "run.json").read_text())
    raw = _case(run)
    cond = run_conditions(raw)
    rolling = rolling_stages(raw)
    extends_at = {s.get("name") for s in raw.get("stage", []) if s.get("extend")}  # [[stage.extend]]: studs out
    studs = cond.get("studs")
    rows = []
    for st in info.get("stages", []):
        if st["name"] in extends_at and studs == "retracted":
            studs = "extended"
        studs = (st.get("wheel") or {}).get("studs", studs)  # the stage's own record, where it has one
        if st["name"] not in rolling or not (run / "stages" / st["name"] / "traction.csv").is_file():
            continue
        t = stage_samples(run, st["name"])
        slip = t["slip"]
        fin = np.isfinite(slip)
        if fin.sum() < 2:
            continue
        if rolling[st["name"]] == "steady_slip":
            centres = np.array([float(np.mean(slip[fin]))])
        else:
            lo, hi = np.floor(np.min(slip[fin]) / slip_bin), np.ceil(np.max(slip[fin]) / slip_bin)
            centres = (np.arange(lo, hi) + 0.5) * slip_bin
        err = (st.get("health") or {}).get("energy_error")
        for ch in TIRE_CHANNELS:
            if ch not in t:
                continue
            y = t[ch]
            ok = fin & np.isfinite(y)
            if not ok.any():
                continue
            for c, val in zip(centres, bin_means(slip[ok], y[ok], centres)):
                if math.isfinite(val):
                    rows.append({"channel": ch, "x_name": "slip", "x": float(c), "value": float(val), **cond,
                                 "studs": studs, "stage": st["name"], "energy_error": err})
    return rows


def export_runs(runs, out, noise_frac: float = 0.0, seed: int = 0, bins: int = 8) -> int:
    """Write the runs' rows to ``out``; returns the number of rows."""
    if noise_frac < 0:
        raise CaseError(f"--noise-frac {noise_frac!r}: must be >= 0")
    rng = np.random.default_rng(seed)
    rows = []
    for r in runs:
        r = Path(r)
        raw = _case(r)
        stages = {s.get("name") for s in raw.get("stage", [])}
        if is_plate_model(raw):
            got = plate_rows(r, bins)
        else:
            got = block_rows(r, bins) if "drag" in stages and not raw.get("wheel") else tire_rows(r)
        if not got:
            raise CaseError(f"{r}: no drag stage (tread block), rolling stage (tire) or plate stage ([gap.plate]) "
                            "to export")
        rows.extend(got)
    scale = {}
    for ch in {q["channel"] for q in rows}:
        scale[ch] = float(np.mean([abs(q["value"]) for q in rows if q["channel"] == ch])) or 1.0
    for q in rows:
        s = scale[q["channel"]]
        sig = noise_frac * s if noise_frac > 0 else SIGMA_FLOOR * s
        if noise_frac > 0:
            q["value"] = float(q["value"] + rng.normal(0.0, sig))
        q["sigma"] = float(sig)
    extra = tuple(dict.fromkeys(k for q in rows for k in q if k not in ("channel", "x_name", "x", "value", "sigma")))
    write_measured(out, rows, extra)
    return len(rows)
