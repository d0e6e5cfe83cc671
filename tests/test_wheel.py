"""The wheel protocol (fesnow.wheel): axle drives per mode, the records a rolling stage writes, the bed
length check, and the case-file validation of [wheel] / [stage.wheel]."""
from __future__ import annotations

import copy
import csv
import math

import numpy as np
import pytest

from fesnow.case.errors import CaseError
from fesnow.build import build_model, validate_case
from fesnow.traction import TRACTION_COLUMNS, slip_ratio
from fesnow.wheel.program import steady_omega
from fesnow.wheel.travel import check_bed_length, stage_travel


@pytest.mark.parametrize("s", [-0.95, -0.5, -0.1, 0.0, 0.1, 0.5, 0.9])
def test_steady_omega_gives_the_slip_back(s):
    """omega from the slip ratio and r_e reproduces s through the report's slip formula (1e-12)."""
    V, r = 2.5, 0.36
    assert slip_ratio(V, steady_omega(V, s, r), r) == pytest.approx(s, abs=1e-12)


def _stage(name, mode, T, **w):
    st = {"name": name, "kind": "dynamic", "duration_s": T, "gravity_mps2": [0.0, 0.0, -9.81],
          "pressure": [{"surface": "inner_liner", "value_pa": 200e3}],
          "rigid": [{"body": "road", "dof": ["x", "y", "z", "rx", "ry", "rz"], "type": "fixed"}],
          "wheel": {"mode": mode, **w}, "output": {"history_points": 6, "field_frames": 1}}
    return st


def _tire_case(stages, **over):
    """A small road-only tire case: 24 segments, no studs, no snow."""
    raw = {
        "schema_version": 1,
        "mesh": {"generator": "tire", "preset": "coarse", "studs": False, "circumferential_segments": 24},
        "materials": {"tread": {"law": "neo_hookean", "preset": "tread"},
                      "rim_strip": {"law": "neo_hookean", "preset": "rim_strip"},
                      "bead": {"law": "linear_elastic", "preset": "bead"},
                      "rubber": {"law": "neo_hookean", "preset": "side_wall"},
                      "cord": {"law": "linear_elastic", "E": 5.0e9, "nu": 0.35, "density": 3500.0}},
        "part": [{"name": "tread", "elements": "tread", "material": "tread"},
                 {"name": "rim_strip", "elements": "rim_strip", "material": "rim_strip"},
                 {"name": "bead", "elements": "bead", "material": "bead"},
                 *[{"name": n, "elements": n, "material": "rubber", "formulation": "S4R",
                    "section": {"thickness_m": t, "points": 3,
                                "frame": {"rule": "cylindrical", "axis": [0.0, 1.0, 0.0]},
                                "rebar": [{"name": "ply", "material": "cord", "area_m2": 1e-6,
                                           "spacing_m": 1.2e-3, "angle_deg": 90.0}]}}
                   for n, t in (("belt", 0.002), ("sidewall", 0.005))]],
        "rigid_body": [{"name": "wheel", "reference_m": [0.0, 0.0, 0.0], "surface": "rim_seat", "part": "bead",
                        "mass_kg": 8.8, "inertia_kgm2": [0.2, 0.35, 0.2]},
                       {"name": "road", "reference_m": [0.0, 0.0, -0.3794],
                        "shape": [{"type": "plane", "point_m": [0.0, 0.0, -0.3794], "normal": [0.0, 0.0, 1.0]}]}],
        "tie": [{"name": "belt_tread", "slave": "belt", "master": "tread_inner"},
                {"name": "sidewall_bead", "slave": "sidewall", "master": "bead_top", "method": "node",
                 "rotations": False}],
        "contact": [{"name": "tread_road", "slave": "tread_outer", "master": "road",
                     "friction": {"preset": "tread_road"}}],
        "wheel": {"body": "wheel", "tire_parts": ["tread", "rim_strip", "bead", "belt", "sidewall"],
                  "ground_contacts": ["tread_road"]},
        "stage": stages,
        "solver": {"energy_error_limit": 0.5},
    }
    raw.update(over)
    return raw


def test_wheel_validation_names_the_key():
    """Every wrong reference stops with the dotted key and the value."""
    base = _tire_case([_stage("hold", "hold", 1e-3)])
    bad = copy.deepcopy(base)
    bad["wheel"]["body"] = "rimm"
    with pytest.raises(CaseError, match=r"wheel.body = 'rimm'"):
        validate_case(bad)
    bad = copy.deepcopy(base)
    bad["wheel"]["ground_contacts"] = ["tread_snow"]
    with pytest.raises(CaseError, match=r"wheel.ground_contacts: 'tread_snow'"):
        validate_case(bad)
    bad = copy.deepcopy(base)
    del bad["wheel"]
    with pytest.raises(CaseError, match=r"stage\[0\].wheel: needs a top-level \[wheel\]"):
        validate_case(bad)
    bad = copy.deepcopy(base)
    bad["stage"][0]["rigid"].append({"body": "wheel", "dof": "x", "type": "fixed"})
    with pytest.raises(CaseError, match=r"stage\[0\].rigid\[1\].body = 'wheel'"):
        validate_case(bad)
    bad = copy.deepcopy(base)
    bad["stage"][0]["wheel"] = {"mode": "sweep", "speed_mps": 3.0, "omega_radps": [0.0, 1.0]}
    with pytest.raises(CaseError, match=r"stage\[0\].wheel.speed_mps = 3.0: mode 'sweep' needs"):
        validate_case(bad)
    bad["stage"][0]["wheel"] = {"mode": "steady_slip", "speed_mps": 3.0, "slip": 1.0}
    with pytest.raises(CaseError, match=r"stage\[0\].wheel.slip = 1.0"):
        validate_case(bad)


def test_stage_travel():
    assert stage_travel({"duration_s": 0.09, "wheel": {"mode": "sweep", "speed_mps": [13.3, 0.0],
                                                      "omega_radps": [0, 42]}}) == pytest.approx(0.5985)
    assert stage_travel({"duration_s": 0.2, "wheel": {"mode": "steady_slip", "speed_mps": 2.0, "slip": 0.1,
                                                     "ramp_s": 0.02}}) == pytest.approx(0.38)
    assert stage_travel({"duration_s": 0.2, "wheel": {"mode": "hold"}}) == 0.0


def test_bed_length_check_refuses_an_overrun():
    """A 1 m bed starting under the wheel: the thesis sweep of 90 ms fits (0.599 m), 150 ms does not."""
    bed = {"name": "snow", "generator": "snow_bed", "length_m": 1.0, "width_m": 0.4, "depth_m": 0.1,
           "band_width_m": 0.2, "fine_m": 0.05, "coarse_m": 0.1, "fine_depth_m": 0.05,
           "offset_m": [0.3, 0.0, -0.3794]}
    sweep = _stage("roll", "sweep", 0.09, speed_mps=[13.3, 0.0], omega_radps=[0.0, 42.0])
    press = _stage("press", "press", 0.01, displacement_m=-0.06)
    raw = _tire_case([press, sweep])
    raw["mesh"]["include"] = [bed]
    raw["materials"]["snow"] = {"law": "drucker_prager_cap", "preset": "thesis_fresh_snow"}
    raw["part"].append({"name": "snow", "elements": "snow", "material": "snow"})
    raw["wheel"]["snow_surface_z_m"] = -0.3794
    case = validate_case(raw)
    model = build_model(case)
    lines = check_bed_length(case, model)
    assert "travel 0.599 m" in lines[0]
    raw["stage"][1]["duration_s"] = 0.15
    case = validate_case(raw)
    with pytest.raises(CaseError, match=r"stage\[1\] \('roll'\): the wheel travels 0.998 m"):
        check_bed_length(case, model)
    # steady slip over the same bed: driving may use the bed up to the contact's edge, braking keeps the
    # bow wave's reach (BOW_WAVE_M) more
    from fesnow.wheel.travel import BOW_WAVE_M
    usable = float(lines[0].split("usable bed ahead ")[1].split(" m")[0])
    for slip, fits in ((0.2, True), (-0.2, False)):
        raw["stage"][1] = _stage("roll", "steady_slip", 0.0, speed_mps=2.0, slip=slip, ramp_s=0.02)
        raw["stage"][1]["duration_s"] = (usable - 0.5 * BOW_WAVE_M) / 2.0 + 0.01
        case = validate_case(raw)
        if fits:
            assert "bow wave" not in check_bed_length(case, model)[0]
        else:
            with pytest.raises(CaseError, match="braking bow wave 0.15 m"):
                check_bed_length(case, model)


def test_mesh_include_renames_and_offsets():
    """[[mesh.include]]: the included bed's sets are '<name>_<set>', its elements '<name>', moved by offset_m."""
    raw = {"schema_version": 1,
           "mesh": {"generator": "box", "size_m": [0.1, 0.1, 0.1], "divisions": [2, 2, 2],
                    "include": [{"name": "bed", "generator": "box", "size_m": [0.2, 0.1, 0.05],
                                 "divisions": [4, 2, 1], "offset_m": [1.0, 0.0, -0.05]}]},
           "materials": {"r": {"law": "neo_hookean", "preset": "tread"}},
           "part": [{"name": "a", "elements": "all", "material": "r"}],
           "stage": [{"name": "s", "duration_s": 1e-4}]}
    from fesnow.build import build_mesh
    m = build_mesh(validate_case(raw))
    assert len(m.conn) == 8 + 8 and len(m.X) == 27 + 30
    assert np.array_equal(m.element_sets["bed"], np.arange(8, 16))
    top = m.X[m.node_sets["bed_zmax"]]
    assert np.allclose(top[:, 2], 0.0) and top[:, 0].min() == pytest.approx(1.0)
    assert "bed_zmax" in m.surfaces and m.surfaces["bed_zmax"].min() >= 27
    raw["mesh"]["include"][0]["name"] = "zmax"
    with pytest.raises(CaseError, match="mesh.include name = 'zmax'"):
        build_mesh(validate_case(raw))


def _read_csv(path):
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    return rows[0].keys(), {k: np.array([float(r[k]) for r in rows]) for k in rows[0]}


def test_staged_tire_on_road_writes_the_wheel_records(tmp_path):
    """Inflate, load (quasi-static) and a short sweep of a small tire on a rigid road: loading.csv and
    traction.csv carry the named columns; the channels from the contact forces agree with the axle's
    momentum balances (DP and M_c from independent paths), the slip column is the slip formula of V, omega
    and r_e, the ground carries the load within 25 % at the end of the short load stage, and the run's
    summary holds the loaded radius."""
    from fesnow.run.stages import StageRunner
    inflate = _stage("inflate", "hold", 4e-3)
    inflate["kind"] = "quasi_static"
    inflate["pressure"][0]["amplitude"] = "ramp"
    load = _stage("load", "load", 6e-3, vertical_load_N=3000.0, load_amplitude="ramp",
                  vertical_damping_Ns_per_m=3000.0)
    load["kind"] = "quasi_static"
    load["relaxation"] = {"ke_ratio": 1e-2, "residual": 5e-2}
    for st in (inflate, load):  # short stages of a small test: they need not converge
        st["allow_unconverged"] = True
    sweep = _stage("roll", "sweep", 3e-3, speed_mps=[2.0, 1.0], omega_radps=[0.0, 6.0],
                   vertical_load_N=3000.0, vertical_damping_Ns_per_m=3000.0)
    steady = _stage("steady", "steady_slip", 2e-3, speed_mps=1.0, slip=0.2, ramp_s=1e-3, measure_s=1e-3,
                    vertical_load_N=3000.0, vertical_damping_Ns_per_m=3000.0)
    steady["restart_from"] = "load"
    for st in (inflate, load, sweep, steady):
        st["mass_scaling"] = {"target_dt_s": 1e-5, "parts": ["rim_strip"]}
    raw = _tire_case([inflate, load, sweep, steady], amplitudes={"ramp": {"type": "smooth_step", "t1_s": 3e-3}})
    case = validate_case(raw)
    runner = StageRunner(case, tmp_path, progress=False)
    res = runner.run()
    assert [r.status for r in res] == ["completed"] * 4
    # steady slip: omega from the slip and the r_e estimate R - deflection/3 of the load stage
    ws = res[3].wheel
    assert ws["r_e_source"].startswith("estimate") and ws["mean_slip"] == pytest.approx(0.2, abs=1e-9)
    assert ws["r_e_m_used"] == pytest.approx((2 * res[1].wheel["unloaded_radius_m"] + res[1].wheel["loaded_radius_m"]) / 3)
    cols, ld = _read_csv(tmp_path / "stages/load/loading.csv")
    assert {"time_s", "load_N", "Fz_N", "deflection_m", "contact_area_m2"} <= set(cols)
    assert ld["Fz_N"][-1] == pytest.approx(3000.0, rel=0.25)
    # (the 4 ms inflation is a transient: the tread overshoots into the road before the load stage, so
    # the deflection from the stage start has no fixed sign here; the converged demo's is 22 mm)
    assert ld["contact_area_m2"][-1] > 0.002
    w = res[1].wheel
    assert 0.33 < w["loaded_radius_m"] < 0.39 and 0.36 < w["unloaded_radius_m"] < 0.39
    cols, tr = _read_csv(tmp_path / "stages/roll/traction.csv")
    assert list(cols)[:len(TRACTION_COLUMNS)] == list(TRACTION_COLUMNS)
    assert "axle_check_N" in cols
    # the channels from the contact forces against the axle's momentum balance: m dv/dt - R_axle = DP and
    # T_axle - dL/dt = M_c (independent paths: the drive's reactions and the nodes' momenta)
    ok = np.isfinite(tr["axle_check_N"])
    assert ok.sum() >= 3
    assert np.allclose(tr["axle_check_N"][ok], tr["DP_N"][ok], rtol=1e-4, atol=1e-4 * np.abs(tr["Fz_N"]).max())
    assert np.allclose(tr["axle_check_My_Nm"][ok], tr["My_Nm"][ok], atol=0.02 * 0.35 * np.abs(tr["Fz_N"]).max())
    assert np.allclose(tr["slip"], slip_ratio(tr["V_mps"], tr["omega_radps"], tr["r_e_m"]), atol=1e-12)
    # V and omega are interval means of the linear sweep (2 -> 1 m/s, 0 -> 6 rad/s in 3 ms)
    tm = tr["time_s"][-1] - 0.5 * tr["interval_s"][-1]
    assert tr["V_mps"][-1] == pytest.approx(2.0 - tm / 3e-3, rel=0.02)
    assert tr["omega_radps"][-1] == pytest.approx(6.0 * tm / 3e-3, rel=0.02)
    assert (tmp_path / "stages/roll/footprint.npz").exists()
    assert res[2].health["added_axle_inertia_kgm2"] >= 0.0
    # a load stage that measured no radius (NaN) is not a source of r_e: the next one is used, not NaN
    # (a NaN r_e once set every tire velocity to NaN at the start of a rolling stage)
    bad = copy.deepcopy(res)
    bad[1].wheel["loaded_radius_m"] = math.nan
    r, src = runner.hooks[0].r_e(bad, 3)
    assert math.isfinite(r) and src == "unloaded radius"
