"""Material-point snow against the Lagrangian bed (docs/mpm.md): plate sinkage at two grid resolutions
(about 2 min for MPM 1 mm, 5 min for MPM 0.75 mm, 12 min for the Lagrangian 0.5 mm bed on one core) and a
rigid wheel rolled free (about 8 min). Slow: run with -m slow."""
from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from fesnow.build import load_case
from fesnow.run.stages import StageRunner

from conftest import write_case

pytestmark = [pytest.mark.slow, pytest.mark.usefixtures("one_thread")]

L, D, HALF = 0.012, 0.010, 0.005  # quarter bed (m), plate half-width (m)


def plate_case(mpm: bool, h: float, sink=0.003, speed=0.3) -> dict:
    """Quarter model (symmetry planes x = 0, y = 0): a rigid rough (mu 0.3) 10 x 10 mm plate pressed
    ``sink`` into a 12 x 12 x 10 mm bed of the thesis snow; slip walls, stuck floor."""
    dur = sink / speed
    part = {"name": "snow", "material": "snow"}
    bcs = [{"set": "zmin", "dof": ["x", "y", "z"], "type": "fixed"},
           {"set": "xmin", "dof": "x", "type": "fixed"}, {"set": "xmax", "dof": "x", "type": "fixed"},
           {"set": "ymin", "dof": "y", "type": "fixed"}, {"set": "ymax", "dof": "y", "type": "fixed"}]
    if mpm:
        part.update(formulation="MPM", mpm={"cell_m": h, "walls": {"z-": "stick"}})
        bcs = []
    contact = {"name": "plate_snow", "slave": "snow", "master": "plate", "friction": {"law": "coulomb", "mu": 0.3}}
    if mpm:
        contact.update(penalty_scale=1.0, stability_cap=2.0)
    return {
        "schema_version": 1, "title": "plate sinkage, quarter model",
        "mesh": {"generator": "box", "size_m": [L, L, D], "divisions": [round(L / h), round(L / h), round(D / h)]},
        "materials": {"snow": {"law": "drucker_prager_cap", "preset": "thesis_fresh_snow"}},
        "part": [part],
        "rigid_body": [{"name": "plate", "reference_m": [0.0, 0.0, D], "mass_kg": 0.01, "inertia_kgm2": [1e-6] * 3,
                        "grid": {"origin_m": [0.0, 0.0, D], "size_m": [HALF, HALF], "divisions": [10, 10],
                                 "normal": "-z"}}],
        "contact": [contact],
        "amplitudes": {"ramp": {"type": "ramp", "t1_s": dur}},
        "stage": [{"name": "press", "duration_s": dur, "bc": bcs,
                   "rigid": [{"body": "plate", "dof": ["x", "y", "z", "rx", "ry", "rz"], "type": "fixed"},
                             {"body": "plate", "dof": "z", "type": "displacement", "value": -sink,
                              "amplitude": "ramp"}],
                   "output": {"history_points": 60, "field_frames": 2}}],
    }


def pressure_sinkage(tmp_path, name, mpm, h):
    run = tmp_path / name
    StageRunner(load_case(write_case(tmp_path / f"{name}.toml", plate_case(mpm, h))), run, progress=False).run()
    d = pd.read_csv(run / "stages" / "press" / "history.csv")
    return -d["RB_plate_U_z"].to_numpy(), -d["C_plate_snow_Fn_z"].to_numpy() / HALF ** 2


def test_mpm_plate_sinkage_matches_the_fine_lagrangian_bed_and_converges(tmp_path):
    """Pressure against sinkage from 0.6 to 2.9 mm: MPM (1 mm grid) within 5 % of the Lagrangian bed at
    0.5 mm (measured: 4.7 % at 0.6 mm, under 2 % beyond 1.4 mm); MPM at 1 and 0.75 mm within 5 % of each
    other (measured 3.9 %). In the first 0.5 mm the contact's onset differs (MPM up to 9 % above)."""
    s_ref, p_ref = pressure_sinkage(tmp_path, "lag05", False, 0.0005)
    s1, p1 = pressure_sinkage(tmp_path, "mpm1", True, 0.001)
    s2, p2 = pressure_sinkage(tmp_path, "mpm075", True, 0.00075)
    grid = np.linspace(0.6e-3, 2.9e-3, 9)
    ref = np.interp(grid, s_ref, p_ref)
    a = np.interp(grid, s1, p1)
    b = np.interp(grid, s2, p2)
    dev_lag = np.abs(a / ref - 1.0)
    dev_res = np.abs(b / a - 1.0)
    print("sinkage mm:", np.round(grid * 1e3, 2))
    print("MPM 1 mm / Lagrangian 0.5 mm - 1:", np.round(dev_lag, 3))
    print("MPM 0.75 / MPM 1 mm - 1:", np.round(dev_res, 3))
    assert dev_lag.max() < 0.05
    assert dev_res.max() < 0.05


def _wheel(tmp_path, mpm: bool, h: float) -> dict:
    """The smooth rigid wheel of tests/test_traction_physics.py rolled free (200 N, 1 m/s) on its cap-snow
    strip, the bed as C3D8R (``snow_bed``, h) or as material points (h grid, the same box)."""
    import test_traction_physics as tp
    from fesnow.build import validate_case
    from fesnow.io.history import read_history
    tmp_path.mkdir(parents=True, exist_ok=True)
    raw = tp.raw_case(tmp_path, cleats=False, slip=None, width=0.06)  # the 60 mm strip these figures are of
    if mpm:
        inc = raw["mesh"]["include"]
        raw["mesh"] = {"generator": "box", "size_m": [0.55, 0.06, 0.06], "origin_m": [-0.275, -0.03, -0.06],
                       "divisions": [round(0.55 / h), max(1, round(0.06 / h)), round(0.06 / h)], "include": inc}
        raw["part"] = [{"name": "snow", "elements": "all", "material": "snow", "formulation": "MPM",
                        "mpm": {"cell_m": h, "walls": {"z-": "stick"}}}]
        raw["contact"][0].update(slave="snow", penalty_scale=1.0, stability_cap=2.0)
        raw["stage"][0]["bc"] = []
    else:
        raw["mesh"].update(fine_m=h, coarse_m=h)
    res = StageRunner(validate_case(raw), tmp_path / "run", progress=False).run()
    tr = read_history(tmp_path / "run" / "stages" / "roll" / "traction.h5")
    sel = tr["time_s"] >= res[0].wheel["measure_window_s"][0]
    return {k: float(np.mean(tr[k][sel])) for k in ("Fz_N", "RR_Fz", "DP_Fz", "sinkage_m")}


def test_rigid_wheel_rolled_on_mpm_snow_against_the_lagrangian_bed(tmp_path):
    """Free rolling at 200 N: the rut depth and the motion resistance RR/Fz on material points (10 mm
    grid) within 3 % and 8 % of the Lagrangian bed at 10 mm (measured: 0.7 % and 6.0 %; at 7.5 mm both
    0.0 % and 4.7 %, and MPM 10 -> 7.5 mm moves them 2.8 % and 2.0 %, docs/mpm.md)."""
    lag = _wheel(tmp_path / "lag", False, 0.01)
    mpm = _wheel(tmp_path / "mpm", True, 0.01)
    print("Lagrangian", lag, "\nMPM", mpm)
    assert mpm["Fz_N"] == pytest.approx(200.0, rel=0.05)
    assert mpm["sinkage_m"] == pytest.approx(lag["sinkage_m"], rel=0.03)
    assert mpm["RR_Fz"] == pytest.approx(lag["RR_Fz"], rel=0.08)
