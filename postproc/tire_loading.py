"""Run the road stages of a tire case (seat, inflate, load, and free_roll with --free-roll) and print the
vertical stiffness, deflection, contact area and r_e; ``--rebar-scale`` multiplies every rebar area (the
calibration of docs/tire_on_snow.md).

    python postproc/tire_loading.py cases/tire_on_snow.toml --out runs/loading [--rebar-scale 4] [--free-roll]
"""
from __future__ import annotations

import argparse
import json


def main(argv=None) -> int:
    from fesnow.case.load import load_case
    from fesnow.explicit.stages import StageRunner
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("case")
    ap.add_argument("--out", required=True)
    ap.add_argument("--rebar-scale", type=float, default=1.0)
    ap.add_argument("--free-roll", action="store_true", help="also the free-rolling stage (r_e)")
    a = ap.parse_args(argv)
    case = load_case(a.case)
    keep = ("seat", "inflate", "load") + (("free_roll",) if a.free_roll else ())
    case.data["stage"] = [s for s in case.data["stage"] if s["name"] in keep]
    for p in case.data["part"]:
        for layer in (p.get("section") or {}).get("rebar", []):
            layer["area_m2"] *= a.rebar_scale
    runner = StageRunner(case, a.out, progress=False)
    res = runner.run()
    out = {"rebar_scale": a.rebar_scale}
    for r in res:
        out[r.name] = {"steps": r.steps, "wall_s": round(r.wall_s, 1), "criterion": r.criterion, **r.wheel}
    print(json.dumps(out, indent=1, default=float))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
