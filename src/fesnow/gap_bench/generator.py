"""The hidden side of `fesnow gap-bench` (docs/gap.md, "Proving it blind"): makes "measured" data by
running fesnow with causes the diagnoser is not told: registry effects (one or two) at hidden strengths,
decoys (mis-set parameters that recalibration fixes; other numerics only; measurement artefacts) and
open-set causes that are not in the registry. The generator runs with other numerics than the model under
test (time step and snow mesh), adds Gaussian noise, and writes the CSV; its choices go to a truth file
the diagnoser never receives. ``fesnow.gap`` must not import this package (tests/test_gap_bench.py).
"""
from __future__ import annotations

import copy
import csv
import io
from pathlib import Path

import numpy as np

from fesnow.io.atomic import atomic_write_json, atomic_write_text

#: the block model's setup (cases/gap_tread_block.toml: safety factor 0.9, 5 mm snow, 10 mm coarse)
BLOCK = {
    "numerics": {"solver.safety_factor": 0.7, "mesh.include[1].coarse_m": 0.009},  # the generator's own
    "finer": {"mesh.include[1].fine_m": 0.004},  # the "numerics" decoy: a finer snow mesh on top
    # the model's measured-data conditions: (load N, speed m/s) -> its keys (normal load a -z force)
    "points": lambda c: {"stage.press.rigid[1].value": -c[0], "stage.drag.rigid[1].value": -c[0],
                         "stage.drag.rigid[2].value": c[1]},
    "decoys": {"mu": (["contact[0].friction.mu"], (0.24, 0.38)), "snow_E": (["materials.snow.E"], (7e6, 24e6))},
    "open_set": {
        "snow_poisson": {"materials.snow.nu": 0.05},  # a far more compressible snow skeleton
        "tread_stiffer": {"materials.tread.C10": 1.6e6, "materials.tread.C01": 0.14e6},  # a harder compound
        "cohesion_only": {"materials.snow.d": 75000.0},  # cohesion up without the cap (unlike sintering)
    },
    "x_name": "displacement_m", "axis_shift": (0.8e-3, 1.5e-3), "gain_channels": ("mu_apparent",),
}
#: the tire model's setup (cases/gap_tire.toml: time step limit 1e-5 s; its screen 0.7e-5 s)
TIRE = {
    "numerics": {"stage_defaults.dt_max_s": 0.85e-5},
    "finer": {"stage_defaults.dt_max_s": 0.6e-5},
    "points": lambda c: {"stage.roll_retracted.wheel.vertical_load_N": c[0]},
    "decoys": {"mu": (["contact.tread_snow.friction.mu", "contact.sidewall_snow.friction.mu"], (0.24, 0.38))},
    "open_set": {
        "snow_poisson": {"materials.snow.nu": 0.05},
        "tread_stiffer": {"materials.tread.C10": 1.6e6, "materials.tread.C01": 0.14e6},
    },
    "x_name": "slip", "axis_shift": (0.03, 0.06), "gain_channels": ("Fx_Fz", "DP_Fz", "RR_Fz", "My_Nm"),
}
#: per tier: the setup, the measured conditions, the hidden effects' strength ranges (lo, hi); the
#: validation tier uses other conditions and ranges than dev
_BLOCK_EFFECTS = {"friction_velocity": (0.3, 0.7), "friction_pressure": (0.3, 0.8), "snow_sintering": (0.5, 2.0),
                  "snow_rate_hardening": (1e-4, 5e-4), "rubber_viscoelasticity": (0.3, 0.6),
                  "snow_density_modulus": (2.0, 4.0)}
TIERS = {
    "dev": {"setup": BLOCK, "conditions": [(20.0, 1.0), (20.0, 1.6), (28.0, 1.0)], "effects": _BLOCK_EFFECTS},
    "ci": {"setup": BLOCK, "conditions": [(20.0, 1.0), (28.0, 1.0)], "effects": _BLOCK_EFFECTS},
    "validation": {"setup": BLOCK, "conditions": [(16.0, 1.2), (16.0, 1.8), (24.0, 1.2)],
                   "effects": {"friction_velocity": (0.2, 0.8), "friction_pressure": (0.2, 0.9),
                               "snow_sintering": (0.3, 3.0), "snow_rate_hardening": (5e-5, 8e-4),
                               "rubber_viscoelasticity": (0.2, 0.7), "snow_density_modulus": (1.5, 5.0)}},
    "tire": {"setup": TIRE, "conditions": [(4500.0,)],
             "effects": {"friction_velocity": (0.3, 0.7), "friction_pressure": (0.3, 0.8),
                         "snow_sintering": (0.5, 2.0)}},
}
EFFECT_STRENGTH_NAME = {"friction_velocity": "drop", "friction_pressure": "n", "snow_sintering": "b",
                        "snow_rate_hardening": "relaxation_time_s", "rubber_viscoelasticity": "g",
                        "snow_density_modulus": "n"}
KINDS = ("none", "effect", "two_effects", "recalibration", "numerics", "measurement", "open_set")
WEIGHTS = {"none": 0.12, "effect": 0.4, "two_effects": 0.08, "recalibration": 0.12, "numerics": 0.06,
           "measurement": 0.08, "open_set": 0.14}


def draw_case(tier: str, rng: np.random.Generator, kind: str | None = None) -> dict:
    """A hidden case: kind, the case keys that realize it, the expected verdict(s), noise level."""
    t = TIERS[tier]
    setup, eff = t["setup"], t["effects"]
    if kind is None:
        kind = str(rng.choice(KINDS, p=[WEIGHTS[k] for k in KINDS]))
    keys, truth, info = {}, [], {}
    if kind in ("effect", "two_effects"):
        names = list(rng.choice(sorted(eff), size=1 if kind == "effect" else 2, replace=False))
        for n in names:
            lo, hi = eff[n]
            s = float(np.exp(rng.uniform(np.log(lo), np.log(hi))))
            keys[f"effects.{n}.{EFFECT_STRENGTH_NAME[n]}"] = s
            info[n] = s
        truth = names
    elif kind == "recalibration":
        name = str(rng.choice(sorted(setup["decoys"])))
        ks, rng_ = setup["decoys"][name]
        v = float(rng_[int(rng.integers(2))])
        keys.update({k: v for k in ks})
        info[name] = v
        truth = ["recalibration"]
    elif kind == "open_set":
        n = str(rng.choice(sorted(setup["open_set"])))
        keys.update(setup["open_set"][n])
        info["cause"] = n
        truth = ["unexplained"]
    elif kind == "measurement":
        info = {"axis_shift": float(rng.choice([-1.0, 1.0]) * rng.uniform(*setup["axis_shift"])),
                "force_gain": float(rng.choice([0.85, 1.15]))}
        truth = ["measurement"]
    else:  # none, numerics: the generator's numerics only (the latter finer still)
        if kind == "numerics":
            keys.update(setup["finer"])
        truth = ["none", "numerical"] if kind == "numerics" else ["none"]
    return {"kind": kind, "keys": keys, "truth": truth, "info": info,
            "noise_frac": float(rng.uniform(0.02, 0.05) if tier != "validation" else rng.uniform(0.02, 0.07)),
            "noise_seed": int(rng.integers(2 ** 31))}


def condition_points(tier: str) -> list[dict]:
    """The generator's condition keys of the tier's model, one point per measured condition."""
    t = TIERS[tier]
    return [t["setup"]["points"](c) for c in t["conditions"]]


def generator_points(tier: str, hidden: dict) -> tuple[list[dict], list[dict]]:
    """(the hidden case's points, the same without the hidden cause) with the generator's numerics."""
    num = TIERS[tier]["setup"]["numerics"]
    cps = condition_points(tier)
    return [{**num, **c, **hidden["keys"]} for c in cps], [{**num, **c} for c in cps]


def prepare(model, tier: str, hiddens: list[dict], cache_dir, workers: int) -> None:
    """Run every hidden case's points (and the null points) in one sweep, side by side on ``workers``
    processes; :func:`run_generator` then finds them in the cache."""
    from fesnow.sweep.resolve import read_base_case
    from fesnow.sweep.runner import run_sweep
    raw, _ = read_base_case(model)
    pts = []
    for h in hiddens:
        a, b = generator_points(tier, h)
        pts += [p for p in a + b if p not in pts]
    run_sweep(raw, pts, cache_dir, workers=workers, threads=1, progress=False, title="gap-bench generator")


def run_generator(model, tier: str, hidden: dict, out_csv, cache_dir) -> dict:
    """Run the hidden case at the tier's conditions with the generator's numerics; write the CSV (with
    noise and artefacts). Returns {runs, null_runs} (run directories) for the scoring."""
    from fesnow.gap.export import export_runs
    from fesnow.sweep.resolve import read_base_case
    from fesnow.sweep.runner import run_sweep
    raw, _ = read_base_case(model)
    raw = copy.deepcopy(raw)  # its [gap] mapping lets the export name each run's conditions
    pts, null = generator_points(tier, hidden)
    res = run_sweep(raw, pts + null, cache_dir, workers=1, threads=1, progress=False, title="gap-bench generator")
    df = res.table
    bad = df[df["status"] != "completed"]
    if len(bad):
        raise RuntimeError(f"generator run failed: {bad.iloc[0]['error']}")
    dirs = [Path(cache_dir) / d for d in df["run_dir"]]
    runs, nulls = dirs[:len(pts)], dirs[len(pts):]
    tmp = Path(out_csv).with_suffix(".clean.csv")
    export_runs(runs, tmp, noise_frac=hidden["noise_frac"], seed=hidden["noise_seed"])
    text = tmp.read_text()
    tmp.unlink()
    if hidden["kind"] == "measurement":
        text = _artefacts(text, hidden["info"], TIERS[tier]["setup"])
    atomic_write_text(out_csv, text)
    return {"runs": [str(d) for d in runs], "null_runs": [str(d) for d in nulls]}


def _artefacts(text: str, info: dict, setup: dict) -> str:
    """A measurement artefact: the x axis shifted and the force channels' gain off."""
    rows = list(csv.DictReader(io.StringIO(text)))

    def f(r, i):
        if r["x_name"] == setup["x_name"]:
            r["x"] = repr(float(r["x"]) + info["axis_shift"])
        if r["channel"] in setup["gain_channels"]:
            r["value"] = repr(float(r["value"]) * info["force_gain"])
        return r
    return _write(rows, list(rows[0].keys()), f)


def _write(rows, cols, f) -> str:
    buf = io.StringIO()
    w = csv.DictWriter(buf, cols, lineterminator="\n")
    w.writeheader()
    for i, r in enumerate(rows):
        w.writerow(f(dict(r), i))
    return buf.getvalue()


def write_truth(path, hidden: dict, extra: dict) -> None:
    atomic_write_json(path, {**hidden, **extra})
