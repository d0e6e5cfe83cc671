"""Slip ratio, wheel force channels, effective rolling radius and footprint accumulation (the conventions
of src/fesnow/traction.py and docs/tire_on_snow.md, "Channels") on analytic inputs."""
from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

from fesnow.io.history import read_history
from fesnow.traction import (OPTIONAL_COLUMNS, TRACTION_COLUMNS, FootprintAccumulator, TractionRecorder,
                             contact_area, contact_resultants, effective_rolling_radius, slip_ratio, traction_row)

R_E = 0.35


# --------------------------------------------------------------------------- slip
def test_slip_sign_conventions():
    assert slip_ratio(10.0, 0.0, R_E) == -1.0  # locked wheel: skid
    assert slip_ratio(0.0, 20.0, R_E) == 1.0  # spinning in place
    assert slip_ratio(7.0, 20.0, R_E) == pytest.approx(0.0, abs=1e-15)  # free rolling
    assert slip_ratio(0.0, 0.0, R_E) == 0.0  # at rest


def test_slip_equals_thesis_branches():
    """Eq. 3.22 (omega r_e <= V, skidding) with the sign negative, Eq. 3.23 (spinning) as printed."""
    V, w = 10.0, 8.0 / R_E
    assert slip_ratio(V, w, R_E) == pytest.approx(-(V - w * R_E) / V)  # -0.2
    V, w = 8.0, 10.0 / R_E
    assert slip_ratio(V, w, R_E) == pytest.approx((w * R_E - V) / (w * R_E))  # +0.2
    # arrays, and the range -1..1 over the thesis sweep (13.3 m/s -> 0, 0 -> 42 rad/s)
    t = np.linspace(0.0, 1.0, 101)
    s = slip_ratio(13.3 * (1 - t), 42.0 * t, R_E)
    assert s[0] == -1.0 and s[-1] == 1.0
    assert np.all(np.diff(s) > 0) and np.all(np.abs(s) <= 1.0)


# --------------------------------------------------------------------------- channels
def _force_set():
    """Three contact nodes under the wheel: normal forces tilted backward (rut), friction forward."""
    fn = np.array([[-50.0, 0.0, 1500.0], [-30.0, 5.0, 2000.0], [-20.0, -5.0, 1000.0]])
    ft = np.array([[400.0, 10.0, 0.0], [500.0, 0.0, 0.0], [300.0, -10.0, 0.0]])
    x = np.array([[-0.05, 0.0, -0.33], [0.0, 0.02, -0.335], [0.05, -0.02, -0.33]])
    return fn, ft, x


def _row(fn, ft, x, **kw):
    kw.setdefault("V", 5.0)
    kw.setdefault("omega", 5.0 / R_E)
    kw.setdefault("r_e", R_E)
    return traction_row(0.1, contact_resultants(x, fn, ft, np.zeros(3)), **kw)


def test_channels_from_known_forces():
    """H is the moment of all ground forces about the axle over r_e (hand sums of the three nodes)."""
    fn, ft, x = _force_set()
    row = _row(fn, ft, x)
    f = fn + ft
    M_c = sum(x[i, 0] * f[i, 2] - x[i, 2] * f[i, 0] for i in range(3))
    assert M_c == pytest.approx(-0.05 * 1500 + 0.33 * 350 + 0.335 * 470 + 0.05 * 1000 + 0.33 * 280)
    assert row["My_Nm"] == pytest.approx(M_c)
    assert row["Fx_N"] == pytest.approx(M_c / R_E)  # H
    assert row["DP_N"] == pytest.approx(1100.0)  # all x
    assert row["RR_N"] == pytest.approx(M_c / R_E - 1100.0)
    assert row["Fz_N"] == pytest.approx(4500.0)
    assert row["Fx_friction_N"] == pytest.approx(1200.0)
    assert row["Fx_Fz"] == pytest.approx(M_c / R_E / 4500.0)
    assert row["DP_Fz"] == pytest.approx(1100.0 / 4500.0)
    assert row["normal_abs_N"] == pytest.approx(np.linalg.norm(fn, axis=1).sum())
    assert row["slip"] == pytest.approx(0.0, abs=1e-15)
    assert math.isnan(row["contact_area_m2"]) and math.isnan(row["axle_check_N"])
    # a rotated global frame gives the same channels
    c, s_ = math.cos(0.3), math.sin(0.3)
    Rm = np.array([[c, -s_, 0.0], [s_, c, 0.0], [0.0, 0.0, 1.0]])  # wheel -> global
    g = traction_row(0.1, contact_resultants(x @ Rm.T, fn @ Rm.T, ft @ Rm.T, np.zeros(3), rotation=Rm.T),
                     V=5.0, omega=5.0 / R_E, r_e=R_E)
    for k in ("Fx_N", "DP_N", "RR_N", "Fz_N", "My_Nm", "Fx_friction_N"):
        assert g[k] == pytest.approx(row[k], rel=1e-12)


def test_push_on_a_cleat_is_traction_not_resistance():
    """A purely normal (frictionless) push of the ground on a cleat face below the axle counts in H and DP
    alike, so it is not booked as negative rolling resistance, and H exceeds the friction part."""
    R = 0.3
    x = np.array([[0.0, 0.0, -R], [-0.02, 0.0, -R + 0.01]])
    fn = np.array([[0.0, 0.0, 4500.0], [900.0, 0.0, 0.0]])  # the wheel's load, and snow pushing a cleat face
    row = _row(fn, np.zeros_like(fn), x, r_e=R)
    assert row["Fx_friction_N"] == 0.0
    assert row["DP_N"] == pytest.approx(900.0)
    assert row["Fx_N"] == pytest.approx((900.0 * (R - 0.01)) / R)  # moment arm R - 0.01
    assert row["Fx_Fz"] > 0.15  # above any friction bound of a frictionless ground
    assert row["RR_N"] == pytest.approx(-900.0 * 0.01 / R)  # only the arm's shortfall


def test_columns_first_and_fixed():
    fn, ft, x = _force_set()
    row = _row(fn, ft, x, extras={"E_kin": 3.0})
    assert tuple(row)[:len(TRACTION_COLUMNS)] == TRACTION_COLUMNS
    assert tuple(row)[len(TRACTION_COLUMNS)] == "axle_check_N"
    assert tuple(row)[len(TRACTION_COLUMNS) + 1:-1] == OPTIONAL_COLUMNS
    assert list(row)[-1] == "E_kin"
    with pytest.raises(KeyError):
        _row(fn, ft, x, extras={"DP_N": 1.0})


def test_moment_sign_and_axle_torque():
    """A forward friction force F at the bottom of a wheel of radius R is a driving moment +R F."""
    R, F = 0.34, 900.0
    pos = np.array([[0.0, 0.0, -R]])
    fn = np.array([[0.0, 0.0, 4500.0]])
    ft = np.array([[F, 0.0, 0.0]])
    row = _row(fn, ft, pos, V=2.0, omega=7.0)
    assert row["My_Nm"] == pytest.approx(R * F)
    assert math.isnan(row["axle_torque_Nm"])
    # braking; the axle torque and the angular-momentum rate give the check: T - dL/dt = M_c
    row = _row(fn, -ft, pos, V=2.0, omega=5.0, axle_torque_Nm=-250.0, angular_momentum_rate=1.0 * -40.0)
    assert row["My_Nm"] == pytest.approx(-R * F)
    assert row["axle_torque_Nm"] == -250.0
    assert row["axle_check_My_Nm"] == pytest.approx(-250.0 + 40.0)


def test_contact_area_threshold():
    A = np.array([1e-4, 2e-4, 3e-4])
    p = np.array([500.0, 2e3, 1e5])
    assert contact_area(A, p) == pytest.approx(5e-4)
    assert contact_area(A, p, threshold_pa=1e4) == pytest.approx(3e-4)


def test_sinkage():
    fn, ft, x = _force_set()
    row = _row(fn, ft, x, V=1.0, omega=1.0, z_surface=0.15, tire_z_min=0.11, wheel_centre_z=0.46, r_ref=0.345)
    assert row["sinkage_m"] == pytest.approx(0.04)
    assert row["sinkage_centre_m"] == pytest.approx(0.15 - (0.46 - 0.345))
    row = _row(fn, ft, x, V=1.0, omega=1.0, z_surface=0.15, wheel_centre_z=0.46, r_ref=0.345)
    assert row["sinkage_m"] == pytest.approx(0.035)


def test_axle_check_recovers_drawbar_pull():
    """m a = DP + R_axle: the check column m a - R_axle equals DP although the axle sees less."""
    fn, ft, x = _force_set()
    m, a = 20.0, np.array([-8.0, 0.0, 0.0])  # decelerating sweep
    DP = 1100.0
    R_axle = m * a - np.array([DP, 0.0, 0.0])
    row = _row(fn, ft, x, V=6.0, omega=10.0, axle_force=R_axle, momentum_rate=m * a)
    assert row["axle_check_N"] == pytest.approx(row["DP_N"])
    assert row["axle_check_N"] == pytest.approx(DP)


# --------------------------------------------------------------------------- r_e
def test_effective_rolling_radius():
    t = np.linspace(0.0, 0.2, 401)
    V = np.full(t.size, 3.0)
    w = 3.0 / 0.338 * (1.0 + 0.002 * np.sin(200 * t))
    w[:100] = np.linspace(0.0, 3.0 / 0.338, 100)  # spin-up transient, outside the default window
    h = {"time_s": t, "V_mps": V, "omega_radps": w}
    assert effective_rolling_radius(h) == pytest.approx(0.338, rel=1e-3)
    d = effective_rolling_radius(h, window=(0.1, 0.2), return_details=True)
    assert d["steady"] and d["r_e_m"] == pytest.approx(0.338, rel=1e-3)
    with pytest.warns(UserWarning, match="not steady"):
        effective_rolling_radius(h, window=(0.0, 0.2))
    with pytest.raises(ValueError):
        effective_rolling_radius({"time": t, "V_mps": V, "omega_radps": 0 * w})


# --------------------------------------------------------------------------- footprint
def _patch(p, tau_x, cell=0.01, nx=6, ny=4, x0=-0.03, y0=-0.02):
    """Nodes at the quarter points of nx x ny cells (4 per cell), each with area cell^2 / 4."""
    h = cell / 2
    xs = x0 + h / 2 + h * np.arange(2 * nx)
    ys = y0 + h / 2 + h * np.arange(2 * ny)
    X, Y = np.meshgrid(xs, ys, indexing="ij")
    pos = np.column_stack([X.ravel(), Y.ravel(), np.full(X.size, -0.33)])
    A = h * h
    fn = np.zeros_like(pos)
    fn[:, 2] = p * A
    ft = np.zeros_like(pos)
    ft[:, 0] = tau_x * A
    return pos, fn, ft


def test_footprint_uniform_patch_and_time_average(tmp_path):
    acc = FootprintAccumulator(x_range=(-0.1, 0.1), y_range=(-0.05, 0.05), nx=20, ny=10)
    pos, fn, ft = _patch(200e3, 30e3)
    acc.add(1e-3, pos, np.zeros(3), fn, ft)
    pos2, fn2, ft2 = _patch(100e3, -10e3)
    centre = np.array([0.5, 0.0, 0.0])  # the wheel moved on: wheel-frame positions are the same
    acc.add(3e-3, pos2 + centre, centre, fn2, ft2)
    r = acc.result()
    inside = r["pressure_pa"] > 0
    assert inside.sum() == 6 * 4
    want_p = (200e3 * 1e-3 + 100e3 * 3e-3) / 4e-3
    want_t = (30e3 * 1e-3 - 10e3 * 3e-3) / 4e-3
    assert np.allclose(r["pressure_pa"][inside], want_p)
    assert np.allclose(r["shear_x_pa"][inside], want_t, atol=1e-9)
    assert np.allclose(r["contact_fraction"][inside], 1.0)
    # conservation: map x cell area = time-averaged normal force
    cell = (r["x_edges"][1] - r["x_edges"][0]) * (r["y_edges"][1] - r["y_edges"][0])
    assert r["pressure_pa"].sum() * cell == pytest.approx((fn[:, 2].sum() * 1e-3 + fn2[:, 2].sum() * 3e-3) / 4e-3)
    assert r["outside_force_N"] == 0.0
    # a node outside the grid is counted, not lost
    acc.add(1e-3, np.array([[1.0, 0.0, -0.33]]), np.zeros(3), np.array([[0.0, 0.0, 7.0]]))
    assert acc.result()["outside_force_N"] == pytest.approx(7.0 * 1e-3 / 5e-3)
    p = acc.save(tmp_path / "footprint.npz")
    back = FootprintAccumulator.load(p)
    assert np.array_equal(back["pressure_pa"], acc.result()["pressure_pa"])


def test_footprint_contact_fraction_threshold():
    acc = FootprintAccumulator(x_range=(-0.05, 0.05), y_range=(-0.05, 0.05), nx=10, ny=10)
    pos, fn, _ = _patch(200e3, 0.0, nx=2, ny=2)
    acc.add(1e-3, pos, np.zeros(3), fn)
    acc.add(1e-3, pos, np.zeros(3), fn * 1e-3)  # 200 Pa: below 1 kPa
    r = acc.result()
    assert np.allclose(r["contact_fraction"][r["pressure_pa"] > 0], 0.5)


def test_recorder_writes_csv(tmp_path):
    fn, ft, x = _force_set()
    rec = TractionRecorder(tmp_path / "stages" / "roll")
    for i, t in enumerate([0.0, 1e-3, 2e-3]):
        rec.add(traction_row(t, contact_resultants(x, fn, ft, np.zeros(3)), V=5.0 - i, omega=10.0 + i, r_e=R_E))
    rec.close()
    h = read_history(tmp_path / "stages" / "roll" / "traction.csv")
    assert tuple(list(h)[:len(TRACTION_COLUMNS)]) == TRACTION_COLUMNS
    assert h["slip"] == pytest.approx([slip_ratio(5.0 - i, 10.0 + i, R_E) for i in range(3)])
