"""The tire model of a diagnosis (docs/gap.md, "Tire models"): its rolling stages, which measured rows it
can predict, and its curves against the slip from each rolling stage's ``traction.csv``
(docs/tire_on_snow.md, "Channels").

A measured row names the stage it compares with in the extra column ``stage`` (``fesnow gap export``
writes it). Without one it compares with the model's slip curve: the measuring windows of its steady-slip
stages where it has them, else its one sweep stage. A steady-slip stage is its measuring window only
(``measure_window_s`` in run.json), the samples of a sweep stage all of its rows.
"""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from fesnow.errors import CaseError

from .model import read_columns

#: the wheel modes whose traction.csv is a slip curve (sweep: skid to spin; steady_slip: one point)
ROLLING_MODES = ("sweep", "steady_slip")
#: traction.csv channels a tire diagnosis predicts, all against the slip
CHANNELS = ("Fx_Fz", "DP_Fz", "RR_Fz", "My_Nm", "sinkage_m", "contact_area_m2")


def is_tire_model(raw: dict) -> bool:
    return bool(raw.get("wheel"))


def rolling_stages(raw: dict) -> dict[str, str]:
    """{stage name: wheel mode} of the case's rolling stages, in order."""
    return {s["name"]: s["wheel"]["mode"] for s in raw.get("stage", [])
            if (s.get("wheel") or {}).get("mode") in ROLLING_MODES}


def default_stages(raw: dict) -> list[str] | None:
    """The stages a row without ``stage`` compares with: every steady-slip stage, else the one sweep stage;
    None when that is ambiguous (several sweep stages, no steady-slip stage)."""
    st = rolling_stages(raw)
    steady = [n for n, m in st.items() if m == "steady_slip"]
    if steady:
        return steady
    return list(st) if len(st) == 1 else None


def check_rows(raw: dict, meas, model) -> None:
    """Before any run: every measured row is a tire channel against the slip, and its ``stage`` (or the
    model's default curve) is a rolling stage of the model. Raises CaseError naming the line."""
    st = rolling_stages(raw)
    if not st:
        raise CaseError(f"--model {model}: the tire case has no rolling stage (wheel mode sweep or steady_slip); "
                        "nothing to compare with")
    for i, (c, xn, cond) in enumerate(zip(meas.channel, meas.x_name, meas.conditions)):
        line = f"{meas.path}:{meas.lines[i][0]}"
        if c not in CHANNELS or xn != "slip":
            raise CaseError(f"{line}: channel {c!r} against {xn!r} is not an output of this tire model "
                            f"(traction.csv: {list(CHANNELS)} against slip); nothing was run")
        s = cond.get("stage")
        if s is None and default_stages(raw) is None:
            raise CaseError(f"{line}: the row has no stage column and the model has several sweep stages "
                            f"{list(st)}: name one in a 'stage' column; nothing was run")
        if s is not None and s not in st:
            raise CaseError(f"{line}: stage = {s!r} is not a rolling stage of the model (its rolling stages: "
                            f"{list(st)}); nothing was run")


def _window(run_dir: Path, stage: str) -> list[float] | None:
    p = run_dir / "run.json"
    if not p.is_file():
        return None
    for s in json.loads(p.read_text()).get("stages", []):
        if s.get("name") == stage:
            return (s.get("wheel") or {}).get("measure_window_s")
    return None


def stage_samples(run_dir, stage: str) -> dict[str, np.ndarray]:
    """The samples of one rolling stage's traction.csv (a steady-slip stage: its measuring window)."""
    run_dir = Path(run_dir)
    p = run_dir / "stages" / stage / "traction.csv"
    if not p.is_file():
        raise CaseError(f"{run_dir}: stage {stage!r} wrote no traction.csv (not a rolling stage, or it failed)")
    cols = read_columns(p)
    win = _window(run_dir, stage)
    if win and len(cols["time_s"]):
        sel = (cols["time_s"] >= win[0] - 1e-12) & (cols["time_s"] <= win[1] + 1e-12)
        if sel.any():
            cols = {k: v[sel] for k, v in cols.items()}
    return cols


def tire_curves(run_dir, raw: dict, stage: str | None = None) -> dict:
    """channel -> (slip, values) of one stage, or of the model's default curve (:func:`default_stages`);
    samples with a non-finite slip or value are left out."""
    names = [stage] if stage is not None else default_stages(raw)
    parts = [stage_samples(run_dir, n) for n in names]
    out = {}
    for c in CHANNELS:
        x = np.concatenate([p["slip"] for p in parts])
        y = np.concatenate([p[c] if c in p else np.full(len(p["slip"]), np.nan) for p in parts])
        ok = np.isfinite(x) & np.isfinite(y)
        out[c] = (x[ok], y[ok])
    return out
