"""A run stopped by a NaN keeps a consistent last good state: the nodal state and the solver extras
(here a rigid body's state array) of the same step, and ``fesnow bench --threads`` leaves the
process's numba configuration alone."""
from __future__ import annotations

import numpy as np
import pytest

from conftest import block_case, write_case
from fesnow.build import load_case
from fesnow.explicit.protocol import ForceTerm
from fesnow.explicit.solver import SolverError
from fesnow.run.stages import StageRunner
from fesnow.io.checkpoint import load_checkpoint


class _Probe(ForceTerm):
    """A force term that records the rigid body's state array after step ``keep`` and puts a NaN into
    the external force of a free node at step ``nan_at``."""

    def __init__(self, body, keep, nan_at, node):
        self.body, self.keep, self.nan_at, self.node = body, keep, nan_at, node
        self.kept = None

    def add_forces(self, solver, dt):
        if solver.state.step == self.keep:
            self.kept = (solver.state.u.copy(), self.body.state.copy())
        if solver.state.step == self.nan_at:
            solver.state.fext[self.node, 0] = np.nan

    def energy(self):
        return 0.0


def test_nan_run_saves_the_extras_of_the_good_step(tmp_path, one_thread):
    case = block_case()
    case["surfaces"] = {"top": {"from": "zmax"}}
    case["rigid_body"] = [{"name": "lid", "reference_m": [0.015, 0.015, 0.02], "surface": "top", "mass_kg": 0.01}]
    case["stage"] = [{"name": "push", "kind": "dynamic", "duration_s": 0.05,
                      "bc": [{"set": "bottom", "dof": ["x", "y", "z"], "type": "fixed"}],
                      "rigid": [{"body": "lid", "dof": ["x", "y", "rx", "ry", "rz"], "type": "fixed"},
                                {"body": "lid", "dof": "z", "type": "velocity", "value": -0.05}],
                      "output": {"history_interval_s": 2e-4, "field_interval_s": 0.05}}]
    runner = StageRunner(load_case(write_case(tmp_path / "c.toml", case)), tmp_path / "run", progress=False)
    lid = runner.interactions.body("lid")
    free = int(np.nonzero(runner.solver.model.X[:, 2] < 0.015)[0][-1])  # below the lid, above the base
    probe = _Probe(lid, keep=200, nan_at=250, node=free)
    runner.solver.attach(force_terms=[probe])
    with pytest.raises(SolverError):
        runner.run()
    arrays, meta = load_checkpoint(tmp_path / "run" / "last_good_state.h5", flat=True)
    assert meta["state"]["step"] == 200
    key = [k for k in arrays if k.startswith("extra/interactions/") and k.endswith("lid/state")]
    assert len(key) == 1, sorted(arrays)
    u_good, body_good = probe.kept
    assert np.array_equal(arrays["u"], u_good)
    assert np.array_equal(arrays[key[0]], body_good), "the body state of the good step, not the live one"
    assert np.array_equal(lid.state, body_good)  # the runner's live arrays are set back to the good step


def test_bench_threads_leave_numba_num_threads_alone(capsys, monkeypatch):
    """`fesnow bench --threads 1` in a process whose numba pool is running: the thread count changes
    through numba.set_num_threads, NUMBA_NUM_THREADS stays as it was, and a later cold compilation in
    the same process (numba re-reads its configuration then) still works."""
    import json
    import os

    import numba
    from fesnow.cli import main
    total = numba.config.NUMBA_NUM_THREADS
    if total < 2:
        pytest.skip("needs a numba pool of 2 or more threads")
    old_env, old_n = os.environ.get("NUMBA_NUM_THREADS"), numba.get_num_threads()
    try:
        assert main(["bench", "hex8", "--elements", "64", "--steps", "1", "--repeats", "1", "--threads", "1"]) == 0
        out = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
        assert out["threads"] == 1
        assert os.environ.get("NUMBA_NUM_THREADS") == old_env
        assert main(["--threads", "1", "material", "--list"]) == 0  # the global option, too
        assert os.environ.get("NUMBA_NUM_THREADS") == old_env and numba.get_num_threads() == 1

        @numba.njit(parallel=True, cache=False)
        def fresh(x):  # compiled now: numba reloads its configuration
            s = 0.0
            for i in numba.prange(x.size):
                s += x[i]
            return s
        assert fresh(np.ones(1000)) == 1000.0
        assert numba.config.NUMBA_NUM_THREADS == total
    finally:
        numba.set_num_threads(old_n)
