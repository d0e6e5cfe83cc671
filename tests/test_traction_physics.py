"""What the traction channels measure, on solver runs: a rigid wheel rolled on a cap-snow bed.

The gross traction H = M_c / r_e (docs/tire_on_snow.md, "Channels") counts the push of the snow on a
cleat face, a facet-normal force, so a cleated wheel's H/Fz exceeds the friction coefficient; the
friction part alone never does, and a smooth wheel's H stays inside the friction bound
mu sum|f_n| R / r_e (a smooth rigid cylinder's normal forces point at the axle and have no moment).
The earlier definition (H = friction part) would fail the cleated check: that is the negative control.

The bed is a plane-strain strip (y fixed on both sides) as wide as the wheel; the wheel is rigid (R3D4
facets), loaded by a dead load on a free, damped height and driven at steady slip.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from fesnow.build import validate_case
from fesnow.io.history import read_history
from fesnow.io.mesh_import import write_mesh

R, CLEAT_H = 0.15, 0.012
#: a plane-strain strip two 10 mm elements wide: load, mass, inertia and damping per unit width are those
#: of a 60 mm wheel under 200 N (the per-width dynamics are the same; a third of the elements)
WIDTH = 0.02
MU = 0.3
LOAD_PER_M = 200.0 / 0.06
LOAD = LOAD_PER_M * WIDTH


def wheel_facets(n_seg: int = 72, cleat_every: int = 6, height: float = CLEAT_H, n_lat: int = 2,
                 width: float = WIDTH):
    """Outward R3D4 facets of a rigid wheel about the y axis: a cylinder of radius R with a transverse
    cleat (one segment wide, ``height`` high) on every ``cleat_every``-th segment (none when 0); the
    profile is extruded over y in [-width/2, width/2] without end caps (the bed is as wide as the wheel)."""
    th = np.linspace(0.0, 2.0 * math.pi, n_seg + 1)[:-1]
    prof = []
    for k in range(n_seg):
        prof.append((R, th[k]))
        if cleat_every and k % cleat_every == 0:
            prof += [(R + height, th[k]), (R + height, th[k] + 2.0 * math.pi / n_seg)]
    r = np.array([p[0] for p in prof])
    a = np.array([p[1] for p in prof])
    P = np.column_stack([r * np.cos(a), r * np.sin(a)])  # (x, z)
    ys = np.linspace(-width / 2, width / 2, n_lat + 1)
    npf = len(P)
    X = np.array([[x, y, z] for y in ys for x, z in P])
    quads = []
    for j in range(n_lat):
        for k in range(npf):
            k1 = (k + 1) % npf
            quads.append([j * npf + k, j * npf + k1, (j + 1) * npf + k1, (j + 1) * npf + k])
    quads = np.array(quads, np.int64)
    # orient outward: the normals summed against the radial direction of each face
    n = np.cross(X[quads[:, 1]] - X[quads[:, 0]], X[quads[:, 3]] - X[quads[:, 0]])
    c = X[quads].mean(axis=1)
    if (n[:, 0] * c[:, 0] + n[:, 2] * c[:, 2]).sum() < 0:
        quads = quads[:, ::-1].copy()
    return X, quads


def raw_case(tmp_path, cleats: bool, slip: float | None, T: float = 0.22, width: float = WIDTH) -> dict:
    """The case dictionary (not yet validated): the wheel's facets written to tmp_path/wheel.inp; load,
    mass, inertia and damping in proportion to ``width`` (those of a 60 mm wheel under 200 N per metre)."""
    k = width / 0.06
    X, q = wheel_facets(cleat_every=6 if cleats else 0, width=width)
    z0 = R + (CLEAT_H if cleats else 0.0) + 0.001  # the lowest point 1 mm above the snow
    X = X + np.array([0.0, 0.0, z0])
    write_mesh(tmp_path / "wheel.inp", X, [("quad", q, "WHEEL")], abaqus_types=["R3D4"])
    bed = {"generator": "snow_bed", "length_m": 0.55, "width_m": width, "depth_m": 0.06,
           "band_width_m": width, "fine_m": 0.01, "coarse_m": 0.01, "fine_depth_m": 0.06}
    fixed = [{"set": "bottom", "dof": ["x", "y", "z"], "type": "fixed"},
             {"set": "ymin", "dof": ["y"], "type": "fixed"},
             {"set": "ymax", "dof": ["y"], "type": "fixed"},
             {"set": "xmin", "dof": ["x"], "type": "fixed"},
             {"set": "xmax", "dof": ["x"], "type": "fixed"}]
    raw = {
        "schema_version": 1, "title": "rigid wheel on cap snow",
        "mesh": {**bed, "include": [{"name": "w", "file": str(tmp_path / "wheel.inp"), "offset_m": [-0.15, 0, 0]}]},
        "materials": {"snow": {"law": "drucker_prager_cap", "preset": "thesis_fresh_snow"}},
        "part": [{"name": "snow", "elements": "all", "material": "snow",
                  "erosion": {"max_density_kgpm3": 917.0, "min_jacobian": 0.05}}],
        "rigid_body": [{"name": "wheel", "reference_m": [-0.15, 0.0, z0], "facets": "w_WHEEL",
                        "mass_kg": 5.0 * k, "inertia_kgm2": [0.06 * k] * 3}],
        "contact": [{"name": "wheel_snow", "slave": "top", "master": "wheel",
                     "friction": {"law": "coulomb", "mu": MU}}],
        "wheel": {"body": "wheel", "tire_parts": [], "ground_contacts": ["wheel_snow"], "r_e_m": R,
                  "snow_surface_z_m": 0.0},
        "stage": [{"name": "roll", "kind": "dynamic", "duration_s": T, "bc": fixed,
                   "wheel": ({"mode": "steady_slip", "slip": slip, "ramp_s": 0.03} if slip is not None else
                             {"mode": "free_rolling", "sinkage": True})
                   | {"speed_mps": 1.0, "vertical_load_N": LOAD_PER_M * width,
                      "vertical_damping_Ns_per_m": 300.0 * k, "measure_s": 0.08},
                   "output": {"history_points": 110, "field_frames": 1}}],
        "solver": {"energy_error_limit": 0.5},
    }
    return raw


def _case(tmp_path, cleats: bool, slip: float | None, T: float = 0.22):
    return validate_case(raw_case(tmp_path, cleats, slip, T))


def _roll(tmp_path, cleats, slip):
    from fesnow.run.stages import StageRunner
    case = _case(tmp_path, cleats, slip)
    res = StageRunner(case, tmp_path / "run", progress=False).run()
    assert res[0].status == "completed"
    tr = read_history(tmp_path / "run" / "stages" / "roll" / "traction.h5")
    t0, t1 = res[0].wheel["measure_window_s"]
    sel = tr["time_s"] >= t0
    return {k: v[sel] for k, v in tr.items()}, res[0]


def test_cleated_wheel_traction_exceeds_mu_friction_part_does_not(tmp_path):
    tr, res = _roll(tmp_path, cleats=True, slip=0.3)
    H_Fz = tr["Fx_N"].mean() / tr["Fz_N"].mean()
    fric_Fz = tr["Fx_friction_N"].mean() / tr["Fz_N"].mean()
    print(f"cleated: H/Fz {H_Fz:.3f}, friction part/Fz {fric_Fz:.3f}, DP/Fz {tr['DP_Fz'].mean():.3f}, "
          f"Fz {tr['Fz_N'].mean():.1f} N, sinkage {tr['sinkage_m'].mean() * 1e3:.1f} mm")
    assert tr["Fz_N"].mean() == pytest.approx(LOAD, rel=0.1)  # the load is carried
    assert H_Fz > 1.3 * MU  # the cleats push the snow: traction above the friction bound
    assert fric_Fz <= MU * tr["normal_abs_N"].mean() / tr["Fz_N"].mean() + 1e-9  # Coulomb holds
    assert fric_Fz < MU  # the old definition (H = friction part) would cap it here
    # the axle's momentum balance gives the same moment as the contact forces (independent paths)
    assert tr["axle_check_My_Nm"].mean() == pytest.approx(tr["My_Nm"].mean(), rel=0.1, abs=0.02 * LOAD * R)


def test_smooth_wheel_traction_inside_the_friction_bound(tmp_path):
    tr, res = _roll(tmp_path, cleats=False, slip=0.3)
    H = tr["Fx_N"].mean()
    bound = MU * tr["normal_abs_N"].mean() * R / R  # r_e = R; contact points at radius <= R + penetration
    print(f"smooth: H/Fz {H / tr['Fz_N'].mean():.3f}, bound/Fz {bound / tr['Fz_N'].mean():.3f}, "
          f"friction/Fz {tr['Fx_friction_N'].mean() / tr['Fz_N'].mean():.3f}")
    assert 0.0 < H <= 1.02 * bound
    assert H / tr["Fz_N"].mean() <= 1.02 * MU * tr["normal_abs_N"].mean() / tr["Fz_N"].mean()


def test_free_rolling_on_snow_has_no_traction_and_rr_is_minus_dp(tmp_path):
    """Torque-free rolling in a rut: the moment of the ground forces vanishes (H = 0 up to the wheel's own
    I omega_dot), the rut resists (DP < 0) and RR = H - DP = -DP."""
    tr, res = _roll(tmp_path, cleats=False, slip=None)
    Fz = tr["Fz_N"].mean()
    H, DP, RR = tr["Fx_N"].mean(), tr["DP_N"].mean(), tr["RR_N"].mean()
    print(f"free rolling: H/Fz {H / Fz:.4f}, DP/Fz {DP / Fz:.4f}, RR/Fz {RR / Fz:.4f}, "
          f"I dw/dt-based My check {tr['axle_check_My_Nm'].mean():.3f} N m, My {tr['My_Nm'].mean():.3f} N m")
    assert tr["axle_torque_Nm"].max() == 0.0  # the spin is free
    assert DP / Fz < -0.02  # the rut's motion resistance
    assert abs(H) < 0.1 * abs(DP)  # no traction without a driving torque
    assert RR == pytest.approx(-DP, rel=0.1)
