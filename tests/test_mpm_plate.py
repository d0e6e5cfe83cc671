"""Plate sinkage on material-point snow against the Lagrangian bed, and at two grid resolutions
(docs/mpm.md, "Plate sinkage"). Slow: about 2 min (MPM 1 mm), 5 min (MPM 0.75 mm) and 12 min
(Lagrangian 0.5 mm) on one core; run with -m slow."""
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
    """Pressure against sinkage from 0.5 to 2.9 mm: MPM (1 mm grid) within 5 % of the Lagrangian bed at
    0.5 mm; MPM at 1 and 0.75 mm within 5 % of each other (from 0.5 to 1.8 mm, where both ran)."""
    s_ref, p_ref = pressure_sinkage(tmp_path, "lag05", False, 0.0005)
    s1, p1 = pressure_sinkage(tmp_path, "mpm1", True, 0.001)
    s2, p2 = pressure_sinkage(tmp_path, "mpm075", True, 0.00075)
    grid = np.linspace(0.5e-3, 2.9e-3, 9)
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
