"""Reality checks of a tire-on-snow run (docs/tire_on_snow.md, "Checks against reality and the thesis").

    python postproc/tire_reality_checks.py runs/demo [--json out.json]

Prints: vertical stiffness, deflection, contact area, loaded/unloaded radius and r_e (load and free-rolling
stages); rut density and peak contact pressure after compaction and after each rolling stage against the
CRREL 95-7 envelope at the 95th percentile of the time-averaged footprint pressure (Richmond 1995: final density 0.50 Mg/m^3 for peak contact pressure <= 210 kPa, 0.55
above, 0.60 above 350 kPa, 0.65 above 700 kPa); sinkage; and, from the report's summary.json, the
non-studded coefficients per slip band and the studded/non-studded ratio against the thesis (about 1.17
at -50 % slip, up to 1.5 between 50 % and 100 %).
"""
from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

CRREL = ((210e3, 0.50), (350e3, 0.55), (700e3, 0.60), (np.inf, 0.65))  # (pressure up to, Mg/m^3)


def crrel_density(p_peak: float) -> float:
    """CRREL 95-7 final rut density (kg/m^3) for a peak contact pressure (Pa)."""
    for p, rho in CRREL:
        if p_peak <= p:
            return 1000.0 * rho
    return 650.0


def _last_frame(stage_dir: Path):
    import h5py
    frames = sorted((stage_dir / "fields_fields").glob("frame_*.h5"))
    if not frames:
        return None
    with h5py.File(frames[-1], "r") as f:
        return {k: np.asarray(f[k]) for k in ("cell/density", "point/contact_pressure") if k in f}


def snow_cells(run: Path) -> slice | None:
    from fesnow.case.load import build_model, load_case
    model = build_model(load_case(run / "case.toml"))
    off = 0
    for b in model.blocks:
        if b.law.name == "drucker_prager_cap":
            return slice(off, off + b.ne)
        off += b.ne
    return None


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("run")
    ap.add_argument("--json")
    a = ap.parse_args(argv)
    run = Path(a.run)
    info = json.loads((run / "run.json").read_text())
    out: dict = {}
    for s in info["stages"]:
        w = s.get("wheel") or {}
        if w.get("mode") == "load":
            out["load"] = {k: w.get(k) for k in ("Fz_end_N", "deflection_end_m", "contact_area_end_m2",
                                                  "loaded_radius_m", "unloaded_radius_m",
                                                  "vertical_stiffness_N_per_mm")}
        if w.get("mode") == "free_rolling":
            out["free_rolling"] = {k: w.get(k) for k in ("r_e_m", "r_e_spread", "mean_Fz_N", "mean_RR_Fz")}
    cells = snow_cells(run)
    rho0 = 200.0
    for s in info["stages"]:
        w = s.get("wheel") or {}
        if w.get("mode") not in ("press", "sweep", "steady_slip") or s.get("status") != "completed":
            continue
        fr = _last_frame(run / "stages" / s["name"])
        if fr is None or cells is None:
            continue
        rho = fr["cell/density"][cells]
        rut = rho[rho > 1.05 * rho0]
        fp = run / "stages" / s["name"] / "footprint.npz"  # cell-averaged (5 mm cells): the nodal field
        if not fp.exists():                                # is force over tributary area, spiky at studs
            continue
        with np.load(fp) as z:
            pc = z["pressure_pa"][z["pressure_pa"] > 1e3]
            p_peak = float(np.percentile(pc, 95)) if pc.size else 0.0  # the stud cells stand far out
        from fesnow.io.history import read_history
        t = read_history(run / "stages" / s["name"] / "traction.h5")
        sink = t["sinkage_m"][np.isfinite(t["sinkage_m"])]
        out[s["name"]] = {"rut_density_max": float(rho.max()), "rut_density_mean": float(rut.mean()) if rut.size else None,
                          "rut_elements": int(rut.size), "footprint_pressure_p95_kPa": p_peak / 1e3,
                          "crrel_final_density": crrel_density(p_peak),
                          "sinkage_end_m": float(sink[-1]) if sink.size else None,
                          "sinkage_mean_m": float(sink.mean()) if sink.size else None,
                          "eroded_mass_kg": (s.get("health") or {}).get("eroded_mass_kg")}
    rep = run / "report" / "summary.json"
    if rep.exists():
        sm = json.loads(rep.read_text())
        out["report"] = {"series": sm.get("series"), "pairs": sm.get("pairs")}
    text = json.dumps(out, indent=1, default=float)
    print(text)
    if a.json:
        Path(a.json).write_text(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
