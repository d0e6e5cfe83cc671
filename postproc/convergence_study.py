"""Sensitivity of the thesis sweep to the numerics (docs/tire_on_snow.md, "Convergence study").

Runs the studs-retracted sweep of a tire case (seat, inflate, compaction, roll_retracted) for a baseline
and variants — time-step safety factor 0.6, mass-scaling target 6 µs, snow elements 15 mm or 25 mm, 90 tire segments
around, bed width 0.6 m, soft contact penalty 0.3 — with the same
r_e, and prints the band means of Fx/Fz, DP/Fz and RR/Fz and the sinkage, each variant against the baseline.

    python postproc/convergence_study.py cases/tire_on_snow.toml --out runs/convergence --r-e 0.3695 \
        [--only baseline,dt]
"""
from __future__ import annotations

import argparse
import copy
import json
from pathlib import Path

import numpy as np

BANDS = ((-1.0, -0.5), (-0.5, 0.0), (0.0, 0.5), (0.5, 1.0))
KEEP = ("seat", "inflate", "compaction", "roll_retracted")


def _variants():
    def dt(d):
        d["solver"]["safety_factor"] = 0.6

    def mass(d):
        for st in d["stage"]:
            if st.get("mass_scaling"):
                st["mass_scaling"]["target_dt_s"] = 6e-6

    def mesh(d):
        d["mesh"]["include"][0]["fine_m"] = 0.015

    def mesh25(d):
        d["mesh"]["include"][0]["fine_m"] = 0.025

    def tire90(d):
        d["mesh"]["circumferential_segments"] = 90

    def bed(d):
        d["mesh"]["include"][0]["width_m"] = 0.6

    def penalty(d):
        for c in d["contact"]:
            if c["name"] in ("tread_snow", "studs_snow"):
                c["soft_scale"] = 0.3
    return {"baseline": None, "dt": dt, "mass_scaling": mass, "snow_mesh": mesh, "snow_mesh_25": mesh25,
            "tire_mesh_90": tire90, "bed_width": bed, "penalty": penalty}


def band_means(t: dict) -> dict:
    s = t["slip"]
    out = {}
    for lo, hi in BANDS:
        sel = (s >= lo) & ((s < hi) if hi < 1 else (s <= hi)) & np.isfinite(t["Fx_Fz"])
        for k in ("Fx_Fz", "DP_Fz", "RR_Fz"):
            out[f"{k}[{lo:+.1f},{hi:+.1f})"] = float(np.mean(t[k][sel])) if sel.any() else float("nan")
    out["sinkage_end_m"] = float(t["sinkage_m"][np.isfinite(t["sinkage_m"])][-1])
    return out


def main(argv=None) -> int:
    from fesnow.case.load import load_case, validate_case
    from fesnow.explicit.stages import StageRunner
    from fesnow.io.history import read_history
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("case")
    ap.add_argument("--out", required=True)
    ap.add_argument("--r-e", type=float, required=True, help="effective rolling radius for every variant (m)")
    ap.add_argument("--only", default=None, help="comma-separated variant names")
    a = ap.parse_args(argv)
    base = load_case(a.case)
    raw = copy.deepcopy(base.data)
    raw["stage"] = [s for s in raw["stage"] if s["name"] in KEEP]
    raw["wheel"]["r_e_m"] = a.r_e
    results = {}
    names = a.only.split(",") if a.only else list(_variants())
    for name in names:
        d = copy.deepcopy(raw)
        f = _variants()[name]
        if f:
            f(d)
        case = validate_case(d, base.path)
        out = Path(a.out) / name
        runner = StageRunner(case, out, progress=False)
        try:
            res = runner.run()
        except Exception as e:  # noqa: BLE001 - a variant that stops is a result too
            results[name] = {"failed": str(e)}
            print(name, "failed:", e, flush=True)
            continue
        t = read_history(out / "stages" / "roll_retracted" / "traction.h5")
        results[name] = {"elements": sum(b.ne for b in runner.model.blocks),
                         "steps": sum(r.steps for r in res), "wall_s": round(sum(r.wall_s for r in res), 1),
                         **band_means(t)}
        print(name, json.dumps(results[name]), flush=True)
    (Path(a.out) / "summary.json").write_text(json.dumps(results, indent=1))
    ok = [r for r in results.values() if "failed" not in r]
    keys = [k for k in (ok[0] if ok else {}) if "[" in k or k.startswith("sinkage")]
    print("| variant | " + " | ".join(keys) + " |")
    print("|---" * (len(keys) + 1) + "|")
    for n, r in results.items():
        cells = [f"{r[k]:.3f}" for k in keys] if "failed" not in r else [r["failed"][:60]] + [""] * (len(keys) - 1)
        print(f"| {n} | " + " | ".join(cells) + " |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
