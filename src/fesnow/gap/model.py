"""The model under test: its ``[gap]`` table (docs/gap.md), the case keys of a measured condition, and
solver runs through the sweep runner (docs/sweep.md), cached on disk by resolved case (the sweep's point
hash), so a later diagnosis of the same model and conditions reuses them.
"""
from __future__ import annotations

import hashlib
import json
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from fesnow.errors import CaseError


@dataclass
class GapSpec:
    """The case's ``[gap]`` table: condition -> (keys, scale, offset); fixed conditions; parameters that
    recalibration may move (name -> keys, nominal, lo, hi)."""

    conditions: dict
    fixed: dict
    recalibrate: dict = field(default_factory=dict)

    @property
    def mapped(self) -> set[str]:
        return set(self.conditions)


def read_model(case_path) -> tuple[dict, GapSpec]:
    """(raw case, its [gap] table) of the model case; the case is validated as ``fesnow run`` would."""
    from fesnow.build import load_case
    from fesnow.sweep.resolve import read_base_case
    case_path = Path(case_path)
    if not case_path.is_file():
        raise CaseError(f"--model {case_path}: no such case file")
    load_case(case_path)  # the complete check: schema (the [gap] table too), names, materials
    raw, _ = read_base_case(case_path)
    g = raw.get("gap")
    if not g:
        raise CaseError(f"{case_path}: the case has no [gap] table mapping the measured conditions to case keys "
                        "(docs/gap.md)")
    conds = {k: {"keys": list(v["keys"]), "scale": float(v.get("scale", 1.0)), "offset": float(v.get("offset", 0.0))}
             for k, v in (g.get("conditions") or {}).items()}
    recal = {k: {"keys": list(v.get("keys") or [v["key"]]), "nominal": float(v["nominal"]), "lo": float(v["lo"]),
                 "hi": float(v["hi"])} for k, v in (g.get("recalibrate") or {}).items()}
    return raw, GapSpec(conds, dict(g.get("fixed") or {}), recal)


def condition_keys(spec: GapSpec, cond: dict) -> dict:
    """Dotted case keys and values that put the model at one measured condition."""
    out = {}
    for name, v in cond.items():
        m = spec.conditions.get(name)
        if m is None or isinstance(v, str):
            continue
        for k in m["keys"]:
            out[k] = m["scale"] * float(v) + m["offset"]
    return out


def cache_dir(raw: dict, root=None) -> Path:
    """The cache folder of one model: ``$FESNOW_GAP_CACHE`` (default ~/.cache/fesnow/gap) / model hash."""
    root = Path(root or os.environ.get("FESNOW_GAP_CACHE") or Path.home() / ".cache" / "fesnow" / "gap")
    h = hashlib.sha256(json.dumps(raw, sort_keys=True, default=str).encode()).hexdigest()[:16]
    return root / h


class Runner:
    """Runs points (dicts of dotted keys) of one model through ``fesnow.sweep.run_sweep`` into its cache
    folder; counts the solver runs it really made (``runs_used``); refuses to pass ``budget``."""

    def __init__(self, case_path, raw: dict, budget: int, cache_root=None, progress=None, workers: int = 1):
        self.case_path = Path(case_path)
        self.raw = raw
        self.dir = cache_dir(raw, cache_root)
        self.budget = budget
        self.runs_used = 0
        self.progress = progress  # a callback (runs done) or None
        self.workers = workers
        self.show = False  # the sweep's own progress bar (per point)

    def pending(self, points: list[dict]) -> int:
        """How many of ``points`` are not in the cache (would run)."""
        from fesnow.sweep.runner import prepare_sweep
        return len(prepare_sweep(self.raw, points, self.dir).todo)

    def run(self, points: list[dict], what: str) -> list[Path]:
        """Run directories of ``points`` (cached ones are reused). Raises CaseError past the budget and
        on a failed run."""
        dirs, errors = self.run_all(points, what)
        if errors:
            i, err = next(iter(errors.items()))
            raise CaseError(f"{what}: a model run failed ({dirs[i]}): {err}")
        return dirs

    def run_all(self, points: list[dict], what: str) -> tuple[list[Path], dict[int, str]]:
        """(run directories of ``points``, {index: error} of the runs that failed). Raises CaseError past
        the budget."""
        from fesnow.sweep.runner import prepare_sweep, run_sweep
        plan = prepare_sweep(self.raw, points, self.dir)
        n = len(plan.todo)
        if self.runs_used + n > self.budget:
            raise CaseError(f"--budget {self.budget}: {what} needs {n} more solver runs, {self.runs_used} used")
        res = run_sweep(self.raw, points, self.dir, workers=self.workers, threads=1, progress=self.show,
                        title=f"fesnow gap: {what}")
        self.runs_used += res.n_run
        if self.progress is not None:
            self.progress(res.n_run)
        df = res.table
        errors = {i: str(e) for i, (st, e) in enumerate(zip(df["status"], df["error"])) if st != "completed"}
        return [self.dir / d for d in df["run_dir"]], errors


def read_columns(path) -> dict[str, np.ndarray]:
    """The columns of a numeric CSV table with a header row (block.csv, traction.csv)."""
    import csv
    with open(path) as f:
        rows = list(csv.reader(f))
    return {c: np.array([float(r[i]) for r in rows[1:]]) for i, c in enumerate(rows[0])}


def block_curves(run_dir) -> dict:
    """channel -> (displacement, values) of a tread-block run's drag stage: its block.csv (docs/effects.md),
    written (atomically) if absent."""
    from fesnow.postproc_block import write_block_csv
    run_dir = Path(run_dir)
    p = run_dir / "stages" / "drag" / "block.csv"
    if not p.is_file():
        if not (run_dir / "stages" / "drag" / "history.h5").is_file():
            raise CaseError(f"{run_dir}: no drag stage history (stages/drag/history.h5): not a tread-block run")
        write_block_csv(run_dir, stages=["drag"])
    cols = read_columns(p)
    x = cols["displacement_m"]
    return {c: (x, v) for c, v in cols.items() if c not in ("time_s", "displacement_m")}


def run_curves(run_dir, raw: dict, stage: str | None = None) -> dict:
    """channel -> (x, values) of a model run: a tire run's traction curves against the slip (of ``stage``,
    or its default curve; :func:`fesnow.gap.tire.tire_curves`), a plate run's compaction curves against
    the contact pressure (:func:`fesnow.gap.plate.plate_curves`), else a tread-block run's drag curves."""
    from .plate import is_plate_model, plate_curves
    from .tire import is_tire_model, tire_curves
    if is_tire_model(raw):
        return tire_curves(run_dir, raw, stage)
    return plate_curves(run_dir, raw) if is_plate_model(raw) else block_curves(run_dir)


#: x axes along which a model curve is one smooth loading path (a plate's contact pressure): read at the
#: measured x by interpolation, not binned like a record of noisy samples
PATH_AXES = ("contact_pressure_pa",)
#: how far past its last sample a loading path is extended, along the slope of its end of that length
#: (fraction of its x span; a variant pressed to the same depth in stiffer or softer snow ends at another
#: pressure)
PATH_EXTENSION = 0.1


def curve_at(x: np.ndarray, y: np.ndarray, xs: np.ndarray, x_name: str) -> np.ndarray:
    """The model curve (x, y) at the measured ``xs`` of axis ``x_name``: along a loading path
    (:data:`PATH_AXES`, x increasing) interpolated, extended linearly up to :data:`PATH_EXTENSION` of its
    span past the last sample, NaN further (and below the first); else :func:`bin_means`."""
    xs = np.asarray(xs, float)
    if x_name not in PATH_AXES:
        return bin_means(x, y, xs)
    out = np.interp(xs, x, y, left=np.nan, right=np.nan)
    if len(x) >= 2:
        span = float(x[-1] - x[0])
        j = int(np.searchsorted(x, x[-1] - PATH_EXTENSION * span))
        j = min(j, len(x) - 2)
        slope = (y[-1] - y[j]) / (x[-1] - x[j])
        ext = (xs > x[-1]) & (xs <= x[-1] + PATH_EXTENSION * span)
        out[ext] = y[-1] + slope * (xs[ext] - x[-1])
    return out


def bin_means(x: np.ndarray, y: np.ndarray, centres: np.ndarray) -> np.ndarray:
    """Mean of y over the bin of each centre (edges at the midpoints between sorted centres, the outer
    bins as wide as their neighbours); an empty bin within two bin widths of the samples takes the value
    interpolated at its centre (clamped at the ends); NaN further out."""
    c = np.asarray(centres, float)
    o = np.argsort(c)
    cs = c[o]
    if len(cs) == 1:
        edges = np.array([-np.inf, np.inf])
    else:
        mid = 0.5 * (cs[1:] + cs[:-1])
        edges = np.concatenate([[cs[0] - (mid[0] - cs[0])], mid, [cs[-1] + (cs[-1] - mid[-1])]])
    out = np.full(len(cs), np.nan)
    o2 = np.argsort(x)
    for i in range(len(cs)):
        m = (x >= edges[i]) & (x < edges[i + 1])
        if m.any():
            out[i] = float(np.mean(y[m]))
        elif len(x) and x.min() - 2 * (edges[i + 1] - edges[i]) <= cs[i] <= x.max() + 2 * (edges[i + 1] - edges[i]):
            out[i] = float(np.interp(cs[i], x[o2], y[o2]))  # an empty bin within two bin widths of the curve
    res = np.empty_like(out)
    res[o] = out
    return res
