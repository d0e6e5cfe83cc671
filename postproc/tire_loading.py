"""Run the road stages of a tire case (seat, inflate, load, and free_roll with --free-roll) and print the
vertical stiffness, deflection, contact area, the inflated radius and r_e; ``--belt-scale`` and
``--sidewall-scale`` multiply the rebar areas of the belt and side-wall sections (the calibration of
docs/tire_on_snow.md).

    python postproc/tire_loading.py cases/tire_on_snow.toml --out runs/loading [--belt-scale 4] [--free-roll]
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
    ap.add_argument("--belt-scale", type=float, default=1.0, help="factor on the belt's rebar areas")
    ap.add_argument("--sidewall-scale", type=float, default=1.0, help="factor on the side walls' rebar areas")
    ap.add_argument("--free-roll", action="store_true", help="also the free-rolling stage (r_e)")
    a = ap.parse_args(argv)
    case = load_case(a.case)
    keep = ("seat", "inflate", "load") + (("free_roll",) if a.free_roll else ())
    case.data["stage"] = [s for s in case.data["stage"] if s["name"] in keep]
    for p in case.data["part"]:
        f = {"belt": a.belt_scale, "sidewall": a.sidewall_scale}.get(p["name"], 1.0)
        for layer in (p.get("section") or {}).get("rebar", []):
            layer["area_m2"] *= f
    runner = StageRunner(case, a.out, progress=False)
    res = runner.run()
    out = {"belt_scale": a.belt_scale, "sidewall_scale": a.sidewall_scale}
    for r in res:
        out[r.name] = {"steps": r.steps, "wall_s": round(r.wall_s, 1), "criterion": r.criterion, **r.wheel}
    print(json.dumps(out, indent=1, default=float))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
