"""The measured-data CSV format of `fesnow gap` (docs/gap.md): reading, replicates, every bad row reported
with its line number (nothing dropped), the [gap] condition mapping; `fesnow gap export` of a tread-block
run read back; the pure metrics (area metric, regions)."""
from __future__ import annotations

import csv
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from fesnow.gap.data import GapDataError, parse_measured, read_measured
from fesnow.gap.metrics import area_metric, region_table
from fesnow.gap.model import bin_means, read_model
from fesnow.gap.regions import regions, slip_band

ROOT = Path(__file__).parent.parent
TINY = ROOT / "cases" / "gap_block_tiny.toml"
HEAD = "channel,x_name,x,value,sigma,load_N,inflation_pa,speed_mps,temperature_c,snow_density_kgpm3,snow_depth_m,studs"


def test_good_rows_replicates_and_extra_columns():
    text = (HEAD + ",site,replicate\n"
            "mu_apparent,displacement_m,0.001,0.40,0.02,20,,1.0,-5,,,none,A,1\n"
            "mu_apparent,displacement_m,0.001,0.44,0.02,20,,1.0,-5,,,none,A,2\n"
            "mu_apparent,displacement_m,0.001,0.42,,20,,1.0,-5,,,none,A,3\n"
            "sinkage_m,displacement_m,0.001,0.002,1e-4,20,,1.0,-5,,,none,A,\n"
            "\n"
            "Fx_Fz,slip,0.1,0.3,0.05,4500,2.4e5,2.0,-5,200,0.15,extended,B,\n")
    m = parse_measured(text)
    assert len(m) == 3
    i = m.channel.index("mu_apparent")
    assert m.value[i] == pytest.approx(0.42)
    # sigma of the mean: hypot(scatter, given sigma) / sqrt(n)
    assert m.sigma[i] == pytest.approx(np.hypot(0.02, 0.02) / np.sqrt(3))
    assert m.lines[i] == [2, 3, 4]
    assert m.extra_columns == ["site"]
    assert m.conditions[m.channel.index("Fx_Fz")]["studs"] == "extended"
    assert len(m.condition_groups()) == 2  # site A / B, and the tire row's other conditions


def test_every_bad_row_is_reported_with_its_line_number():
    text = (HEAD + "\n"
            "mu_apparent,displacement_m,0.001,0.40,0.02,20,,1.0,-5,,,none\n"      # 2 good
            "mu_apparant,displacement_m,0.001,0.40,0.02,20,,1.0,-5,,,none\n"      # 3 unknown channel
            "mu_apparent,displacement_m,0.002,abc,0.02,20,,1.0,-5,,,none\n"       # 4 non-numeric value
            "mu_apparent,displacement_m,0.003,0.40,-0.01,20,,1.0,-5,,,none\n"     # 5 negative sigma
            "mu_apparent,displacement_m,0.004,0.40,0.02,20,2.4e5,1.0,-5,,,none\n"  # 6 unmapped condition
            "mu_apparent,displacement_m,0.005,0.40,0.02,20,,1.0,-5,,,extended\n"   # 7 fixed condition differs
            "mu_apparent,slip,0.1,0.40,0.02,20,,1.0,-5,,,none\n")                 # 8 wrong x axis
    with pytest.raises(GapDataError) as e:
        parse_measured(text, "m.csv", mapped={"load_N", "speed_mps", "temperature_c"}, fixed={"studs": "none"})
    msg = str(e.value)
    assert "6 bad rows" in msg
    for ln, what in [(3, "unknown channel"), (4, "value = 'abc'"), (5, "cannot be negative"),
                     (6, "inflation_pa = 240000.0: no model key maps"), (7, "the model holds studs = 'none'"),
                     (8, "x_name = 'slip'")]:
        assert f"m.csv:{ln}:" in msg and what in msg, (ln, what, msg)
    assert "m.csv:2:" not in msg  # the good row is not blamed
    assert "did you mean 'mu_apparent'" in msg


def test_no_sigma_and_no_replicates_is_an_error_not_a_silent_default():
    with pytest.raises(GapDataError, match=r"m.csv:2: sigma is empty"):
        parse_measured(HEAD + "\nmu_apparent,displacement_m,0.001,0.40,,20,,1.0,-5,,,none\n", "m.csv")
    with pytest.raises(GapDataError, match="header lacks"):
        parse_measured("channel,x,value\nmu_apparent,0,1\n", "m.csv")


def test_cli_reports_bad_rows_without_traceback(tmp_path):
    f = tmp_path / "bad.csv"
    f.write_text(HEAD + "\nmu_apparent,displacement_m,0.001,0.40,-1,20,,1.0,-5,,,none\n")
    r = subprocess.run([sys.executable, "-m", "fesnow", "gap", "--measured", str(f), "--model", str(TINY),
                        "--out", str(tmp_path / "o")], capture_output=True, text=True,
                       env={**os.environ, "NUMBA_NUM_THREADS": "1"})
    assert r.returncode == 2, r.stderr
    assert f"{f}:2: sigma = '-1'" in r.stderr
    assert "Traceback" not in r.stderr
    assert not (tmp_path / "o" / "gap.json").exists()


def test_the_model_gap_table_maps_conditions():
    raw, spec = read_model(TINY)
    assert spec.conditions["load_N"]["scale"] == -1.0
    assert set(spec.conditions) == {"load_N", "speed_mps", "temperature_c"}
    from fesnow.gap.model import condition_keys
    k = condition_keys(spec, {"load_N": 25.0, "speed_mps": 1.5, "studs": "none"})
    assert k == {"stage.press.rigid[1].value": -25.0, "stage.drag.rigid[1].value": -25.0,
                 "stage.drag.rigid[2].value": 1.5}


def test_gap_table_schema_refuses_bad_ranges(tmp_path):
    from fesnow.case.load import validate_case
    from fesnow.errors import CaseError
    from fesnow.sweep.resolve import read_base_case
    raw, p = read_base_case(TINY)
    raw["gap"]["recalibrate"]["mu"]["lo"] = 0.5
    with pytest.raises(CaseError, match=r"gap.recalibrate.mu: needs lo <= nominal <= hi"):
        validate_case(raw, p)
    raw, p = read_base_case(TINY)
    raw["gap"]["conditons"] = {}
    with pytest.raises(CaseError, match=r"gap.conditons: unknown key \(did you mean 'conditions'\?\)"):
        validate_case(raw, p)


def test_area_metric_and_regions():
    # a far-off prediction: the area is the distance; a prediction at the mean: sigma sqrt(2/pi)
    assert area_metric(1.0, 0.01, 0.0) == pytest.approx(1.0)
    assert area_metric(0.0, 2.0, 0.0) == pytest.approx(2.0 * np.sqrt(2 / np.pi))
    assert slip_band(-1.0) == "locked" and slip_band(0.0) == "free rolling" and slip_band(0.2) == "peak driving"
    r = regions(["displacement_m"] * 4, np.array([0.001, 0.002, 0.005, 0.007]))
    assert r == ["onset", "onset", "steady", "steady"]
    # significance: a gap of 5 sigma in one cell, none in the other
    ch = np.array(["mu"] * 4)
    rg = np.array(["onset", "onset", "steady", "steady"])
    rows = region_table(ch, rg, np.zeros(4, int), ["c"], np.array([1.0, 1.0, 1.5, 1.5]), np.full(4, 0.1),
                        np.array([1.0, 1.0, 1.0, 1.0]), np.zeros(4), {"mu": 1.0})
    assert [q["significant"] for q in rows] == [False, True]
    assert rows[1]["gap"] == pytest.approx(0.5) and rows[1]["uncertainty"] == pytest.approx(0.1 / np.sqrt(2))
    assert bin_means(np.array([0.0, 0.1, 0.2, 0.3]), np.array([1.0, 3.0, 5.0, 7.0]), np.array([0.05, 0.25])).tolist() \
        == [2.0, 6.0]


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory):
    run = tmp_path_factory.mktemp("tiny") / "run"
    r = subprocess.run([sys.executable, "-m", "fesnow", "run", str(TINY), "--out", str(run)], capture_output=True,
                       text=True, env={**os.environ, "NUMBA_NUM_THREADS": "1"})
    assert r.returncode == 0, r.stderr[-2000:]
    return run


def test_export_round_trip_and_noise(tiny_run, tmp_path):
    from fesnow.gap.export import export_runs
    from fesnow.gap.model import block_curves
    raw, spec = read_model(TINY)
    out = tmp_path / "m.csv"
    n = export_runs([tiny_run], out)
    m = read_measured(out, spec.mapped, spec.fixed)
    assert n == len(m) == 24  # 3 channels x 8 bins
    assert m.condition_groups() == [{"load_N": 20.0, "speed_mps": 1.0, "temperature_c": -5.0, "studs": "none"}]
    x, mu = block_curves(tiny_run)["mu_apparent"]
    i = [k for k, c in enumerate(m.channel) if c == "mu_apparent"]
    assert np.allclose(m.value[i], bin_means(x, mu, m.x[i]), rtol=1e-12)
    a = tmp_path / "a.csv"
    b = tmp_path / "b.csv"
    export_runs([tiny_run], a, noise_frac=0.05, seed=1)
    export_runs([tiny_run], b, noise_frac=0.05, seed=2)
    ma, mb = read_measured(a), read_measured(b)
    assert not np.allclose(ma.value, mb.value)
    assert np.allclose(ma.sigma[i], 0.05 * np.mean(np.abs(m.value[i])), rtol=1e-9)
    # the CLI: last line one JSON object
    r = subprocess.run([sys.executable, "-m", "fesnow", "gap", "export", str(tiny_run), "--out", str(tmp_path / "c.csv")],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert json.loads(r.stdout.strip().splitlines()[-1])["rows"] == 24


def test_budget_is_checked_before_anything_runs(tmp_path):
    from fesnow.errors import CaseError
    from fesnow.gap.diagnose import diagnose
    f = tmp_path / "m.csv"
    f.write_text(HEAD + "\n" + "".join(f"mu_apparent,displacement_m,{x},0.4,0.02,{L},,1.0,-5,,,none\n"
                                      for L in (20, 28) for x in (0.001, 0.003, 0.005)))
    with pytest.raises(CaseError, match=r"--budget 5: this diagnosis needs 13 solver runs"):
        diagnose(f, TINY, tmp_path / "d", effects=["friction_velocity"], budget=5, cache_root=tmp_path / "c",
                 progress=False)
    assert not (tmp_path / "c").exists() or not any((tmp_path / "c").rglob("point.json"))
    with pytest.raises(CaseError, match=r"--effects: unknown effect 'friction_speed'"):
        diagnose(f, TINY, tmp_path / "d", effects=["friction_speed"], cache_root=tmp_path / "c", progress=False)


def test_real_data_files_read_and_channels_the_model_lacks_are_refused_before_any_run(tmp_path):
    """data/: each file reads in the format (with its source column); the CRREL envelope is no output of
    the tread-block model, which the diagnosis says, naming the line, before running anything."""
    from fesnow.errors import CaseError
    from fesnow.gap.diagnose import diagnose
    n = {f.name: len(read_measured(f)) for f in sorted((ROOT / "data").glob("*.csv"))}
    assert n == {"crrel_95_7_compaction.csv": 4, "sae_1996_vehicle_traction.csv": 4, "thesis_stud_ratio.csv": 3}
    assert all("source" in read_measured(f).extra_columns for f in (ROOT / "data").glob("*.csv"))
    with pytest.raises(CaseError, match=r"crrel_95_7_compaction.csv:2: channel 'rut_density_kgpm3' .* nothing was run"):
        diagnose(ROOT / "data" / "crrel_95_7_compaction.csv", TINY, tmp_path / "d", cache_root=tmp_path / "c",
                 progress=False)
    assert not (tmp_path / "c").exists()


def test_export_of_a_tire_run_bins_the_slip_and_follows_the_studs(tmp_path):
    """A tire run directory (case.toml, run.json, traction.csv per stage; made here, no solver run): each
    sweep stage's channels binned along the slip (0.1 wide), a steady-slip stage one row per channel at its
    measuring window's mean slip, the stage as a condition column and the health (energy_error) as a
    column that is not a condition, the studs retracted until the stage that extends them; a stage that
    does not roll is not exported."""
    from fesnow.gap.export import export_runs
    run = tmp_path / "tire"
    run.mkdir()
    (run / "case.toml").write_text(
        'schema_version = 1\n[mesh]\ngenerator = "tire"\n[wheel]\naxle = "axle"\n'
        '[[stage]]\nname = "load"\n[stage.wheel]\nmode = "load"\nvertical_load_N = 4000.0\n'
        '[[stage]]\nname = "roll_retracted"\n[stage.wheel]\nmode = "sweep"\n'
        '[[stage]]\nname = "extend_studs"\n[[stage.extend]]\ngroup = "studs"\n'
        '[[stage]]\nname = "roll_extended"\n[stage.wheel]\nmode = "sweep"\n'
        '[[stage]]\nname = "steady"\n[stage.wheel]\nmode = "steady_slip"\n')
    stages = []
    cols = ["time_s", "slip", "V_mps", "Fx_Fz", "DP_Fz", "RR_Fz", "My_Nm", "sinkage_m", "contact_area_m2"]
    for k, name in enumerate(["load", "roll_retracted", "extend_studs", "roll_extended", "steady"]):
        d = run / "stages" / name
        d.mkdir(parents=True)
        rolls = name.startswith("roll")
        slip = np.linspace(-0.3, 0.3, 61) if name != "steady" else 0.2 + 0.01 * np.linspace(-1.0, 1.0, 61)
        rows = [[0.01 * i, float(s) if rolls or name == "steady" else 0.0, 2.0 if rolls else 0.0,
                 0.5 * s + 0.1 * k, 0.4 * s, 0.05, 10 * s, 0.02, 0.01] for i, s in enumerate(slip)]
        (d / "traction.csv").write_text(",".join(cols) + "\n" + "\n".join(",".join(repr(float(v)) for v in r) for r in rows) + "\n")
        st = {"name": name, "health": {"energy_error": 0.001 * (k + 1)}}
        if name == "steady":  # the measuring window: the last 21 samples (t = 0.4 ... 0.6 s)
            st["wheel"] = {"measure_window_s": [0.4, 0.6]}
        stages.append(st)
    (run / "run.json").write_text(json.dumps({"stages": stages}))
    out = tmp_path / "t.csv"
    n = export_runs([run], out)
    m = read_measured(out)
    assert n == len(m) == 2 * 6 * 6 + 6  # 2 sweep stages x 6 channels x 6 slip bins + the steady point
    groups = m.condition_groups()
    assert [(g["stage"], g["studs"], g["load_N"]) for g in groups] == [
        ("roll_retracted", "retracted", 4000.0), ("roll_extended", "extended", 4000.0), ("steady", "extended", 4000.0)]
    assert all("energy_error" not in g for g in groups)
    with open(out) as f:
        assert {r["energy_error"] for r in csv.DictReader(f)} == {"0.002", "0.004", "0.005"}
    st = [j for j, (c, g) in enumerate(zip(m.channel, m.group_index())) if c == "Fx_Fz" and g == 2]
    sw = float(np.mean(0.2 + 0.01 * np.linspace(-1.0, 1.0, 61)[40:]))  # the window's samples only
    assert len(st) == 1 and m.x[st[0]] == pytest.approx(sw)  # the window's mean slip, not a bin centre
    assert m.value[st[0]] == pytest.approx(0.5 * sw + 0.4)
    i = [j for j, (c, g) in enumerate(zip(m.channel, m.group_index())) if c == "Fx_Fz" and g == 0]
    assert np.allclose(m.x[i], [-0.25, -0.15, -0.05, 0.05, 0.15, 0.25])
    assert np.allclose(m.value[i], 0.5 * m.x[i] + 0.1, atol=0.01)  # bin means of a linear curve
