"""``fesnow gap``: the orchestration of a diagnosis (docs/gap.md). It sees only the measured CSV and the
model case. Steps: numerical screen, where, which, how far; writes DIR/gap.json and DIR/report.html.
"""
from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np

from fesnow.errors import CaseError
from fesnow.io.atomic import atomic_write_json

from . import attribution as at
from . import plan as pl
from .data import read_measured
from .metrics import cell_rms, gap_size, region_table
from .model import PATH_AXES, Runner, condition_keys, curve_at, read_model, run_curves
from .regions import condition_label, regions
from .plate import check_rows as check_plate_rows
from .plate import check_same_plate, is_plate_model
from .tire import check_rows as check_tire_rows
from .tire import is_tire_model

#: the top candidate's fit must leave a residual consistent with the uncertainties (chi^2 p-value) or
#: the verdict is ``unexplained`` (tuned on the dev tier only, docs/gap.md)
P_UNEXPLAINED = 1e-6


def _predict(run_dir, raw, meas, rows: np.ndarray) -> np.ndarray:
    """The model's values at the measured points ``rows`` (bin means of its curves at their x; a tire
    row's curve is that of its ``stage``, :mod:`fesnow.gap.tire`)."""
    out = np.full(len(rows), np.nan)
    chans = np.array(meas.channel)[rows]
    stages = np.array([str(meas.conditions[i].get("stage")) for i in rows])
    xs = meas.x[rows]
    xn = np.array(meas.x_name)[rows]
    for st in dict.fromkeys(stages):
        curves = run_curves(run_dir, raw, None if st == "None" else st)
        for ch in dict.fromkeys(chans[stages == st]):
            if ch not in curves:
                raise CaseError(f"{meas.path}: channel {str(ch)!r} is not an output of this model "
                                f"(outputs: {sorted(curves)})")
            sel = (chans == ch) & (stages == st)
            cx, cy = curves[ch]
            out[sel] = curve_at(cx, cy, xs[sel], str(xn[sel][0]))
    return out


def _model_values(dirs: list[Path], raw, meas, group: np.ndarray, partial: bool = False) -> np.ndarray:
    """The runs' values at every measured point; a point beyond a curve's reach raises CaseError (is NaN
    with ``partial``)."""
    m = np.full(len(meas), np.nan)
    for g, d in enumerate(dirs):
        rows = np.where(group == g)[0]
        m[rows] = _predict(d, raw, meas, rows)
    if np.isnan(m).any() and not (partial and np.isfinite(m).any()):
        i = int(np.where(np.isnan(m))[0][0])
        cx = run_curves(dirs[group[i]], raw, meas.conditions[i].get("stage"))[meas.channel[i]][0]
        reach = f" ({float(cx.min()):.4g} to {float(cx.max()):.4g} in {dirs[group[i]]})" if len(cx) else ""
        raise CaseError(f"{meas.path}:{meas.lines[i][0]}: x = {float(meas.x[i])!r} lies outside the model's "
                        f"{meas.x_name[i]} range{reach}")
    return m


def _check_outputs(raw: dict, meas, model) -> None:
    """Before any run: the model is a tire (wheel) case, a plate ([gap.plate]) or a tread-block drag, and
    every measured channel and axis is one of its outputs (traction.csv against the slip; the plate's
    compaction against the contact pressure; block.csv against the displacement)."""
    if is_tire_model(raw):
        check_tire_rows(raw, meas, model)
        return
    if is_plate_model(raw):
        check_plate_rows(raw, meas, model)
        return
    from fesnow.postproc_block import COLUMNS
    if "drag" not in {s.get("name") for s in raw.get("stage", [])}:
        raise CaseError(f"--model {model}: the diagnosis predicts tire runs (a [wheel] table, traction.csv), "
                        "plate runs (a [gap.plate] table) and tread-block drag runs (a 'drag' stage, block.csv); "
                        "this case is none of them (docs/gap.md)")
    outs = set(COLUMNS) - {"time_s", "displacement_m"}
    for i, (c, xn) in enumerate(zip(meas.channel, meas.x_name)):
        if c not in outs or xn != "displacement_m":
            raise CaseError(f"{meas.path}:{meas.lines[i][0]}: channel {c!r} against {xn!r} is not an output of "
                            f"this model (block.csv: {sorted(outs)} against displacement_m); nothing was run")


class _Progress:
    def __init__(self, total: int, enabled: bool):
        from tqdm import tqdm
        self.bar = tqdm(total=total, unit="run", disable=not enabled, desc="gap")
        self.total = total

    def step(self, name: str, planned: int):
        self.bar.set_description(f"gap: {name}")
        self.bar.set_postfix_str(f"{max(self.total - self.bar.n, 0)} runs left")

    def __call__(self, n: int):
        self.bar.update(n)

    def close(self):
        self.bar.close()


def diagnose(measured, model, out, effects="all", budget: int = 50, cache_root=None, progress: bool = True,
             seed: int = 0, workers: int = 1) -> dict:
    """Diagnose the gap between ``measured`` (CSV path) and ``model`` (case path); returns gap.json's dict."""
    t0 = time.perf_counter()
    out = Path(out)
    raw, spec = read_model(model)
    meas = read_measured(measured, spec.mapped, spec.fixed)
    _check_outputs(raw, meas, model)
    groups = meas.condition_groups()
    labels = [condition_label(c) for c in groups]
    group = meas.group_index()
    ckeys = [condition_keys(spec, c) for c in groups]
    eff, not_app = pl.applicable_effects(raw, model, effects)
    pts = pl.points(ckeys, raw, spec, eff)
    held_group = len(groups) - 1 if len(groups) >= 2 else None
    runner = Runner(model, raw, budget, cache_root, workers=workers)
    planned = runner.pending([q for v in pts.values() for q in v]) + (1 if held_group is not None else len(groups))
    if planned > budget:
        raise CaseError(f"--budget {budget}: this diagnosis needs {planned} solver runs ({len(groups)} conditions x "
                        f"{len(pts)} variants + the re-run); raise --budget or name fewer --effects")
    bar = _Progress(planned, progress)
    runner.progress = bar
    runner.show = progress
    try:
        res = _diagnose(meas, raw, spec, model, eff, not_app, pts, groups, labels, group, held_group, runner, bar,
                        seed)
    finally:
        bar.close()
    res["runs_used"] = runner.runs_used
    res["wall_s"] = time.perf_counter() - t0
    res["cache"] = str(runner.dir)
    out.mkdir(parents=True, exist_ok=True)
    atomic_write_json(out / "gap.json", res)
    from .report import write_report
    write_report(out / "report.html", res)
    return res


def _diagnose(meas, raw, spec, model, eff, not_app, pts, groups, labels, group, held_group, runner, bar, seed):
    if any(n in PATH_AXES for n in meas.x_name):  # a loading path's reach is known from the base runs only:
        _model_values(runner.run(pts["base"], "base runs"), raw, meas, group)  # refuse before the rest
    bar.step("model runs: base, refinements, signatures", 0)
    flat = [q for v in pts.values() for q in v]
    got, errors = runner.run_all(flat, "model runs")  # one sweep: shared prefixes, one cluster; cached by point
    dirs, failed, i = {}, {}, 0
    for lab, v in pts.items():
        bad = [errors[j] for j in range(i, i + len(v)) if j in errors]
        if bad:  # a variant that fails is left out and reported: its refinement, parameter or effect
            failed[lab] = " ".join(bad[0].split())[:300]
        else:
            dirs[lab] = got[i:i + len(v)]
        i += len(v)
    if "base" in failed:
        raise CaseError(f"the base model run failed ({runner.dir}): {failed['base']}")
    bar.step("numerical screen", 0)
    m0 = _model_values(dirs["base"], raw, meas, group)
    vals = {}
    for lab, d in dirs.items():
        try:  # a variant that compares another plate, or whose curve misses a measured x, is left out too
            if is_plate_model(raw):
                check_same_plate(d, dirs["base"], raw)
            vals[lab] = _model_values(d, raw, meas, group, partial=lab.startswith("num:"))
        except CaseError as e:
            failed[lab] = " ".join(str(e).split())[:300]
    nums = {lab[4:]: v - m0 for lab, v in vals.items() if lab.startswith("num:")}
    # a refinement that falls short of some points (a loading path ending lower) screens the others only
    unscreened = {k: np.isnan(v) for k, v in nums.items() if np.isnan(v).any()}
    nums = {k: np.nan_to_num(v, nan=0.0) for k, v in nums.items()}
    u_num = np.sqrt(sum(d ** 2 for d in nums.values())) if nums else np.zeros(len(meas))
    y, sigma = meas.value, meas.sigma
    ch = np.array(meas.channel)
    scale = {c: float(np.mean(np.abs(y[ch == c]))) or 1.0 for c in dict.fromkeys(meas.channel)}
    reg = np.array(regions(meas.x_name, meas.x))
    rows = region_table(ch, reg, group, labels, y, sigma, m0, u_num, scale)
    for q in rows:  # the refinements that do not reach the cell's points (their u_num there is not known)
        sel = (ch == q["channel"]) & (reg == q["region"]) & (np.array(labels)[group] == q["condition"])
        q["unscreened"] = [k for k, miss in unscreened.items() if miss[sel].any()]
    significant = any(r["significant"] for r in rows)

    bar.step("signatures: recalibration", 0)
    recal_cols, recal_q, recal_names, lo, hi = [], [], [], [], []
    for name, p in pl.active_recal(spec).items():
        if f"recal:{name}" not in vals or f"recal-:{name}" not in vals:
            continue  # a failed run at p +- h: the parameter is held at its nominal value (failed_runs)
        a, b = pl.quadratic(vals[f"recal-:{name}"], m0, vals[f"recal:{name}"], pl.recal_step(p))
        recal_cols.append(a)
        recal_q.append(b)
        recal_names.append(name)
        lo.append(p["lo"] - p["nominal"])
        hi.append(p["hi"] - p["nominal"])
    R = np.column_stack(recal_cols) if recal_cols else np.zeros((len(meas), 0))
    Q = np.column_stack(recal_q) if recal_q else None
    lo, hi = np.array(lo), np.array(hi)
    bar.step("signatures: effects", 0)
    from fesnow.effects.registry import effects as registry
    regd = registry()
    ecols = {}
    for name, s in eff.items():
        if f"effect:{name}" in vals:  # (an effect whose signature run failed is not a candidate: failed_runs)
            ecols[name] = vals[f"effect:{name}"] - m0

    bar.step("which", 0)
    # a refinement's difference at one point is one draw of a numerical error that is correlated along
    # the curve: a point is weighted by at least its cell's RMS difference, not by its own draw alone
    u_fit = np.maximum(u_num, cell_rms(u_num, ch, reg, group))
    w = 1.0 / np.sqrt(sigma ** 2 + u_fit ** 2 + 1e-30)
    r = y - m0
    cal = np.ones(len(meas), bool) if held_group is None else group != held_group
    if held_group is None:  # one condition: every other point of each channel is held out
        cal = np.ones(len(meas), bool)
        for c in dict.fromkeys(meas.channel):
            idx = np.where(ch == c)[0]
            cal[idx[1::2]] = False
    held = ~cal
    cands = [at.Candidate("none", np.zeros((len(meas), 0)), np.zeros(0), np.zeros(0), [])]
    if R.shape[1]:
        cands.append(at.Candidate("recalibration", R, lo, hi, recal_names, Q))
    for name, v in ecols.items():
        amax = regd[name].strength.hi / eff[name]
        cands.append(at.Candidate(name, np.column_stack([R, v]), np.r_[lo, 0.0], np.r_[hi, amax],
                                  recal_names + [f"{name}.amplitude"], Q))
    if nums:
        N = np.column_stack(list(nums.values()))
        cands.append(at.Candidate("numerical", np.column_stack([R, N]), np.r_[lo, [-5.0] * N.shape[1]],
                                  np.r_[hi, [5.0] * N.shape[1]], recal_names + [f"numerical.{k}" for k in nums], Q))
    fshift = pl.shifted_model([run_curves(d, raw, groups[g].get("stage")) for g, d in enumerate(dirs["base"])],
                              ch, meas.x, group, m0, meas.x_name)
    kR = R.shape[1]
    span = float(np.ptp(meas.x)) if len(meas) > 1 else 1.0
    cands.append(at.Candidate("measurement", np.column_stack([R, np.zeros((len(meas), 3))]),
                              np.r_[lo, -pl.SHIFT_SPAN * span, -0.5, -np.inf],
                              np.r_[hi, pl.SHIFT_SPAN * span, 0.5, np.inf],
                              recal_names + ["axis_shift", "force_gain", "force_offset"], Q,
                              lambda t, rows, _k=kR: fshift(t[_k:], rows),
                              starts=tuple({kR: f * span} for f in (-0.3, -0.15, 0.15, 0.3))))
    D, dnames = pl.discrepancy_columns(ch, reg)
    cands.append(at.Candidate("unexplained", np.column_stack([R, D]), np.r_[lo, [-np.inf] * D.shape[1]],
                              np.r_[hi, [np.inf] * D.shape[1]], recal_names + dnames, Q))
    fits = {}
    for c in cands:
        fits[c.name] = at.fit(c.subset(cal), r[cal], w[cal])
    # a discrepancy cell without calibration points is not determined by the fit: it predicts 0 there
    fits["unexplained"].theta[kR + np.where(~D[cal].any(axis=0))[0]] = 0.0
    ranking = at.rank(list(fits.values()))
    top = ranking[0]["candidate"]
    # none: no significant cell, or no candidate worth its parameters against the scatter left (a
    # significant cell that nothing explains better than noise is the numerics the screen underrated)
    verdict = top if significant else "none"
    if verdict not in ("none", "unexplained") and fits[verdict].p_value < P_UNEXPLAINED:
        verdict = "unexplained"
    # a candidate with as many parameters as calibration points fits them exactly whatever it is: when
    # the top one is such, the data cannot tell the causes apart (ln n = 0 leaves BIC no penalty either)
    n_cal = int(cal.sum())
    for q in ranking:
        q["determined"] = bool(q["k"] < n_cal)
    underdetermined = bool(significant and not ranking[0]["determined"])
    if underdetermined:
        verdict = "unexplained"
    indist = at.indistinguishable({**ecols, **{f"numerical.{k}": v for k, v in nums.items()}}, R, w)

    fitted = {}
    for name, f in fits.items():
        d = {p: float(v) for p, v in zip(f.params, f.theta)}
        for i, p in enumerate(recal_names):
            if p in d:
                d[p] = spec.recalibrate[p]["nominal"] + d[p]
        if name in eff:
            d[f"{name}.strength"] = d[f"{name}.amplitude"] * eff[name]
        fitted[name] = d

    bar.step("how far", 0)
    cand = next(c for c in cands if c.name == verdict) if verdict != "none" else None
    before = gap_size(y, m0, ch, scale, held)
    shrink = {"before": before, "predicted": None, "predicted_low": None, "predicted_high": None,
              "realized": None, "fraction_closed": None, "held_out": labels[held_group] if held_group is not None
              else "every other point", "candidate": verdict}
    curves = {"measured": y.tolist(), "model": m0.tolist()}
    if cand is not None:
        f = fits[verdict]

        def gfn(dm, _h=held):
            return gap_size(y[_h], m0[_h] + dm, ch[_h], scale)

        mid, lo_, hi_ = at.predict_interval(cand, held, f.theta, f.cov, gfn, seed=seed)
        # the interval also holds the measurement scatter of the held-out points (parametric, Gaussian)
        rng = np.random.default_rng(seed + 1)
        sims = [gap_size(y[held] + rng.normal(0, 1, held.sum()) * sigma[held], m0[held] + cand.predict(f.theta, held),
                         ch[held], scale) for _ in range(200)]
        spread = float(np.std(sims))
        shrink.update(predicted=mid, predicted_low=max(lo_ - 2 * spread, 0.0), predicted_high=hi_ + 2 * spread)
        keys = _rerun_keys(verdict, fitted[verdict], spec, eff, raw)
        if keys is not None:
            hg = [held_group] if held_group is not None else list(range(len(groups)))
            p = [{**pts["base"][g], **keys} for g in hg]
            try:
                d = runner.run(p, f"re-run: {verdict}")
            except CaseError as e:  # a model run that fails at the fitted values is reported, not hidden
                shrink["rerun_error"] = " ".join(str(e).split())[:400]
                d = None
        if keys is not None and d is not None:
            m1 = m0.copy()
            for g, dd in zip(hg, d):
                rr = np.where(group == g)[0]
                m1[rr] = _predict(dd, raw, meas, rr)
            if np.isnan(m1[held]).any():
                shrink["rerun_error"] = "the re-run's curve does not reach every held-out x"
                d = None
        if keys is not None and d is not None:
            real = gap_size(y, m1, ch, scale, held)
            shrink.update(realized=real, fraction_closed=(before - real) / before if before > 0 else None)
            curves["rerun"] = m1.tolist()
            shrink["rerun_keys"] = keys
    return {"verdict": verdict, "significant_gap": significant, "underdetermined": underdetermined,
            "calibration_points": n_cal, "ranking": ranking,
            "regions": rows, "indistinguishable": indist, "fitted": fitted, "shrinkage": shrink,
            "effects_tested": {k: v for k, v in eff.items() if k in ecols}, "effects_not_applicable": not_app,
            "failed_runs": failed, "unscreened": {k: int(v.sum()) for k, v in unscreened.items()},
            "numerical": {k: float(np.sqrt(np.mean((v / np.array([scale[c] for c in ch])) ** 2)))
                          for k, v in nums.items()},
            "measured": meas.path, "model": str(model), "conditions": labels,
            "points": {"channel": meas.channel, "x_name": meas.x_name, "x": meas.x.tolist(),
                       "sigma": sigma.tolist(), "u_numerical": u_num.tolist(), "group": group.tolist(),
                       "region": reg.tolist(), "calibration": cal.tolist(), **curves},
            "signatures": {k: v.tolist() for k, v in ecols.items()}}


def _rerun_keys(verdict: str, fitted: dict, spec, eff: dict, raw) -> dict | None:
    """Case keys of the re-run with the top candidate at its fitted values (None: nothing to re-run)."""
    if verdict in ("none", "measurement", "unexplained", "numerical"):
        return None
    keys = {}
    for name, p in pl.active_recal(spec).items():
        if name in fitted:
            keys.update(pl.param_keys(p, fitted[name]))
    if verdict in eff:
        s = float(fitted[f"{verdict}.strength"])
        if s > 0 and not math.isclose(s, 0.0):
            keys[pl.effect_key(raw, verdict)] = s
    return keys
