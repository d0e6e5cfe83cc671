"""Reliability: element health at the corners, non-converged quasi-static stages, checkpoint integrity,
kill-and-resume, and one-line messages for bad input (docs/reliability.md)."""
from __future__ import annotations

import tomllib
from pathlib import Path

import numpy as np
import pytest

from conftest import write_case
from fesnow.build import load_case
from fesnow.elements import hex8_kernels as hk
from fesnow.explicit.solver import SolverError
from fesnow.run.stages import RunInterrupted, StageRunner

ROOT = Path(__file__).resolve().parents[1]
RUBBER = ROOT / "cases" / "rubber_block.toml"


def crush_case(clamped: bool, squash: float = 1.5, duration: float = 0.006) -> dict:
    """The shipped rubber block crushed by ``squash`` of its 20 mm height in one dynamic stage (a fast
    smooth step), both faces clamped sideways or free."""
    d = tomllib.loads(RUBBER.read_text())
    d["amplitudes"]["press"]["t1_s"] = duration
    st = d["stage"][0]
    st.update(kind="dynamic", duration_s=duration)
    st["bc"][3]["value"] = -0.02 * squash
    if clamped:
        st["bc"] += [{"set": "bottom", "dof": ["x", "y"], "type": "fixed"},
                     {"set": "top", "dof": ["x", "y"], "type": "fixed"}]
    d["stage"] = [st]
    return d


def _runner(tmp_path, data, name="run"):
    return StageRunner(load_case(write_case(tmp_path / f"{name}.toml", data)), tmp_path / name, progress=False)


# --- element health ------------------------------------------------------------------------------
def test_corner_jacobian_hand_values():
    """Unit cube: every scaled corner Jacobian is 1. Node 6 (1,1,1) pushed to (0.2,0.2,0.2), through the
    cube's centre: its corner's edges (to nodes 5, 7, 2) are e1 = (0.8,-0.2,0.8), e2 = (-0.2,0.8,0.8),
    e3 = (0.8,0.8,-0.2): det = 0.8(-0.16-0.64) + 0.2(0.04-0.64) + 0.8(-0.16-0.64) = -1.4, |e|^2 = 1.32,
    scaled -1.4 / 1.32^1.5 = -0.92314: inverted, while the centre Jacobian is
    det(I - 0.2 [1 1 1]^T [1 1 1]) = 1 - 3 (0.2) = 0.4 > 0."""
    X = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [0, 0, 1], [1, 0, 1], [1, 1, 1], [0, 1, 1]], float)
    conn = np.arange(8, dtype=np.int32)[None]
    u = np.zeros_like(X)
    mask = np.zeros(1, np.uint8)
    hk.hex8_corner_mask(conn, X, u, hk.CORNER_NB, 1e-8, mask)
    assert mask[0] == 255
    out = np.zeros((1, hk.CC_WIDTH))
    hk.hex8_corner_check(conn, np.ones(1, np.uint8), X, u, mask, hk.CORNER_NB, out)
    assert out[0, hk.CC_MIN_SJ] == pytest.approx(1.0, abs=1e-14) and out[0, hk.CC_BAD_ELEM] == -1
    u[6] = [-0.8, -0.8, -0.8]
    hk.hex8_corner_check(conn, np.ones(1, np.uint8), X, u, mask, hk.CORNER_NB, out)
    assert out[0, hk.CC_BAD_ELEM] == 0
    sj6 = -1.4 / 1.32 ** 1.5
    assert out[0, hk.CC_MIN_SJ] == pytest.approx(sj6, rel=1e-12)
    assert out[0, hk.CC_BAD_SJ] == pytest.approx(sj6, rel=1e-12)  # corner 6 is the first checked <= 0
    assert out[0, hk.CC_BAD_CORNER] == 6
    # the centre Jacobian of the same element stays positive: the one-point check cannot see it
    G = np.array([[-1, -1, -1], [1, -1, -1], [1, 1, -1], [-1, 1, -1], [-1, -1, 1], [1, -1, 1], [1, 1, 1],
                  [-1, 1, 1]], float) / 4.0  # dN/dX at the centre of the unit cube
    F = np.eye(3) + u.T @ G
    assert np.linalg.det(F) == pytest.approx(1.0 - 3 * 0.2, abs=1e-12)  # F = I - 0.2 (1 1 1)(1 1 1)^T


def test_clamped_crush_stops_at_the_first_inverted_corner(tmp_path, one_thread):
    """150 % crush, both faces clamped sideways: exit by SolverError naming element, part, time and step;
    run.json 'failed' with the last good state. Negative control: with the corner check off (the centre
    check only) the same run goes past that step, and its state has inverted corners."""
    r = _runner(tmp_path, crush_case(True))
    with pytest.raises(SolverError, match=r"inverted element \(J <= 0\) in element \d+ of part 'block'"
                                          r".*corner Jacobian .* at t = .* s, step (\d+)") as ei:
        r.run()
    step = int(str(ei.value).rsplit("step ", 1)[1])
    import json
    run = json.loads((tmp_path / "run" / "run.json").read_text())
    assert run["status"] == "failed" and (tmp_path / "run" / "last_good_state.h5").exists()
    off = _runner(tmp_path, crush_case(True), "off")
    off.solver.corner_check_every = 0
    with pytest.raises(RunInterrupted):
        off.run(stop_after_steps=step + 100)
    off.solver.check_corners.__func__  # the check exists, switched off
    with pytest.raises(SolverError, match="inverted element"):
        off.solver.check_corners()


def test_free_crush_folding_through_the_base_is_stopped(tmp_path, one_thread):
    r = _runner(tmp_path, crush_case(False))
    with pytest.raises(SolverError, match="inverted element"):
        r.run()


def test_mild_compression_reports_distortion_and_passes(tmp_path, one_thread):
    """20 % (the shipped block's compression) in the same fast stage: no stop; the health number is the
    minimum scaled corner Jacobian, in (0, 1)."""
    r = _runner(tmp_path, crush_case(True, squash=0.2))
    res = r.run()
    h = res[0].health
    assert 0.1 < h["min_scaled_corner_jacobian"] < 1.0, h


def test_distortion_field_is_the_corner_check_per_element(tmp_path, one_thread):
    """[stage.output] distortion = true writes min_scaled_jacobian per hexahedron: the unit cube's 1, the
    hand value of the pushed-in corner above, the solver check's minimum over the mesh at the end of a 20 %
    crush; without the option the field is not written (the default)."""
    from fesnow.elements.quality import min_scaled_corner_jacobian
    from fesnow.io.fields import read_frame
    X = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [0, 0, 1], [1, 0, 1], [1, 1, 1], [0, 1, 1]], float)
    conn = np.arange(8)[None]
    assert min_scaled_corner_jacobian(conn, X)[0] == pytest.approx(1.0, abs=1e-14)
    x = X.copy()
    x[6] = [0.2, 0.2, 0.2]
    assert min_scaled_corner_jacobian(conn, x)[0] == pytest.approx(-1.4 / 1.32 ** 1.5, rel=1e-12)
    assert np.isnan(min_scaled_corner_jacobian(conn, x, np.zeros(1, np.uint8))[0])  # eroded
    d = crush_case(True, squash=0.2)
    d["stage"][0].setdefault("output", {})["distortion"] = True
    r = _runner(tmp_path, d)
    h = r.run()[0].health
    frames = sorted((tmp_path / "run" / "stages" / d["stage"][0]["name"] / "fields_fields").glob("frame_*.h5"))
    last = read_frame(frames[-1])[2]["min_scaled_jacobian"]
    assert np.nanmin(last) == pytest.approx(min_scaled_corner_jacobian(r.model.blocks[0].conn,
                                                                       r.model.X + r.solver.state.u).min())
    assert np.nanmin(last) >= h["min_scaled_corner_jacobian"] - 1e-12 and np.nanmin(last) < 1.0
    plain = _runner(tmp_path, crush_case(True, squash=0.2), "plain")
    plain.run()
    f0 = sorted((tmp_path / "plain" / "stages" / d["stage"][0]["name"] / "fields_fields").glob("frame_*.h5"))
    assert "min_scaled_jacobian" not in read_frame(f0[-1])[2] and "stress" in read_frame(f0[-1])[2]


# --- non-converged quasi-static stage --------------------------------------------------------------
def _qs_case(allow: bool) -> dict:
    d = crush_case(False, squash=0.2)
    st = d["stage"][0]
    st.update(kind="quasi_static", max_duration_s=0.006, allow_unconverged=allow,
              relaxation={"residual": 1e-12, "ke_ratio": 1e-12})  # unreachable in 0.006 s
    return d


def test_unconverged_quasi_static_stage_stops_with_status(tmp_path, one_thread):
    import json
    from fesnow.explicit.solver import StageNotConverged
    r = _runner(tmp_path, _qs_case(False))
    with pytest.raises(StageNotConverged, match=r"did not converge .*residual .* against 1e-12"):
        r.run()
    run = json.loads((tmp_path / "run" / "run.json").read_text())
    assert run["status"] == "not_converged" and run["stages"][0]["status"] == "not_converged"
    assert run["stages"][0]["criterion"]["converged"] is False
    assert (tmp_path / "run" / "stages" / "compress" / "end_state.h5").exists()
    # negative control: the same stage with allow_unconverged completes
    ok = _runner(tmp_path, _qs_case(True), "allowed")
    res = ok.run()
    assert res[0].status == "completed" and res[0].criterion["converged"] is False


# --- checkpoint integrity ---------------------------------------------------------------------------
def test_flipped_byte_in_a_checkpoint_is_refused(tmp_path):
    import h5py
    from fesnow.io.checkpoint import CheckpointError, load_checkpoint, save_checkpoint
    p = tmp_path / "ck.h5"
    v = np.linspace(0.0, 1.0, 300).reshape(100, 3)
    save_checkpoint(p, {"u": np.zeros((100, 3)), "v": v}, {"t": 1.0})
    a, _ = load_checkpoint(p, flat=True)
    assert np.array_equal(a["v"], v)
    with h5py.File(p, "r") as f:
        off = f["v"].id.get_offset()
    raw = bytearray(p.read_bytes())
    raw[off + 8 * 150 + 3] ^= 0x10  # one bit of v[50, 0]
    p.write_bytes(bytes(raw))
    with h5py.File(p, "r") as f:  # negative control: h5py itself reads the damaged value without complaint
        assert f["v"][50, 0] != v[50, 0]
    with pytest.raises(CheckpointError, match=r"ck\.h5 is corrupt: its SHA-256 checksum"):
        load_checkpoint(p)
    p.write_bytes(bytes(raw[: len(raw) // 2]))  # truncated
    with pytest.raises(CheckpointError, match="ck.h5"):
        load_checkpoint(p)
    p.write_bytes(b"")
    with pytest.raises(CheckpointError, match="ck.h5"):
        load_checkpoint(p)


# --- kill and resume ----------------------------------------------------------------------------------
def _fesnow(*args, **kw):
    import os
    import subprocess
    import sys
    env = dict(os.environ, NUMBA_NUM_THREADS="1")
    return subprocess.Popen([sys.executable, "-m", "fesnow", *map(str, args)], env=env, cwd=ROOT,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, **kw)


def _state_and_histories(run: Path) -> dict:
    from fesnow.io.checkpoint import load_checkpoint
    from fesnow.io.history import read_history
    out = {}
    for st in sorted((run / "stages").iterdir()):
        a, meta = load_checkpoint(st / "end_state.h5", flat=True)
        out.update({f"{st.name}/end/{k}": v for k, v in a.items()})
        out.update({f"{st.name}/history/{k}": v for k, v in read_history(st / "history.h5").items()})
    return out


def _kill_when(proc, cond, timeout=120.0):
    import signal
    import time
    t0 = time.monotonic()
    while not cond():
        if proc.poll() is not None or time.monotonic() - t0 > timeout:
            proc.kill()
            raise AssertionError(f"the run ended before the kill point: {proc.communicate()}")
        time.sleep(0.02)
    proc.send_signal(signal.SIGKILL)
    proc.wait()


@pytest.mark.slow
def test_sigkill_and_resume_give_the_uninterrupted_run_bitwise(tmp_path):
    """The shipped rubber block with an early first checkpoint (after 300 steps) and checkpoints every
    0.5 s: SIGKILL (1) before any checkpoint, (2) in the first stage after its first checkpoint, (3) in
    the second stage; each resume continues from the last checkpoint. End states and histories are
    bitwise those of an uninterrupted run; a kill before the first checkpoint is reported as 'died'."""
    import json
    import time
    d = tomllib.loads(RUBBER.read_text())
    # the release stage folds corners of the elements over the pinned anchor node (min scaled corner
    # Jacobian about -0.5, steps 2481..3523; docs/reliability.md): counted, not fatal, here
    d["solver"] = {"first_checkpoint_steps": 300, "checkpoint_interval_s": 0.5, "inverted_corners": "report"}
    case = write_case(tmp_path / "rb.toml", d)
    ref = _fesnow("run", case, "--out", tmp_path / "ref", "--quiet", "--no-plots")
    assert ref.wait() == 0, ref.communicate()
    run = tmp_path / "run"
    ck = run / "checkpoint.h5"

    def ck_stage():
        try:
            return json.loads(__import__("h5py").File(ck, "r").attrs["meta"])["stage_index"]
        except Exception:
            return None
    # (1) before the first checkpoint: run.json says running, the pid is gone -> 'died', nothing to resume
    p = _fesnow("run", case, "--out", run, "--quiet", "--no-plots")
    _kill_when(p, lambda: (run / "run.json").exists())
    assert not ck.exists()
    assert json.loads((run / "run.json").read_text())["status"] == "running"
    r = _fesnow("run", "--resume", run, "--quiet", "--no-plots")
    err = r.communicate()[1]
    assert r.returncode == 2 and "died" in err and "nothing to resume" in err, err
    assert json.loads((run / "run.json").read_text())["status"] == "died"
    # (2) first stage, after its early checkpoint
    p = _fesnow("run", case, "--out", run, "--quiet", "--no-plots")
    _kill_when(p, lambda: ck_stage() == 0)
    time.sleep(0.3)
    # (3) resume, then kill again in the second stage
    p = _fesnow("run", "--resume", run, "--quiet", "--no-plots")
    _kill_when(p, lambda: ck_stage() == 1 and json.loads(__import__("h5py").File(ck, "r").attrs["meta"])["started"])
    r = _fesnow("run", "--resume", run, "--quiet", "--no-plots")
    out, err = r.communicate()
    assert r.returncode == 0, err
    assert "died" in err
    a, b = _state_and_histories(tmp_path / "ref"), _state_and_histories(run)
    assert sorted(a) == sorted(b)
    diff = [k for k in a if not (a[k].shape == b[k].shape and np.array_equal(a[k], b[k], equal_nan=True))]
    assert not diff, diff[:10]
    assert json.loads((run / "run.json").read_text())["status"] == "completed"


def test_bad_checkpoints_and_changed_mesh_on_resume_are_one_line_errors(tmp_path):
    """--resume with a truncated, empty or garbage checkpoint.h5, or a mesh changed since: exit 2, one
    line naming the file or the array, no traceback."""
    import subprocess
    import sys
    d = tomllib.loads(RUBBER.read_text())
    d["stage"] = d["stage"][:1]
    d["stage"][0].update(kind="dynamic", duration_s=2e-4)
    case = write_case(tmp_path / "rb.toml", d)
    env = dict(__import__("os").environ, NUMBA_NUM_THREADS="1")
    run = lambda *a: subprocess.run([sys.executable, "-m", "fesnow", *map(str, a)], env=env, cwd=ROOT,
                                    capture_output=True, text=True)
    r = run("run", case, "--out", tmp_path / "r", "--quiet", "--no-plots")
    assert r.returncode == 0, r.stderr
    ck = tmp_path / "r" / "checkpoint.h5"
    good = ck.read_bytes()
    for name, data in (("truncated", good[: len(good) // 3]), ("empty", b""), ("garbage", bytes(range(256)) * 8)):
        ck.write_bytes(data)
        r = run("run", "--resume", tmp_path / "r", "--quiet", "--no-plots")
        assert r.returncode == 2 and "Traceback" not in r.stderr, (name, r.stderr)
        assert "checkpoint.h5" in r.stderr and len(r.stderr.strip().splitlines()) == 1, (name, r.stderr)
    ck.write_bytes(good)
    d["mesh"]["divisions"] = [4, 4, 2]
    r = run("run", write_case(tmp_path / "other.toml", d), "--resume", tmp_path / "r", "--quiet", "--no-plots")
    assert r.returncode == 2 and "Traceback" not in r.stderr and "'u' has shape" in r.stderr, r.stderr


def test_a_checkpoint_from_before_the_tracked_penetration_loads():
    """A checkpoint written before the contact pairs tracked the penetration across exposed surfaces has
    no ``track`` and one column less in ``last``: they start at zero, the rest is copied; any other
    missing array is an error naming it (negative control)."""
    from fesnow.io.checkpoint import copy_saved
    track = np.ones(4)
    copy_saved("interactions/pair0_x/track", track, None)
    last = np.ones(26)
    copy_saved("interactions/pair0_x/last", last, np.arange(25.0))
    assert (track == 0).all() and (last[:25] == np.arange(25.0)).all() and last[25] == 0.0
    with pytest.raises(KeyError, match="pair0_x/ft"):
        copy_saved("interactions/pair0_x/ft", np.ones(4), None)
