"""``fesnow run --profile`` (explicit/profile.py): the same results to the byte with it and without it,
profile.json with the step's components whose shares add up to most of each stage's wall time, the
exclusive booking of nested calls, nothing left wrapped after a run, the flag passed to side-by-side
children."""
from __future__ import annotations

import json
import tomllib
from pathlib import Path

import pytest

from fesnow.cli import main
from fesnow.explicit.profile import StepProfile, component_label
from fesnow.run.side_by_side import child_command

from conftest import write_case

pytestmark = pytest.mark.usefixtures("one_thread")

CASE = Path(__file__).parent.parent / "cases" / "tread_block_on_snow.toml"


def short_tread_block(tmp_path) -> Path:
    """The tread block on snow (elements of two laws, a coupling, a two-pass contact pair, erosion,
    geostatic start) shortened to 0.5 ms per stage (about 130 steps each), the load's ramp with it, and
    the drag once more from the end of the press (``restart_from``: the step count starts again)."""
    d = tomllib.loads(CASE.read_text())
    for st in d["stage"]:
        st["duration_s"] = 5e-4
    d["amplitudes"]["press"]["t1_s"] = 5e-4
    d["stage"].append({**d["stage"][1], "name": "redrag", "restart_from": "press"})
    return write_case(tmp_path / "case.toml", d)


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("profile")
    path = short_tread_block(tmp)
    out = {}
    for name, extra in (("plain", []), ("profiled", ["--profile"])):
        out[name] = tmp / name
        assert main(["run", str(path), "--out", str(out[name]), "--quiet", "--no-plots", *extra]) == 0
    return out


def test_profile_changes_no_result(runs):
    """History CSVs and the run's per-stage steps and times equal to the byte with and without --profile."""
    a, b = runs["plain"], runs["profiled"]
    csvs = sorted(p.relative_to(a) for p in a.glob("stages/*/history.csv"))
    assert [str(p) for p in csvs] == ["stages/drag/history.csv", "stages/press/history.csv",
                                      "stages/redrag/history.csv"]
    for rel in csvs:
        assert (a / rel).read_bytes() == (b / rel).read_bytes(), f"{rel} differs with --profile"
    assert not (a / "profile.json").exists()


def test_profile_json_names_the_components_and_covers_the_stage(runs):
    prof = json.loads((runs["profiled"] / "profile.json").read_text())
    stages = {s["name"]: s for s in json.loads((runs["profiled"] / "run.json").read_text())["stages"]}
    assert list(prof) == ["press", "drag", "redrag"]
    for name, st in prof.items():
        comps = st["components"]
        for c in ("element block", "element snow", "gather into f_int", "contact block_snow",
                  "contact block_snow_pass2", "coupling backing", "external forces, pressures, gravity",
                  "central difference", "energies", "erosion (monitor)", "history sampling", "field output",
                  "checkpoints", "stage start", "stage end"):
            assert c in comps, f"stage {name}: no component {c!r} in {sorted(comps)}"
        assert st["steps"] == stages[name]["steps"] > 100
        assert all(c["seconds"] >= 0 and c["steps"] == st["steps"] for c in comps.values())
        share = sum(c["share"] for c in comps.values())
        assert 0.8 <= share <= 1.0 + 1e-12, f"stage {name}: the components cover {share:.3f} of the wall time"
        assert st["unattributed_s"] == pytest.approx(st["wall_s"] * (1.0 - share), abs=1e-9)
        assert comps["element snow"]["calls"] == st["steps"]


def test_nested_calls_are_booked_exclusively():
    """A wrapped call inside another one is taken off the outer component (fake clock: 1 s a tick)."""
    ticks = iter(range(100))
    prof = StepProfile(clock=lambda: float(next(ticks)))

    class Obj:
        def outer(self):
            return self.inner() + 1

        def inner(self):
            return 41

    o = Obj()
    prof.wrap(o, "outer", "outer")
    prof.wrap(o, "inner", "inner")
    prof.wrap(o, "inner", "again")  # already wrapped: left as it is
    prof.start_stage("s")            # tick 0
    assert o.outer() == 42           # outer 1..4, inner 2..3
    rec = prof.end_stage(steps=1)    # tick 5
    assert rec["seconds"] == {"inner": 1.0, "outer": 2.0} and rec["wall_s"] == 5.0
    prof.uninstall()
    assert "outer" not in vars(o) and "inner" not in vars(o)
    assert prof.as_json()["s"]["unattributed_s"] == 2.0


def _wrapped(runner) -> list:
    s = runner.solver
    objs = [s, runner, *runner.model.blocks, *s.force_terms, *s.constraints, *s.monitors]
    return [(type(o).__name__, k) for o in objs for k, v in vars(o).items() if getattr(v, "_fesnow_profiled", False)]


def test_no_wrapper_without_profile_nor_after_it(tmp_path):
    """Without --profile no method of the solver, its blocks, terms and monitors or the runner is
    wrapped while a stage runs (no timer); with it every wrapper is gone after the run."""
    from fesnow.build import load_case
    from fesnow.run.stages import RunInterrupted, StageRunner
    case = load_case(short_tread_block(tmp_path))
    plain = StageRunner(case, tmp_path / "plain", progress=False)
    seen = []
    plain.solver.attach(monitors=[type("Spy", (), {"after_step": lambda self, solver: seen.append(_wrapped(plain))})()])
    with pytest.raises(RunInterrupted):
        plain.run(stop_after_steps=3)
    assert seen == [[], [], []]
    prof = StageRunner(case, tmp_path / "prof", progress=False, profile=True)
    spied = []
    prof.solver.attach(monitors=[type("Spy", (), {"after_step": lambda self, solver: spied.append(_wrapped(prof))})()])
    with pytest.raises(RunInterrupted):
        prof.run(stop_after_steps=3)
    assert len(spied) == 3 and ("Solver", "step") in spied[0] and ("ElementBlock", "compute") in spied[0]
    assert _wrapped(prof) == []


def test_labels_and_side_by_side_flag():
    class NodeFacePair:
        name, kind = "tread_road", "node_face"

    class RigidBody:
        name, kind = "wheel", "rigid_body"

    assert component_label(NodeFacePair()) == "contact tread_road"
    assert component_label(RigidBody(), "constraint") == "rigid_body wheel (constraint)"
    assert "--profile" in child_command("a.toml", "A", no_plots=True, no_report=True, profile=True)
    assert "--profile" not in child_command("a.toml", "A", no_plots=True, no_report=True)
