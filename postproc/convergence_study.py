"""Sensitivity of the thesis sweep to the numerics (docs/tire_on_snow.md, "Convergence study").

Runs the studs-retracted sweep of a tire case (seat, inflate, compaction, roll_retracted: the compaction
restarts from inflate, so load and free_roll are left out and r_e is given) for a baseline and variants —
solver safety factor 0.6, the step cap dt_max_s 0.6 x, soft penalty 0.3 on every snow pair, snow elements
25 mm or 15 mm (the latter also with either smaller step or the penalty 0.3), 90 tire segments around, bed
0.8 m wide — with the same r_e, and prints the band means of H/Fz (``Fx_Fz``), DP/Fz, RR/Fz and the
friction part over Fz, the sinkage at the end, elements, steps and wall time. Results are merged into
``<out>/summary.json``, so variants can run one at a time.

    python postproc/convergence_study.py cases/tire_on_snow.toml --out runs/convergence --r-e 0.3567 \
        [--only baseline,dt]
"""
from __future__ import annotations

import argparse
import copy
import json
from pathlib import Path

import numpy as np

BANDS = ((-1.0, -0.5), (-0.5, 0.0), (0.0, 0.5), (0.5, 1.0))  # the last band closed: [0.5, 1]
CHANNELS = ("Fx_Fz", "DP_Fz", "RR_Fz", "Fx_friction_Fz")      # H/Fz, DP/Fz, RR/Fz, friction part/Fz
SWEEP = "roll_retracted"
KEEP = ("seat", "inflate", "compaction", SWEEP)                # the sweep's restart chain
SNOW_PAIRS = ("tread_snow", "sidewall_snow", "studs_snow")


def _snow_bed(d):
    return next(m for m in d["mesh"]["include"] if m.get("generator") == "snow_bed")


def _variants():
    def dt(d):  # the stable step, 1.15e-5 s at 0.9, becomes about 7.6e-6 s, under the cap 1e-5 s
        d["solver"]["safety_factor"] = 0.6

    def dt_max(d):  # the case has no mass scaling: the step itself 0.6 x (the cap dt_max_s)
        for st in d["stage"]:
            if st.get("dt_max_s"):
                st["dt_max_s"] = 0.6 * st["dt_max_s"]

    def penalty(d):
        for c in d["contact"]:
            if c["name"] in SNOW_PAIRS:
                c["soft_scale"] = 0.3

    def mesh(d):
        _snow_bed(d)["fine_m"] = 0.015

    def mesh25(d):
        _snow_bed(d)["fine_m"] = 0.025

    def tire90(d):
        d["mesh"]["circumferential_segments"] = 90

    def bed(d):
        _snow_bed(d)["width_m"] = 0.8
    return {"baseline": None, "dt": dt, "penalty": penalty, "snow_mesh_25": mesh25,
            "tire_mesh_90": tire90, "snow_mesh": mesh, "bed_width": bed, "dt_max": dt_max,
            "snow_mesh_dt": lambda d: (mesh(d), dt(d)), "snow_mesh_dt_max": lambda d: (mesh(d), dt_max(d)),
            "snow_mesh_penalty": lambda d: (mesh(d), penalty(d))}


def band_means(t: dict) -> dict:
    """Mean of each channel over the samples with finite values in each slip band, and the last finite
    sinkage."""
    s = np.asarray(t["slip"], dtype=float)
    out = {}
    for lo, hi in BANDS:
        inband = (s >= lo) & ((s < hi) if hi < 1 else (s <= hi))
        for k in CHANNELS:
            v = np.asarray(t[k], dtype=float)
            sel = inband & np.isfinite(v)
            out[f"{k}[{lo:+.1f},{hi:+.1f})"] = float(np.mean(v[sel])) if sel.any() else float("nan")
    z = np.asarray(t["sinkage_m"], dtype=float)
    out["sinkage_end_m"] = float(z[np.isfinite(z)][-1]) if np.isfinite(z).any() else float("nan")
    return out


def study_case(path: str, r_e: float) -> dict:
    """The raw case reduced to the sweep's stages, with r_e fixed."""
    from fesnow.build import load_case
    base = load_case(path)
    raw = copy.deepcopy(base.data)
    raw["stage"] = [s for s in raw["stage"] if s["name"] in KEEP]
    raw["wheel"]["r_e_m"] = r_e
    return raw, base.path


def main(argv=None) -> int:
    from fesnow.build import validate_case
    from fesnow.io.history import read_history
    from fesnow.run.stages import StageRunner
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("case")
    ap.add_argument("--out", required=True)
    ap.add_argument("--r-e", type=float, required=True, help="effective rolling radius for every variant (m)")
    ap.add_argument("--only", default=None, help="comma-separated variant names")
    a = ap.parse_args(argv)
    raw, path = study_case(a.case, a.r_e)
    summary = Path(a.out) / "summary.json"
    results = json.loads(summary.read_text()) if summary.exists() else {}
    names = a.only.split(",") if a.only else list(_variants())
    for name in names:
        d = copy.deepcopy(raw)
        f = _variants()[name]
        if f:
            f(d)
        case = validate_case(d, path)
        out = Path(a.out) / name
        runner = StageRunner(case, out, progress=False)
        elements = sum(b.ne for b in runner.model.blocks)
        try:
            res = runner.run()
        except Exception as e:  # noqa: BLE001 - a variant that stops is a result too
            res = runner.results
            results[name] = {"failed": f"{type(e).__name__}: {e}", "elements": elements,
                             "stages": {r.name: r.status for r in res}}
            print(name, "failed:", e, flush=True)
        else:
            t = read_history(out / "stages" / SWEEP / "traction.h5")
            sw = next(r for r in res if r.name == SWEEP)
            results[name] = {"elements": elements, "steps": int(sum(r.steps for r in res)),
                             "sweep_steps": int(sw.steps), "dt_s": [float(sw.dt_min), float(sw.dt_max)],
                             "wall_s": round(sum(r.wall_s for r in res), 1),
                             "stage_wall_s": {r.name: round(r.wall_s, 1) for r in res},
                             "max_penetration_m": sw.health.get("max_penetration_m"),
                             "max_penetration_pair": sw.health.get("max_penetration_pair"),
                             **band_means(t)}
            print(name, json.dumps(results[name]), flush=True)
        summary.parent.mkdir(parents=True, exist_ok=True)
        summary.write_text(json.dumps(results, indent=1))
    ok = [r for r in results.values() if "failed" not in r]
    keys = [k for k in (ok[0] if ok else {}) if "[" in k or k.startswith("sinkage")]
    print("| variant | elements | steps | wall_s | " + " | ".join(keys) + " |")
    print("|---" * (len(keys) + 4) + "|")
    for n, r in results.items():
        cells = ([f"{r[k]:.3f}" for k in keys] if "failed" not in r
                 else [r["failed"][:80]] + [""] * (len(keys) - 1))
        print(f"| {n} | {r.get('elements', '')} | {r.get('steps', '')} | {r.get('wall_s', '')} | "
              + " | ".join(cells) + " |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
