"""`fesnow gap` on a tire model (cases/gap_tire_tiny.toml: a small tire swept from skid to spin on a rigid
road, docs/gap.md "Tire models"). The "measured" data are fesnow runs exported with `fesnow gap export`:
a tread-road mu of 0.36 against the model's 0.3 must be found as recalibration with mu near 0.36 and the
re-run must close most of the traction's held-out gap, as predicted; the negative control (the model's own mu, other numerics and
noise) must find no gap to attribute. Rows the tire model cannot predict are refused before any run."""
from __future__ import annotations

import csv
from pathlib import Path

import pytest

from fesnow.errors import CaseError
from fesnow.gap.diagnose import diagnose
from fesnow.gap.export import export_runs

ROOT = Path(__file__).parent.parent
TINY = ROOT / "cases" / "gap_tire_tiny.toml"
EFFECTS = ["friction_velocity"]
OTHER_NUMERICS = {"stage_defaults.mass_scaling.target_dt_s": 0.85e-5}


@pytest.fixture(scope="module")
def work(tmp_path_factory):
    return tmp_path_factory.mktemp("gap_tire")


def _measured(work: Path, name: str, keys: dict) -> Path:
    from fesnow.sweep.resolve import read_base_case
    from fesnow.sweep.runner import run_sweep
    raw, _ = read_base_case(TINY)
    res = run_sweep(raw, [{**OTHER_NUMERICS, **keys}], work / "generator", workers=1, threads=1, progress=False)
    assert list(res.table["status"]) == ["completed"], res.table["error"].tolist()
    out = work / f"{name}.csv"
    export_runs([work / "generator" / res.table["run_dir"][0]], out, noise_frac=0.02, seed=3)
    return out


def test_export_of_a_tire_run_is_one_condition_per_stage(work):
    """The rolling stage's traction.csv binned along the slip: tire channels against slip, the stage in
    its column, the load and studs as conditions; the exported health (energy_error) is not a condition."""
    from fesnow.gap.data import read_measured
    p = _measured(work, "nominal", {})
    rows = list(csv.DictReader(open(p)))
    assert {r["stage"] for r in rows} == {"roll"} and {r["x_name"] for r in rows} == {"slip"}
    assert {"Fx_Fz", "DP_Fz", "RR_Fz", "My_Nm"} <= {r["channel"] for r in rows}
    assert {float(r["load_N"]) for r in rows} == {3000.0} and {r["studs"] for r in rows} == {"none"}
    assert len({r["energy_error"] for r in rows}) == 1 and rows[0]["energy_error"] != ""
    m = read_measured(p)
    assert m.condition_groups() == [{"load_N": 3000.0, "studs": "none", "stage": "roll"}]
    slips = sorted({float(r["x"]) for r in rows if r["channel"] == "Fx_Fz"})
    assert slips[0] < -0.8 and slips[-1] > 0.8  # skid to spin


def test_rows_the_tire_model_cannot_predict_are_refused_before_any_run(work, tmp_path):
    good = work / "nominal.csv" if (work / "nominal.csv").is_file() else _measured(work, "nominal", {})
    text = good.read_text().splitlines()
    head = text[0].split(",")
    i_stage, i_ch = head.index("stage"), head.index("channel")
    for col, value, why in ((i_stage, "spin_up", "not a rolling stage of the model"),
                            (i_ch, "mu_apparent", "not an output of this tire model")):
        r = text[1].split(",")
        r[col] = value
        if value == "mu_apparent":
            r[head.index("x_name")] = "displacement_m"
        bad = tmp_path / f"bad_{value}.csv"
        bad.write_text("\n".join([text[0], r and ",".join(r)] + text[2:]) + "\n")
        with pytest.raises(CaseError, match=rf"bad_{value}.csv:2: .*{why}"):
            diagnose(bad, TINY, tmp_path / "d", effects=EFFECTS, cache_root=tmp_path / "cache", progress=False)
        assert not (tmp_path / "cache").exists()  # nothing was run


def test_mis_set_tread_road_friction_is_recalibration_and_the_rerun_closes_the_gap(work):
    """mu 0.36 on the road (the sliding parts of the sweep carry Fx/Fz near -mu): the diagnosis names
    recalibration, fits mu near 0.36 and the re-run at the fitted mu closes most of the held-out gap."""
    p = _measured(work, "mu", {"contact.tread_road.friction.mu": 0.36})
    res = diagnose(p, TINY, work / "d_mu", effects=EFFECTS, cache_root=work / "model", progress=False)
    assert res["significant_gap"]
    assert res["verdict"] == "recalibration", res["ranking"][:3]
    assert 0.33 < res["fitted"]["recalibration"]["mu"] < 0.39
    sh = res["shrinkage"]
    assert sh["realized"] is not None and sh["predicted_low"] <= sh["realized"] <= sh["predicted_high"], sh
    assert sh["fraction_closed"] > 0.2, sh  # all channels: RR/Fz on a road is ~0.006, its gap is numerical
    p = res["points"]
    held = [i for i, (c, cal) in enumerate(zip(p["channel"], p["calibration"])) if c == "Fx_Fz" and not cal]
    before = sum((p["measured"][i] - p["model"][i]) ** 2 for i in held)
    after = sum((p["measured"][i] - p["rerun"][i]) ** 2 for i in held)
    assert after < 0.4 * before, (before, after)  # the traction's held-out gap (squared) closes by > 60 %
    assert {r["region"] for r in res["regions"]} >= {"locked", "peak braking", "linear driving", "spinning"}


def test_the_model_against_its_own_runs_has_no_gap_to_attribute(work):
    """Negative control: the model's own mu with other numerics and 2 % noise: verdict none."""
    p = work / "nominal.csv" if (work / "nominal.csv").is_file() else _measured(work, "nominal", {})
    res = diagnose(p, TINY, work / "d_none", effects=EFFECTS, cache_root=work / "model", progress=False)
    assert res["verdict"] == "none", (res["ranking"][:3], [r for r in res["regions"] if r["significant"]][:3])


def test_a_row_without_stage_compares_with_the_steady_points_or_the_one_sweep():
    """The default curve of a tire model: its steady-slip stages (all of them), else its one sweep stage;
    with two sweep stages a row must name one (refused with its line, before any run)."""
    from fesnow.gap.data import parse_measured
    from fesnow.gap.tire import check_rows, default_stages

    def case(*modes):
        return {"wheel": {"body": "wheel"},
                "stage": [{"name": "load", "wheel": {"mode": "load"}}] +
                         [{"name": f"s{i}", "wheel": {"mode": m}} for i, m in enumerate(modes)]}
    assert default_stages(case("sweep")) == ["s0"]
    assert default_stages(case("sweep", "steady_slip", "steady_slip")) == ["s1", "s2"]
    assert default_stages(case("sweep", "sweep")) is None
    m = parse_measured("channel,x_name,x,value,sigma\nFx_Fz,slip,0.1,0.2,0.01\n", "m.csv")
    check_rows(case("sweep"), m, "model.toml")
    with pytest.raises(CaseError, match=r"m.csv:2: the row has no stage column and the model has several sweep"):
        check_rows(case("sweep", "sweep"), m, "model.toml")
    with pytest.raises(CaseError, match=r"no rolling stage"):
        check_rows(case(), m, "model.toml")


def test_a_failed_refinement_run_is_reported_and_left_out(work, tmp_path):
    """A variant run that fails (here a refinement with an energy-balance limit no run can meet) is not
    lost and does not stop the diagnosis: it is in ``failed_runs`` with its error and the screen uses the
    refinements that ran; a failed base run stops the diagnosis with the error."""
    model = tmp_path / "model.toml"
    model.write_text(f'extends = "{TINY}"\n[gap.numerics.broken]\n"solver.energy_error_limit" = 1e-12\n')
    p = work / "nominal.csv" if (work / "nominal.csv").is_file() else _measured(work, "nominal", {})
    res = diagnose(p, model, tmp_path / "d", effects=[], cache_root=tmp_path / "cache", progress=False)
    assert list(res["failed_runs"]) == ["num:broken"]
    assert "energy-balance error" in res["failed_runs"]["num:broken"]
    assert list(res["numerical"]) == ["dt_fine"] and res["verdict"] in ("none", "recalibration")
    base = tmp_path / "base.toml"
    base.write_text(f'extends = "{TINY}"\n[solver]\nenergy_error_limit = 1e-12\n')
    with pytest.raises(CaseError, match=r"the base model run failed .*energy-balance error"):
        diagnose(p, base, tmp_path / "d2", effects=[], cache_root=tmp_path / "cache", progress=False)
