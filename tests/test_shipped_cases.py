"""Every file in cases/ is a case or a sweep that validates as shipped: a case file loads (extends,
drop_stages and every key checked), a sweep file resolves all its points (each a valid case) and plans
its shared prefixes. The steady-slip study's plan is checked too: its slip points must share each tire's
chain to the run-in, or the study runs that chain once per point (about 30 core-minutes each)."""
from __future__ import annotations

import tomllib
from pathlib import Path

import pytest

from fesnow.build import build_model, load_case
from fesnow.case.errors import CaseError
from fesnow.sweep import load_sweep, prepare_sweep
from fesnow.wheel.travel import check_bed_length

CASES = Path(__file__).resolve().parents[1] / "cases"
FILES = sorted(CASES.glob("*.toml"))


def _is_sweep(path: Path) -> bool:
    with open(path, "rb") as f:
        return "sweep_version" in tomllib.load(f)


@pytest.mark.parametrize("path", [p for p in FILES if not _is_sweep(p)], ids=lambda p: p.name)
def test_shipped_case_loads(path):
    case = load_case(path)
    assert case.stages, f"{path.name}: no stage"


@pytest.mark.parametrize("path", [p for p in FILES if not _is_sweep(p) and "fine" not in p.name
                                  and load_case(p).data.get("wheel")], ids=lambda p: p.name)
def test_shipped_wheel_case_fits_its_bed(path):
    """What the run refuses before it starts, checked here: no rolling stage overruns its snow bed
    (the fine case's 1.38 M elements are checked by tests/test_fine_case.py)."""
    case = load_case(path)
    check_bed_length(case, build_model(case))


@pytest.mark.parametrize("path", [p for p in FILES if _is_sweep(p)], ids=lambda p: p.name)
def test_shipped_sweep_resolves(path, tmp_path):
    spec = load_sweep(path)
    plan = prepare_sweep(spec.base_case, spec.points, tmp_path, fixed=spec.fixed)
    assert len(plan.unique) == len(spec.points), f"{path.name}: two points resolve to the same case"


def test_steady_study_shares_each_tire_run_in(tmp_path):
    spec = load_sweep(CASES / "tire_on_snow_steady_sweep.toml")
    plan = prepare_sweep(spec.base_case, spec.points, tmp_path, fixed=spec.fixed)
    assert len(plan.unique) == 18
    run_in = [p for p in plan.prefixes.values() if p.stage_names[-1] == "run_in"]
    assert sorted(len(p.points) for p in run_in) == [6, 6, 6]
    assert all(plan.point_prefix[h] in {p.key for p in run_in} for h in plan.todo)


def test_a_broken_shipped_case_would_fail(tmp_path):
    """The negative control: the same loader rejects a copy of a shipped case with a misspelt key."""
    text = (CASES / "tire_on_snow_steady_point.toml").read_text().replace("extends = \"",
                                                                            f"extends = \"{CASES}/")
    bad = tmp_path / "bad.toml"
    bad.write_text(text.replace("duration_s = 0.28", "duraton_s = 0.28"))
    with pytest.raises(CaseError, match="duraton_s"):
        load_case(bad)
