"""`fesnow gap-bench --tier dev|validation|ci --cases N --seed S --out DIR`: draw hidden cases
(``generator``), write each one's CSV, diagnose it blind (``fesnow.gap.diagnose.diagnose`` gets only the
CSV path and the model case path), score (``scores``); DIR/bench.json. The truth files live in
DIR/truth/, which the diagnosis never reads."""
from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np

from fesnow.errors import CaseError
from fesnow.io.atomic import atomic_write_json

from . import generator as gen
from .scores import score_cases

CASES = Path(__file__).resolve().parents[3] / "cases"
#: the model under test of each tier (--model overrides it)
DEFAULT_MODEL = {"tire": CASES / "gap_tire.toml"}
BLOCK_MODEL = CASES / "gap_tread_block.toml"
CELL_AFFECTED = 0.03  # a cell is truly affected when the hidden cause moves its mean by 3 % of the channel scale
#: a cut-down diagnosis: the CI tier in minutes (two effects); the tire tier the tire's three
TIER_EFFECTS = {"ci": ["friction_velocity", "snow_sintering"],
                "tire": ["friction_velocity", "friction_pressure", "snow_sintering"]}
#: the kinds of hidden case in turn: the CI tier's controls; the tire tier's few cases cover the kinds
TIER_KINDS = {"ci": ["effect", "none"],
              "tire": ["effect", "none", "recalibration", "open_set", "effect", "measurement", "effect"]}


def _cells(res: dict, hidden: dict, g: dict, raw: dict, setup: dict) -> list[tuple[bool, float]]:
    """(truly affected, |z| of the diagnosis) per channel x region x condition cell."""
    from fesnow.gap.model import bin_means, run_curves
    p = res["points"]
    ch, x, grp, reg = (np.array(p[k]) for k in ("channel", "x", "group", "region"))
    shift = hidden["info"].get("axis_shift", 0.0) if hidden["kind"] == "measurement" else 0.0
    gain = hidden["info"].get("force_gain", 1.0) if hidden["kind"] == "measurement" else 1.0
    truth = np.zeros(len(x))
    null = np.zeros(len(x))
    # group k is the generator's condition k (the export writes them in order; the tire tier's model has
    # one rolling stage, the default curve)
    for k, (run, nul) in enumerate(zip(g["runs"], g["null_runs"])):
        cr, cn = run_curves(run, raw), run_curves(nul, raw)
        for c in set(ch):
            s = (ch == c) & (grp == k)
            if not s.any():
                continue
            truth[s] = bin_means(*cr[c], x[s] - shift) * (gain if c in setup["gain_channels"] else 1.0)
            null[s] = bin_means(*cn[c], x[s] - shift)
    scale = {c: float(np.mean(np.abs(np.array(p["measured"])[ch == c]))) or 1.0 for c in set(ch)}
    out = []
    labels = res["conditions"]
    for r in res["regions"]:
        s = (ch == r["channel"]) & (reg == r["region"]) & (grp == labels.index(r["condition"]))
        d = abs(float(np.nanmean(truth[s] - null[s]))) / scale[r["channel"]]
        out.append((bool(d > CELL_AFFECTED), abs(float(r["z"]))))
    return out


def run_bench(tier: str, n_cases: int, seed: int, out, model=None, cache_root=None, progress: bool = True,
              workers: int = 1) -> dict:
    from tqdm import tqdm

    from fesnow.gap.diagnose import diagnose
    from fesnow.sweep.resolve import read_base_case
    model = Path(model or DEFAULT_MODEL.get(tier, BLOCK_MODEL))
    raw, _ = read_base_case(model)
    setup = gen.TIERS[tier]["setup"]
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    cache_root = Path(cache_root) if cache_root else out / "cache"
    rng = np.random.default_rng([seed, {"dev": 1, "validation": 2, "ci": 3, "tire": 4}[tier]])
    kinds = TIER_KINDS.get(tier)
    hiddens = []
    for i in range(n_cases):
        hidden = gen.draw_case(tier, rng, kinds[i % len(kinds)] if kinds else None)
        if tier == "ci" and hidden["kind"] == "effect":
            hidden["keys"] = {"effects.friction_velocity.drop": 0.6}
            hidden["info"] = {"friction_velocity": 0.6}
            hidden["truth"] = ["friction_velocity"]
        hiddens.append(hidden)
    if workers > 1:  # the generator's runs of all cases side by side first
        gen.prepare(model, tier, hiddens, cache_root / "generator", workers)
    cases, skipped = [], []  # skipped: cases whose generator run failed (no measured data)
    t0 = time.perf_counter()
    bar = tqdm(range(n_cases), desc=f"gap-bench {tier}", unit="case", disable=not progress)
    for i in bar:
        hidden = hiddens[i]
        d = out / "cases" / f"{i:03d}"
        d.mkdir(parents=True, exist_ok=True)
        tc = time.perf_counter()
        try:
            g = gen.run_generator(model, tier, hidden, d / "measured.csv", cache_root / "generator")
        except RuntimeError as e:  # no data to diagnose: reported, not scored
            skipped.append({"case": i, "kind": hidden["kind"], "info": hidden["info"],
                            "error": " ".join(str(e).split())[:400]})
            continue
        gen.write_truth(out / "truth" / f"{i:03d}.json", hidden, g)
        try:
            res = diagnose(d / "measured.csv", model, d / "diagnosis", effects=TIER_EFFECTS.get(tier, "all"),
                           budget=60, cache_root=cache_root / "model", progress=False, seed=i,
                           workers=workers)
        except CaseError as e:  # a failed diagnosis is scored as a wrong answer, never left out
            res = {"verdict": "error", "ranking": [], "shrinkage": {}, "runs_used": None, "regions": [],
                   "indistinguishable": [], "error": " ".join(str(e).split())[:400]}
        case = {"case": i, "kind": hidden["kind"], "truth": hidden["truth"], "verdict": res["verdict"],
                "ranking": res["ranking"], "shrinkage": res["shrinkage"], "runs_used": res["runs_used"],
                "strengths": {k: v for k, v in hidden["info"].items() if k in gen.EFFECT_STRENGTH_NAME},
                "info": hidden["info"], "noise_frac": hidden["noise_frac"], "cells": _cells(res, hidden, g, raw, setup) if res["regions"] else [],
                "error": res.get("error"),
                "indistinguishable": res["indistinguishable"], "wall_s": time.perf_counter() - tc}
        cases.append(case)
        bar.set_postfix_str(f"{hidden['kind']} -> {res['verdict']}")
        sc = score_cases(cases)
        atomic_write_json(out / "bench.json", {"tier": tier, "seed": seed, "model": str(model), **sc,
                                               "wall_s": time.perf_counter() - t0, "cases": cases,
                                               "generator_failed": skipped})
    sc = score_cases(cases)
    sc["summary"]["wall_s"] = time.perf_counter() - t0
    atomic_write_json(out / "bench.json", {"tier": tier, "seed": seed, "model": str(model), **sc,
                                           "wall_s": time.perf_counter() - t0, "cases": cases,
                                           "generator_failed": skipped})
    return sc


def main_summary(path) -> dict:
    return json.loads(Path(path).read_text())["summary"]
