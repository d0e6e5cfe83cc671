"""The stud force law (``[[stud_law]]``, docs/mpm.md "The stud force law"): the table, the force it puts
on a coarse block's stud node and into the dynamics, its pressure dependence, resume, bad input, and the
tire generator's stud sites."""
from __future__ import annotations

import copy

import numpy as np
import pytest

from fesnow.build import load_case
from fesnow.contact.stud_table import StudForceTable, StudTableError
from fesnow.errors import CaseError
from fesnow.io.checkpoint import load_checkpoint
from fesnow.io.history import read_history
from fesnow.meshing.tire import stud_layout, tire_preset
from fesnow.meshing.tire_spec import StudSpec
from fesnow.run.stages import RunInterrupted, StageRunner

from conftest import write_case

F0, FZ0 = 1.5, 0.2
LOAD_N = 96.8  # 50 kPa on the 44 x 44 mm block


def write_table(tmp_path, p_slope=0.0, name="law"):
    """A law about the base (2 mm, 1 m/s, 50 kPa, 350 kg/m^3): F_x 1.5 N, F_z 0.2 N, flat in the speed,
    F_x + p_slope (p - 50 kPa)/25 kPa in the pressure; build-up to 1 over 1 mm."""
    rows = ["point,protrusion_m,slip_speed_mps,pressure_pa,density_kgm3,Fx_N,Fz_N",
            f"base,0.002,1,50000,350,{F0},{FZ0}", "h0,0,1,50000,350,0.1,0.0",
            f"v4,0.002,4,50000,350,{F0},{FZ0}", f"v05,0.002,0.5,50000,350,{F0},{FZ0}",
            f"p25,0.002,1,25000,350,{F0 - p_slope},{FZ0}", f"p100,0.002,1,100000,350,{F0 + 2 * p_slope},{FZ0}",
            "r300,0.002,1,50000,300,1.2,0.2", "r400,0.002,1,50000,400,1.9,0.2"]
    (tmp_path / f"{name}.csv").write_text("\n".join(rows) + "\n")
    (tmp_path / f"{name}_buildup.csv").write_text("displacement_m,fraction\n0,0\n0.0005,0.6\n0.001,1\n")
    return tmp_path / f"{name}.csv"


def road_case(table="law.csv", load=LOAD_N, law=True, drag_s=0.006) -> dict:
    """A coarse tread block (44 x 44 x 10 mm, 2 x 2 x 1 C3D8R, the coarse tire's element size) with one stud
    site at its bottom centre, pressed onto a rigid road (mu 0.3) and dragged at 1 m/s."""
    fixed_road = {"body": "road", "dof": ["x", "y", "z", "rx", "ry", "rz"], "type": "fixed"}
    press = {"body": "backing", "dof": "z", "type": "force", "value": -load}
    c = {
        "schema_version": 1, "title": "stud law on a rigid road",
        "mesh": {"generator": "box", "size_m": [0.044, 0.044, 0.01], "divisions": [2, 2, 1],
                 "origin_m": [-0.022, -0.022, 0.0]},
        "materials": {"tread": {"law": "mooney_rivlin", "preset": "tread"}},
        "part": [{"name": "block", "material": "tread", "hourglass": {"kind": "stiffness", "coefficient": 0.1}}],
        "sets": {"top": {"from": "zmax"}, "stud": {"box_m": [[-0.001, -0.001, -0.001], [0.001, 0.001, 0.001]]}},
        "amplitudes": {"press": {"type": "smooth_step", "t1_s": 0.002}, "drag": {"type": "smooth_step", "t1_s": 0.001}},
        "coupling": [{"name": "backing", "reference_m": [0.0, 0.0, 0.01], "nodes": "top", "mass_kg": 0.01,
                      "inertia_kgm2": [1e-6, 1e-6, 1e-6]}],
        "rigid_body": [{"name": "road", "reference_m": [0.0, 0.0, 0.0],
                        "grid": {"origin_m": [-0.05, -0.05, 0.0], "size_m": [0.15, 0.1], "divisions": [15, 10],
                                 "normal": "+z"}}],
        "contact": [{"name": "block_road", "slave": "block", "master": "road",
                     "friction": {"law": "coulomb", "mu": 0.3}}],
        "stage": [
            {"name": "press", "duration_s": 0.003, "output": {"history_points": 30},
             "rigid": [fixed_road, {"body": "backing", "dof": ["x", "y", "rx", "ry", "rz"], "type": "fixed"},
                       {**press, "amplitude": "press"}]},
            {"name": "drag", "duration_s": drag_s, "output": {"history_points": 60},
             "rigid": [fixed_road, {"body": "backing", "dof": ["y", "rx", "ry", "rz"], "type": "fixed"}, press,
                       {"body": "backing", "dof": "x", "type": "velocity", "value": 1.0, "amplitude": "drag"}]},
        ],
    }
    if law:
        c["stud_law"] = [{"name": "stud_law", "host": "block_road", "nodes": "stud", "table": table}]
    return c


def _run(tmp_path, name, case) -> dict:
    run = tmp_path / name
    StageRunner(load_case(write_case(tmp_path / f"{name}.toml", case)), run, progress=False).run()
    return read_history(run / "stages" / "drag" / "history.h5")


def _window(h, d0=0.002):
    d = h["RB_backing_U_x"] - h["RB_backing_U_x"][0]
    return d >= d0


def test_table_is_separable_about_its_base_and_refuses_a_crossed_row(tmp_path):
    t = StudForceTable.load(write_table(tmp_path, p_slope=0.5))
    assert np.allclose(t.base, [0.002, 1.0, 5e4, 350.0])
    assert np.allclose(t.steady(0.002, 1.0, 5e4, 350.0), [F0, FZ0])
    # additive: the pressure's +1.0 N at 100 kPa and the density's +0.4 N at 400 kg/m^3
    assert t.steady(0.002, 1.0, 1e5, 400.0)[0] == pytest.approx(F0 + 1.0 + 0.4, rel=1e-12)
    assert t.steady(0.001, 1.0, 5e4, 350.0)[0] == pytest.approx(0.5 * (0.1 + F0), rel=1e-12)  # linear in h
    assert t.steady(0.002, 1.0, 2e5, 350.0)[0] == pytest.approx(F0 + 1.0)  # constant beyond the range
    assert t.buildup(0.00025) == pytest.approx(0.3)
    p = tmp_path / "law.csv"
    p.write_text(p.read_text() + "cross,0.001,4,50000,350,1.0,0.1\n")
    with pytest.raises(StudTableError, match="more than one factor"):
        StudForceTable.load(p)


def test_the_stud_takes_the_table_force_against_the_sliding_and_the_drive_feels_it(tmp_path, one_thread):
    """On a rigid road the stud node slides at the block's 1 m/s: once past the 1 mm build-up the law's
    drag is F_x = 1.5 N against the sliding and F_z = 0.2 N along the normal (within 2 %), the energy
    balance closes with the studs' work booked as E_contact, and the drive that drags the block pulls
    harder by the stud's drag than without the law (the negative control: the same run without it)."""
    write_table(tmp_path)
    h = _run(tmp_path, "law", road_case())
    h0 = _run(tmp_path, "plain", road_case(law=False))
    w = _window(h)
    fx, fz = h["C_stud_law_Ft_x"][w], h["C_stud_law_Fn_z"][w]
    assert fx.mean() == pytest.approx(-F0, rel=0.02)  # against the +x sliding
    assert fz.mean() == pytest.approx(FZ0, rel=0.02)
    assert np.abs(h["C_stud_law_Ft_y"][w]).max() < 0.02 * F0
    assert h["C_stud_law_E_contact"][-1] > 0.5 * F0 * 0.003  # dissipated over >= 3 mm of sliding
    assert np.abs(h["energy_error"]).max() < 1e-3
    extra = h["RB_backing_RF_x"][w].mean() - h0["RB_backing_RF_x"][_window(h0)].mean()
    assert extra == pytest.approx(F0, rel=0.1), extra


def test_the_law_reads_the_contact_pressure_at_its_node(tmp_path, one_thread):
    """A table whose drag grows by 0.5 N per 25 kPa: at 25 and 100 kPa on the block the stud's drag follows
    the pressure the host pair holds at the node (the block's mean pressure within 20 %, so the expected
    drag within 10 %), not a fixed value."""
    write_table(tmp_path, p_slope=0.5)
    t = StudForceTable.load(tmp_path / "law.csv")
    got = []
    for load in (0.5 * LOAD_N, 2.0 * LOAD_N):
        h = _run(tmp_path, f"p{load:.0f}", road_case(load=load))
        w = _window(h)
        p = load / 0.044 ** 2
        got.append(-h["C_stud_law_Ft_x"][w].mean())
        assert got[-1] == pytest.approx(t.steady(0.002, 1.0, p, 350.0)[0], rel=0.1)
    assert got[1] - got[0] > 0.5  # 1.0 - 2.0 N apart by the table: the pressure is live


def test_resume_gives_the_same_stud_state_bitwise(tmp_path, one_thread):
    write_table(tmp_path)
    case = load_case(write_case(tmp_path / "c.toml", road_case(drag_s=0.003)))
    ref = tmp_path / "ref"
    StageRunner(case, ref, progress=False).run()
    run = tmp_path / "run"
    with pytest.raises(RunInterrupted):
        StageRunner(case, run, progress=False).run(stop_after_steps=70)
    for _ in range(20):  # interrupted every 70 steps: in the press and twice in the drag
        try:
            StageRunner(case, run, progress=False).run(resume=True, stop_after_steps=70)
            break
        except RunInterrupted:
            pass
    a = load_checkpoint(ref / "stages" / "drag" / "end_state.h5", flat=True)[0]
    b = load_checkpoint(run / "stages" / "drag" / "end_state.h5", flat=True)[0]
    stud = [k for k in a if "stud0_stud_law" in k]
    assert stud and sorted(a) == sorted(b)
    for k in a:
        assert np.array_equal(np.asarray(a[k]), np.asarray(b[k])), k


@pytest.mark.parametrize("edit, key", [
    (lambda c: c["stud_law"][0].update(host="nope"), "stud_law[0].host"),
    (lambda c: c["stud_law"][0].update(name="block_road"), "stud_law[0].name"),
    (lambda c: c["stud_law"][0].update(nodes="nothing"), "stud_law[0].nodes"),
    (lambda c: c["stud_law"][0].update(table="missing.csv"), "stud_law[0].table"),
    (lambda c: c["stud_law"][0].update(protrusion_m=0.003), "stud_law[0].protrusion_m"),
    (lambda c: c["stud_law"][0].update(density_kgm3=500.0), "stud_law[0].density_kgm3"),
    (lambda c: c["stud_law"][0].update(regularization_mps=0.0), "stud_law[0].regularization_mps"),
])
def test_bad_stud_law_input_names_the_key(tmp_path, edit, key):
    write_table(tmp_path)
    c = copy.deepcopy(road_case())
    edit(c)
    with pytest.raises(CaseError) as e:
        case = load_case(write_case(tmp_path / "bad.toml", c))
        StageRunner(case, tmp_path / "r", progress=False)
    assert key in str(e.value), str(e.value)


def test_a_table_without_its_force_column_is_refused_with_the_column(tmp_path):
    p = write_table(tmp_path)
    p.write_text(p.read_text().replace("Fx_N", "Fx"))
    c = road_case()
    with pytest.raises(CaseError, match="stud_law\\[0\\].table.*'Fx_N'"):
        load_case(write_case(tmp_path / "bad.toml", c))


def test_the_shipped_table_holds_the_sweep_and_its_physics():
    """The shipped table (src/fesnow/presets/stud_force_law.csv, the sub-model's ten points): the pin's drag
    grows with the protrusion (flush < 1 mm < 2 mm) and with the rut density (300 < 350 < 400 kg/m^3), and
    with the pressure from 50 to 100 kPa; the drag at 15 m/s (the snow's inertia) exceeds 1 m/s; its
    ranges are the sweep's (0-2 mm, 300-400 kg/m^3). A table written with a column swapped or a point
    lost fails here."""
    from fesnow.contact.stud_table import BUILTIN
    t = StudForceTable.load(BUILTIN)
    F = lambda h=0.002, v=1.0, p=5e4, rho=350.0: t.steady(h, v, p, rho)[0]  # noqa: E731
    assert np.allclose(t.base, [0.002, 1.0, 5e4, 350.0], rtol=1e-3)
    assert F(h=0.0) < F(h=0.001) < F() and F(h=0.0) < 0.3 * F()
    assert F(rho=300.0) < F() < F(rho=400.0)
    assert F(p=1e5) > 1.1 * F() and F(v=15.0) > 1.5 * F()
    assert all(1.0 < F(v=v) < 2.0 for v in (0.5, 4.0)) and 1.0 < F(p=2.5e4) < 2.0
    assert [float(t.knots[k][i]) for k in (0, 3) for i in (0, -1)] == [0.0, 0.002, 300.0, 400.0]


def test_the_tire_has_one_stud_site_per_stud_on_its_tread_top():
    """120 distinct tread-top nodes, each within half a tread element of its stud's footprint centre, on
    the tire without studs as on the studded one; none on a tread too coarse for the layout."""
    m = tire_preset("coarse", studs="none")
    sites = m.node_sets["stud_sites"]
    assert sites.size == 120 == np.unique(sites).size
    assert np.isin(sites, np.unique(m.surfaces["tread_top"])).all()
    th, y, _ = stud_layout(StudSpec())
    R = m.section.outer_diameter_m / 2
    c = np.column_stack([R * np.sin(th), y, R * np.cos(th)])
    d = np.sqrt(((m.points[sites][None] - c[:, None]) ** 2).sum(-1)).min(axis=1)
    assert d.max() < 0.5 * 2 * np.pi * R / 60  # the coarse tire's 60 segments
    assert np.array_equal(tire_preset("coarse", studs="extended").node_sets["stud_sites"], sites)
    assert "stud_sites" not in tire_preset("coarse", studs="none", res_n_circ=24).node_sets


def _mean_force_per_mm(h, bins_mm):
    """Mean stud drag (N, > 0 against +x) over each displacement bin: the impulse's difference over the time."""
    d = 1e3 * (h["RB_backing_U_x"] - h["RB_backing_U_x"][0])
    t, imp = h["time"], h["C_stud_law_impulse_x"]
    out = []
    for a, b in bins_mm:
        ta, tb = np.interp([a, b], d, t)
        out.append(-(np.interp(tb, t, imp) - np.interp(ta, t, imp)) / (tb - ta))
    return np.array(out)


def test_one_stud_on_a_coarse_block_on_snow_takes_the_sub_models_force(tmp_path, one_thread):
    """The issue's check of the coupling (cases/stud_law_block.toml, the shipped table): one stud site on a
    block of the coarse tire's 20 mm elements, on 20 mm elements of the same rut-state snow, pressed at
    50 kPa and dragged at 1 m/s like the sub-model. From 1.5 mm of drag on, over each millimetre the
    stud's mean drag is within 10 % of the sub-model's pin force over the same millimetre (its measured
    history, src/fesnow/presets/stud_force_law_histories.csv): the coarse contact hands the law the
    sub-model's conditions (pressure, slip speed); over the first millimetre (the build-up) within 15 %."""
    import pandas as pd
    from pathlib import Path
    from fesnow.contact.stud_table import BUILTIN
    root = Path(__file__).parents[1]
    run = tmp_path / "blk"
    StageRunner(load_case(root / "cases" / "stud_law_block.toml"), run, progress=False).run()
    h = read_history(run / "stages" / "drag" / "history.h5")
    bins = [(0.5, 1.5), (1.5, 2.5), (2.5, 3.5), (3.5, 4.0)]
    got = _mean_force_per_mm(h, bins)
    sub = pd.read_csv(BUILTIN.with_name("stud_force_law_histories.csv"))
    base = sub[sub["point"] == "base"]
    dm = 1e3 * base["displacement_m"].to_numpy()
    want = np.array([base["Fx_N"].to_numpy()[(dm >= a) & (dm < b)].mean() for a, b in bins])
    print("coarse block", got, "sub-model", want)
    assert np.allclose(got[1:], want[1:], rtol=0.1), (got, want)  # measured: within 3.4 %
    # the build-up: the node slides less than the block moves (the coarse snow surface shears with the
    # block), so the law's phi(s) lags the sub-model's phi(d): measured 12 % low
    assert got[0] == pytest.approx(want[0], rel=0.15) and got[0] < want[0]


def test_the_pairs_moment_about_the_backing_balances_its_reaction(tmp_path, one_thread):
    """``moment_about`` (the sub-model's tilt-moment channel, C_<pair>_M_*): in the steady drag of the
    block without studs the moment of the road's forces on the block about the backing's reference node
    balances the backing's reaction moment (its rotations are held; the block's inertia is small): within
    3 % on M_y, while the force arm alone (r_z F_x, the pressure centre's shift left out) is 20 % off."""
    c = road_case(law=False)
    c["contact"][0]["moment_about"] = "backing"
    h = _run(tmp_path, "m", c)
    w = _window(h)
    m = h["C_block_road_M_y"][w].mean()
    assert m == pytest.approx(-h["RB_backing_RF_ry"][w].mean(), rel=0.03)
    arm = (-0.01 * (h["C_block_road_Fn_x"] + h["C_block_road_Ft_x"])[w]).mean()
    assert abs(arm - m) > 0.1 * abs(m)
    bad = copy.deepcopy(c)
    bad["contact"][0]["moment_about"] = "nobody"
    with pytest.raises(CaseError, match="contact\\[0\\].moment_about"):
        load_case(write_case(tmp_path / "bad.toml", bad))


def test_the_studs_force_enters_the_wheel_channels(tmp_path, one_thread):
    """cases/gap_tire_tiny.toml on a faceted road, every tread-top node a stud (the law hosted by the
    tread's pair with the road), swept from skid to spin: the wheel's gross traction H is the sum of its
    ground groups' (the tread's and the studs'), so the studs' moment reaches H; their share resists the
    skid (H < 0 while the tire slides forward) and drives the spin (H > 0), and its horizontal force never
    exceeds the table's F_x (1.5 N) per engaged stud (in this 12 ms transient the tread's nodes slide
    only part of the time, so the mean is well below it)."""
    import tomllib
    from pathlib import Path
    import pandas as pd
    write_table(tmp_path)
    c = tomllib.load(open(Path(__file__).parents[1] / "cases" / "gap_tire_tiny.toml", "rb"))
    c.pop("gap")
    c["rigid_body"][1] = {"name": "road", "reference_m": [0.0, 0.0, -0.3794],
                          "grid": {"origin_m": [-0.3, -0.2, -0.3794], "size_m": [0.6, 0.4], "divisions": [30, 20],
                                   "normal": "+z"}}
    c["stud_law"] = [{"name": "stud_law", "host": "tread_road", "nodes": "tread_top_nodes",
                      "table": str(tmp_path / "law.csv")}]
    c["wheel"]["ground_contacts"] = ["tread_road", "stud_law"]
    run = tmp_path / "tire"
    StageRunner(load_case(write_case(tmp_path / "t.toml", c)), run, progress=False).run()
    t = pd.read_csv(run / "stages" / "roll" / "traction.csv")
    assert np.allclose(t["Fx_N"], t["tread_road_H_N"] + t["stud_law_H_N"], rtol=1e-9, atol=1e-6)  # Fx_N: H
    n = read_history(run / "stages" / "roll" / "history.h5")["C_stud_law_active"].max()
    skid, spin = t["slip"] < -0.5, t["slip"] > 0.5
    assert t["stud_law_H_N"][skid].mean() < 0.0 < t["stud_law_H_N"][spin].mean()
    assert (abs(t["stud_law_Fx_N"]) <= 1.02 * F0 * n).all()  # no more than F_x per engaged stud
    assert abs(t["stud_law_H_N"][skid | spin]).mean() > 0.1 * F0 * n
    # the report counts the tire as studded by the law, and does not call its studs unresolved
    from fesnow.report import build_report
    rep = build_report([run], tmp_path / "report")
    assert any("stud force law" in n for n in rep["notes"])
    assert not any("studs are not resolved" in n for n in rep["notes"])
