"""The command line and the stage runner: ``fesnow check`` estimates, ``fesnow run`` outputs, interrupted
and resumed runs (simulated with ``stop_after_steps`` and with a real SIGINT), thread-count
independence, and runs stopped by an inverted element, a NaN or runaway energy."""
from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from fesnow.build import load_case
from fesnow.cli import main
from fesnow.explicit.protocol import Constraint, ForceTerm
from fesnow.explicit.solver import Solver, SolverError
from fesnow.run.stages import RunInterrupted, StageRunner
from fesnow.io.checkpoint import load_checkpoint
from fesnow.io.history import read_history

from conftest import block_case, box_model, write_case

pytestmark = pytest.mark.usefixtures("one_thread")

STAGES = ("press", "release")


def resume_case() -> dict:
    """Two stages: a quasi-static press by dynamic relaxation (kinetic damping) and a dynamic release."""
    case = block_case()
    case["stage"][0]["kind"] = "quasi_static"
    case["stage"][1]["initial_velocity"] = [{"set": "top", "velocity_mps": [0.05, 0.0, 0.0]}]
    case["stage"][1]["duration_s"] = 0.004
    return case


def end_states(run: Path) -> dict:
    return {st: load_checkpoint(run / "stages" / st / "end_state.h5", flat=True) for st in STAGES}


def assert_same_run(a: Path, b: Path, rtol: float = 0.0) -> float:
    """End states and histories of two run directories equal (bitwise for rtol = 0); returns the largest
    relative difference seen."""
    worst = 0.0
    for st in STAGES:
        (A, ma), (B, mb) = (load_checkpoint(d / "stages" / st / "end_state.h5", flat=True) for d in (a, b))
        assert sorted(A) == sorted(B)
        for k in A:
            x, y = np.asarray(A[k], float), np.asarray(B[k], float)
            d = np.abs(x - y).max(initial=0.0) / max(np.abs(x).max(initial=0.0), 1e-300)
            worst = max(worst, d)
            assert d <= rtol, f"stage {st}: end_state array {k!r} differs by {d:.2e} relative (tol {rtol:g})"
        for k in ("t", "step", "buf"):
            assert ma["state"][k] == mb["state"][k], f"stage {st}: state {k} differs"
        for k, v in ma["state"]["energy"].items():
            w = mb["state"]["energy"][k]
            assert abs(v - w) <= rtol * max(abs(v), 1e-300), f"stage {st}: energy {k} {v!r} vs {w!r}"
        ha, hb = read_history(a / "stages" / st / "history.h5"), read_history(b / "stages" / st / "history.h5")
        assert list(ha) == list(hb) and len(ha["time"]) == len(hb["time"]), f"stage {st}: history rows differ"
        for k in ha:
            d = np.abs(ha[k] - hb[k]).max(initial=0.0) / max(np.abs(ha[k]).max(initial=0.0), 1e-300)
            worst = max(worst, d)
            assert d <= rtol, f"stage {st}: history column {k!r} differs by {d:.2e} (tol {rtol:g})"
    ha, hb = ({s["name"]: s.get("health", {}) for s in json.loads((d / "run.json").read_text())["stages"]}
              for d in (a, b))
    for st in STAGES:  # the stage health (the smallest corner Jacobian) survives the interrupts too
        for k in ("min_scaled_corner_jacobian", "min_corner_jacobian_element", "min_corner_jacobian_time"):
            assert ha[st].get(k) == hb[st].get(k), f"stage {st}: health {k} {ha[st].get(k)} vs {hb[st].get(k)}"
    return worst


# --- fesnow check ---------------------------------------------------------------------------

def test_check_prints_counts_memory_stable_dt_and_estimates(tmp_path, capsys):
    case = block_case()  # 3 x 3 x 2 elements of 10 mm, Mooney-Rivlin tread
    path = write_case(tmp_path / "case.toml", case)
    assert main(["check", str(path)]) == 0
    out = capsys.readouterr().out
    m = re.search(r"nodes: (\d+)\s+elements: (\d+)\s+blocks: (\d+)", out)
    assert m and tuple(map(int, m.groups())) == (48, 18, 1), out
    mem = re.search(r"memory \(model \+ state\): ([\d.]+) MiB", out)
    from fesnow.build import build_model
    model = build_model(load_case(path))
    assert mem and abs(float(mem.group(1)) - model.nbytes() / 2 ** 20) < 0.051, out
    dt = float(re.search(r"stable time step: ([\d.eE+-]+) s", out).group(1))
    # independent: cube of side h, FB length h/sqrt(3), c = sqrt((K + 4 mu/3)/rho), bulk viscosity at rest
    law = model.blocks[0].law
    K, G = law.moduli(model.blocks[0].params)
    c = np.sqrt((K + 4 * G / 3) / 850.0)
    Le, b1 = 0.01 / np.sqrt(3), 0.06
    dt_ref = 0.9 * Le / (b1 * c + np.sqrt((b1 * c) ** 2 + c * c))
    assert abs(dt / dt_ref - 1) < 1e-3, f"stable dt {dt:.4g} s vs {dt_ref:.4g} s (tol 1e-3)"
    assert "ns per element-cycle" in out
    for st in case["stage"]:
        line = re.search(rf"stage '{st['name']}': dynamic, {st['duration_s']:g} s, about (\d+) steps at "
                         rf"([\d.eE+-]+) s, about ([\d.]+) s", out)
        assert line, f"no estimate line for stage {st['name']!r} in {out!r}"
        steps = int(line.group(1))
        assert steps == int(np.ceil(st["duration_s"] / dt)) or abs(steps - st["duration_s"] / dt) < 2
    assert "estimated total" in out and out.strip().endswith("case is valid")


# --- fesnow run -----------------------------------------------------------------------------

def test_run_writes_run_json_histories_fields_end_states_and_plots(tmp_path, capsys):
    path = write_case(tmp_path / "case.toml", block_case())
    out = tmp_path / "run"
    assert main(["run", str(path), "--out", str(out), "--quiet"]) == 0
    text = capsys.readouterr().out
    info = json.loads((out / "run.json").read_text())
    assert info["status"] == "completed" and info["nodes"] == 48 and info["elements"] == 18
    assert [s["name"] for s in info["stages"]] == list(STAGES)
    assert (out / "case.toml").read_text() == path.read_text()
    for s in info["stages"]:
        d = out / "stages" / s["name"]
        assert s["status"] == "completed" and s["steps"] > 0 and "energy_error" in s["health"]
        for f in ("history.h5", "history.csv", "fields.xdmf", "end_state.h5", "history.png"):
            assert (d / f).is_file() and (d / f).stat().st_size > 0, f"missing {d / f}"
        h5, csv = read_history(d / "history.h5"), read_history(d / "history.csv")
        assert list(h5) == list(csv) and all(np.array_equal(h5[k], csv[k]) for k in h5), "csv != h5"
        for col in ("time", "E_kin", "E_int", "E_hg", "E_visc", "W_ext", "energy_error"):
            assert col in h5, f"history lacks {col}"
        xdmf = (d / "fields.xdmf").read_text()
        for name in ("displacement", "velocity", "stress", "mises", "pressure"):
            assert f'Name="{name}"' in xdmf, f"fields.xdmf lacks {name}"
        for ref in re.findall(r">\s*([^<>\s]+\.h5):", xdmf):
            assert (d / ref).is_file(), f"fields.xdmf references missing {ref}"
        arrays, meta = load_checkpoint(d / "end_state.h5", flat=True)
        assert meta["stage"] == s["name"] and "u" in arrays and np.isfinite(arrays["u"]).all()
    assert "plot:" in text and "results in" in text
    assert "RF_top_z" in read_history(out / "stages" / "press" / "history.h5")


# --- interrupt and resume -------------------------------------------------------------------

def test_interrupted_and_resumed_run_equals_uninterrupted_bitwise(tmp_path, capsys):
    """Interrupt every 100 steps (StageRunner.run(stop_after_steps=100) raises RunInterrupted after
    writing the checkpoint; the quasi-static stage is interrupted during dynamic relaxation), resume
    with StageRunner(..).run(resume=True) and finally with ``fesnow run --resume DIR``: the end states
    and histories equal an uninterrupted run bit for bit (same thread count)."""
    path = write_case(tmp_path / "case.toml", resume_case())
    case = load_case(path)
    ref = tmp_path / "ref"
    StageRunner(case, ref, progress=False).run()
    run = tmp_path / "run"
    interrupts = 0
    with pytest.raises(RunInterrupted):
        StageRunner(case, run, progress=False).run(stop_after_steps=100)
    interrupts += 1
    info = json.loads((run / "run.json").read_text())
    assert info["status"] == "interrupted" and (run / "checkpoint.h5").is_file()
    stages_seen = set()
    for _ in range(50):
        ck = load_checkpoint(run / "checkpoint.h5", flat=True)[1]
        stages_seen.add(int(ck["stage_index"]))
        try:
            StageRunner(case, run, progress=False).run(resume=True, stop_after_steps=100)
            break
        except RunInterrupted:
            interrupts += 1
    assert stages_seen >= {0, 1}, f"interrupts fell in stages {stages_seen} only"
    # once more from an interrupted state, completed through the command line
    run2 = tmp_path / "run2"
    (run2).mkdir()
    (run2 / "case.toml").write_text(path.read_text())
    with pytest.raises(RunInterrupted):
        StageRunner(load_case(run2 / "case.toml"), run2, progress=False).run(stop_after_steps=97)
    assert main(["run", "--resume", str(run2), "--quiet", "--no-plots"]) == 0
    capsys.readouterr()
    assert json.loads((run2 / "run.json").read_text())["status"] == "completed"
    assert_same_run(ref, run, rtol=0.0)
    assert_same_run(ref, run2, rtol=0.0)
    print(f"resume: {interrupts} interrupts, end states and histories bitwise equal")


def _env(threads: int) -> dict:
    env = dict(os.environ)
    env["NUMBA_NUM_THREADS"] = str(threads)
    return env


def test_thread_count_does_not_change_the_result(tmp_path):
    """The same case run in subprocesses with NUMBA_NUM_THREADS=1 and 2 agrees to 1e-12 relative
    (the kernels reduce over a fixed chunking, so it is in fact expected to be bitwise)."""
    path = write_case(tmp_path / "case.toml", resume_case())
    runs = {}
    for n in (1, 2):
        runs[n] = tmp_path / f"t{n}"
        p = subprocess.run([sys.executable, "-m", "fesnow", "run", str(path), "--out", str(runs[n]), "--quiet",
                            "--no-plots"], env=_env(n), capture_output=True, text=True, timeout=300)
        assert p.returncode == 0, p.stderr[-2000:]
    worst = assert_same_run(runs[1], runs[2], rtol=1e-12)
    print(f"threads 1 vs 2: largest relative difference {worst:.1e} (bitwise: {worst == 0.0})")


def long_case() -> dict:
    """A block ringing for 100 s; its first checkpoint (and history flush) comes at step 1500 whatever the
    machine's load (by the wall clock it would come after 10 s, a few hundred steps on a loaded machine)."""
    case = block_case(solver={"first_checkpoint_s": 1e6, "first_checkpoint_steps": 1500})
    case["stage"] = [{"name": "ring", "kind": "dynamic", "duration_s": 100.0,
                      "bc": [{"set": "bottom", "dof": ["x", "y", "z"], "type": "fixed"}],
                      "initial_velocity": [{"set": "top", "velocity_mps": [0.2, 0.0, -0.1]}],
                      "output": {"history_interval_s": 2e-4, "field_interval_s": 0.05}}]
    return case


def test_sigint_writes_checkpoint_and_resume_continues_bitwise(tmp_path):
    """A real Ctrl-C: SIGINT to ``python -m fesnow run`` stops it with exit code 130, status
    "interrupted" and a checkpoint at step S. Resuming it for 300 steps gives the same state, bit for bit,
    as a fresh run stopped at step S + 300."""
    path = write_case(tmp_path / "case.toml", long_case())
    run = tmp_path / "run"
    p = subprocess.Popen([sys.executable, "-m", "fesnow", "run", str(path), "--out", str(run), "--quiet",
                          "--no-plots"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        t0 = time.time()
        while time.time() - t0 < 180:  # stepping: the first checkpoint (step 1500, long_case) is written
            if (run / "checkpoint.h5").is_file():
                break
            assert p.poll() is None, p.stderr.read()[-2000:]
            time.sleep(0.02)
        p.send_signal(signal.SIGINT)
        _, err = p.communicate(timeout=120)
    finally:
        if p.poll() is None:
            p.kill()
    assert p.returncode == 130, f"exit code {p.returncode}, stderr {err[-2000:]}"
    assert "--resume" in err
    info = json.loads((run / "run.json").read_text())
    assert info["status"] == "interrupted", info
    arrays, meta = load_checkpoint(run / "checkpoint.h5", flat=True)
    S = int(meta["state"]["step"])
    assert S > 1000 and int(meta["stage_index"]) == 0
    case = load_case(path)
    with pytest.raises(RunInterrupted):
        StageRunner(case, run, progress=False).run(resume=True, stop_after_steps=300)
    ref = tmp_path / "ref"
    with pytest.raises(RunInterrupted):
        StageRunner(case, ref, progress=False).run(stop_after_steps=S + 300)
    A, ma = load_checkpoint(run / "checkpoint.h5", flat=True)
    B, mb = load_checkpoint(ref / "checkpoint.h5", flat=True)
    assert ma["state"]["step"] == mb["state"]["step"] == S + 300
    for k in B:
        assert np.array_equal(A[k], B[k]), f"checkpoint array {k!r} differs after SIGINT + resume"
    assert ma["state"]["energy"] == mb["state"]["energy"]
    ha, hb = read_history(run / "stages" / "ring" / "history.h5"), read_history(ref / "stages" / "ring" / "history.h5")
    assert all(np.array_equal(ha[k], hb[k]) for k in hb), "history differs after SIGINT + resume"
    print(f"SIGINT at step {S} (t = {meta['state']['t']:.4g} s): resumed +300 steps bitwise equal")


# --- runs that must stop ----------------------------------------------------------------------

def crush_case() -> dict:
    """A laterally confined compressible block (linear elastic, nu = 0.3) whose top face is driven down
    at 2 m/s for 20 ms, five times its height: the top elements invert after about 10 ms."""
    case = block_case(material={"law": "linear_elastic", "density": 1000.0, "E": 1e6, "nu": 0.3})
    case["sets"].update({"x1": {"from": "xmax"}, "y1": {"from": "ymax"}})
    st = case["stage"][0]
    st["bc"] = [{"set": "bottom", "dof": "z", "type": "fixed"}, {"set": "x0", "dof": "x", "type": "fixed"},
                {"set": "y0", "dof": "y", "type": "fixed"}, {"set": "x1", "dof": "x", "type": "fixed"},
                {"set": "y1", "dof": "y", "type": "fixed"},
                {"set": "top", "dof": "z", "type": "velocity", "value": -2.0}]
    st["duration_s"] = 0.02
    return case


def test_inverted_element_stops_with_exit_3_and_keeps_last_good_state(tmp_path, capsys):
    path = write_case(tmp_path / "case.toml", crush_case())
    out = tmp_path / "run"
    rc = main(["run", str(path), "--out", str(out), "--quiet", "--no-plots"])
    err = capsys.readouterr().err
    assert rc == 3, f"exit code {rc}, stderr {err!r}"
    m = re.search(r"inverted element \(J <= 0\) in element (\d+) of part 'block' .* at t = ([\d.eE+-]+) s, step (\d+)",
                  err)
    assert m, f"message does not name element, part and time: {err!r}"
    t_fail, step_fail = float(m.group(2)), int(m.group(3))
    info = json.loads((out / "run.json").read_text())
    assert info["status"] == "failed" and "last_good_state.h5" in info["message"]
    assert info["stages"][0]["status"] == "failed"
    arrays, meta = load_checkpoint(out / "last_good_state.h5", flat=True)
    assert meta["reason"] == "error" and 0 <= meta["state"]["step"] < step_fail  # (copied every 200 steps)
    assert meta["state"]["t"] <= t_fail * (1 + 1e-5)  # the message prints t to 6 digits
    assert all(np.isfinite(arrays[k]).all() for k in ("u", "v"))
    # the kept state is good: its elements are not inverted
    from fesnow.build import build_model
    m2 = build_model(load_case(path))
    b = m2.blocks[0]
    F = np.eye(3) + np.einsum("eai,eaj->eij", arrays["u"][b.conn], b.G)
    assert np.linalg.det(F).min() > 0
    print(f"inverted element stopped the run at step {step_fail}, t = {t_fail:.4g} s; last good state step "
          f"{meta['state']['step']}")


class _NaNAt(ForceTerm):
    """A force term that puts a NaN into the external force of one node at one step."""

    def __init__(self, step, node=-1):
        self.step, self.node = step, node

    def add_forces(self, solver, dt):
        if solver.state.step == self.step:
            solver.state.fext[self.node, 0] = np.nan

    def energy(self):
        return 0.0


def test_nan_stops_the_run_naming_element_part_and_time(tmp_path):
    """A NaN put into the external force at step 250 reaches the displacements after that update; the
    next step must stop naming element, part, time and the NaN, keeping the state of step 200."""
    case = long_case()
    case["stage"][0]["duration_s"] = 0.02
    path = write_case(tmp_path / "case.toml", case)
    runner = StageRunner(load_case(path), tmp_path / "run", progress=False)
    runner.solver.attach(force_terms=[_NaNAt(250)])  # the last node: a free top corner
    with pytest.raises(SolverError) as ei:
        runner.run()
    msg = str(ei.value)
    assert re.search(r"in element \d+ of part 'block' .* at t = [\d.eE+-]+ s, step 251", msg), msg
    assert "NaN" in msg, f"a NaN must be reported as a NaN, not as {msg!r}"
    arrays, meta = load_checkpoint(tmp_path / "run" / "last_good_state.h5", flat=True)
    assert meta["state"]["step"] == 200 and all(np.isfinite(a).all() for a in arrays.values())
    assert json.loads((tmp_path / "run" / "run.json").read_text())["status"] == "failed"
    print(f"NaN: {msg[:110]}")


def test_nan_on_a_prescribed_dof_stops_the_run(tmp_path):
    """A NaN force on a fixed dof leaves the motion finite but makes its reaction, hence W_ext and the
    energy balance, NaN: the energy check must stop the run rather than carry NaN energies."""
    case = long_case()
    case["stage"][0]["duration_s"] = 0.02
    path = write_case(tmp_path / "case.toml", case)
    runner = StageRunner(load_case(path), tmp_path / "run", progress=False)
    runner.solver.attach(force_terms=[_NaNAt(250, node=0)])  # node 0: a bottom corner, fixed
    with pytest.raises(SolverError) as ei:
        runner.run()
    msg = str(ei.value)
    assert "nan" in msg.lower() and "stage 'ring'" in msg and re.search(r"t = [\d.eE+-]+ s", msg), msg
    arrays, meta = load_checkpoint(tmp_path / "run" / "last_good_state.h5", flat=True)
    assert meta["state"]["step"] == 200 and all(np.isfinite(a).all() for a in arrays.values())


def test_nan_velocity_in_the_solver_is_reported_as_nan():
    model, _ = box_model(divisions=(2, 2, 2), law="neo_hookean", params={"density": 1000.0, "C10": 1e5, "D1": 1e-7})
    s = Solver(model)
    s.state.v[5, 1] = np.nan
    with pytest.raises(SolverError, match=r"NaN.* in element \d+ of part 'part' .* at t = 0 s"):
        s.step()


class _AntiDamping(Constraint):
    """A faulty constraint that pumps kinetic energy into the free dofs from step ``start`` on (velocity
    x 1.02 per step) without booking any work: the energy runs away while the strains stay small."""

    def __init__(self, start):
        self.start = start

    def apply(self, solver, dt):
        if solver.state.step >= self.start:
            free = solver.drive.u.map < 0
            solver.state.v[free] *= 1.02


def test_runaway_energy_stops_the_run(tmp_path):
    """Energy pumped in at 4 % per step stops the run with "runaway energy" (the energy-balance error
    exceeds solver.energy_error_limit = 5 %), naming time and stage, with the last good state kept."""
    path = write_case(tmp_path / "case.toml", long_case())
    runner = StageRunner(load_case(path), tmp_path / "run", progress=False)
    runner.solver.attach(constraints=[_AntiDamping(start=250)])
    with pytest.raises(SolverError) as ei:
        runner.run()
    msg = str(ei.value)
    assert "runaway energy" in msg and "stage 'ring'" in msg and re.search(r"t = [\d.eE+-]+ s", msg), msg
    err = float(re.search(r"energy-balance error ([\d.eE+-]+)", msg).group(1))
    assert 0.05 < err < 0.5, f"stopped at an energy error of {err}: too late"
    info = json.loads((tmp_path / "run" / "run.json").read_text())
    assert info["status"] == "failed" and "runaway energy" in info["message"]
    arrays, meta = load_checkpoint(tmp_path / "run" / "last_good_state.h5", flat=True)
    assert meta["reason"] == "runaway energy" and meta["state"]["step"] <= 250
    assert all(np.isfinite(arrays[k]).all() for k in ("u", "v"))
    print(f"runaway energy stopped the run: {msg[:120]}")


def test_energy_error_limit_from_the_case_stops_the_cli_with_exit_3(tmp_path, capsys):
    case = block_case(solver={"energy_error_limit": 1e-12})
    path = write_case(tmp_path / "case.toml", case)
    rc = main(["run", str(path), "--out", str(tmp_path / "run"), "--quiet", "--no-plots"])
    err = capsys.readouterr().err
    assert rc == 3 and "energy-balance error" in err and "energy_error_limit" in err, err
    assert (tmp_path / "run" / "last_good_state.h5").is_file()


# --- several cases side by side --------------------------------------------------------------

def test_two_cases_side_by_side_equal_their_runs_alone(tmp_path, capsys):
    """``fesnow run A B --out DA DB``: one process per case; each run is the same, bit for bit, as the
    case run alone (the kernels' results do not depend on the thread count), and both report."""
    a = write_case(tmp_path / "a.toml", resume_case())
    cb = resume_case()
    cb["stage"][1]["initial_velocity"][0]["velocity_mps"] = [0.03, 0.0, 0.0]  # a different release
    b = write_case(tmp_path / "b.toml", cb)
    rc = main(["run", str(a), str(b), "--out", str(tmp_path / "da"), str(tmp_path / "db"), "--quiet",
               "--no-plots"])
    out = capsys.readouterr().out
    assert rc == 0, out
    assert "a.toml -> " in out and "b.toml -> " in out and "FAILED" not in out
    for case, d in ((a, "da"), (b, "db")):
        assert json.loads((tmp_path / d / "run.json").read_text())["status"] == "completed"
        assert "stage release" in (tmp_path / d / "console.log").read_text()
        alone = tmp_path / f"{d}_alone"
        StageRunner(load_case(case), alone, progress=False).run()
        assert_same_run(alone, tmp_path / d, rtol=0.0)
    with pytest.raises(AssertionError):  # the two cases do differ (the comparison can fail)
        assert_same_run(tmp_path / "da", tmp_path / "db", rtol=0.0)


def test_side_by_side_validates_every_case_before_any_runs(tmp_path, capsys):
    a = write_case(tmp_path / "a.toml", resume_case())
    bad = resume_case()
    bad["stage"][0]["duration_s"] = -1.0
    b = write_case(tmp_path / "b.toml", bad)
    rc = main(["run", str(a), str(b), "--out", str(tmp_path / "da"), str(tmp_path / "db")])
    err = capsys.readouterr().err
    assert rc == 2 and "duration_s" in err, err
    assert not (tmp_path / "da").exists() and not (tmp_path / "db").exists()  # nothing started
    rc = main(["run", str(a), str(a), "--out", str(tmp_path / "da")])
    err = capsys.readouterr().err
    assert rc == 2 and "1 directories for 2 cases" in err, err
    rc = main(["run", "--out", str(tmp_path / "da"), str(a)])  # the case after --out
    err = capsys.readouterr().err
    assert rc == 2 and "give the case(s) first" in err, err


def test_the_run_directory_copy_reads_relative_mesh_files_from_anywhere(tmp_path, monkeypatch, capsys):
    """A case reading its mesh from a file by a relative path: ``fesnow run`` copies it into DIR with the
    path made absolute, so ``--resume``, ``fesnow block`` and the reports read the mesh from DIR's copy,
    wherever they run (the copy with the relative path would look for DIR/../meshes)."""
    from fesnow.io.mesh_import import write_mesh
    from fesnow.meshing.box import box_mesh
    (tmp_path / "meshes").mkdir()
    (tmp_path / "cases").mkdir()
    X, conn, sets, _ = box_mesh((0.03, 0.03, 0.02), (3, 3, 2))
    write_mesh(tmp_path / "meshes" / "block.inp", X, [("hexahedron", conn, "BLOCK")],
               node_sets={k: sets[k] for k in ("zmin", "zmax", "xmin", "ymin")})
    case = block_case()
    case["mesh"] = {"file": "../meshes/block.inp"}
    case["stage"] = case["stage"][:1]
    write_case(tmp_path / "cases" / "case.toml", case)
    monkeypatch.chdir(tmp_path / "cases")
    out = tmp_path / "elsewhere" / "run"
    assert main(["run", "case.toml", "--out", str(out), "--quiet", "--no-plots"]) == 0
    capsys.readouterr()
    assert str((tmp_path / "meshes" / "block.inp").resolve()) in (out / "case.toml").read_text()
    monkeypatch.chdir(tmp_path / "elsewhere")
    load_case(out / "case.toml")  # the mesh found from the copy


def test_progress_bar_reads_simulated_time(capsys):
    """The stage bar shows 't=<time> s, <rate> steps/s' (tqdm prefixes a plain string postfix with ', ',
    which once read 't=, 0.0315 s')."""
    from fesnow.run.progress import StageProgress as _Progress
    bar = _Progress("load", 0.0, 0.01)
    bar.update(0.005)
    bar.close()
    err = capsys.readouterr().err
    assert "t=0.005 s, " in err and "t=," not in err, err
