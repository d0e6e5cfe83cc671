"""Bitwise reproducibility across numba cache histories (docs/verification.md, "Bitwise reproducibility").

The same case must give the same bits whether its kernels were compiled by its own process or by a
process that had compiled only the material laws first (``fesnow material``): the two compile contexts
differ in whether the laws are inlined into the element kernel or linked from the cache. With FMA
contraction allowed in the kernels (the ``contract`` fast-math flag, as before), the state after 300 steps
of the plate-sinkage case differed in the 13th digit between the two; it must not. About 4 minutes (three
cold compiles), so it is a slow test.
"""
from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

CASE = Path(__file__).parents[1] / "cases" / "plate_sinkage.toml"
PROBE = """
import hashlib, sys, tempfile
import numpy as np
from fesnow.build import load_case
from fesnow.run.stages import RunInterrupted, StageRunner
r = StageRunner(load_case(sys.argv[1]), tempfile.mkdtemp(), progress=False)
try:
    r.run(stop_after_steps=300)
except RunInterrupted:
    pass
h = hashlib.sha1()
for k, a in sorted(r.solver.state.arrays().items()):
    h.update(k.encode()); h.update(np.ascontiguousarray(a).tobytes())
print(h.hexdigest())
"""


def _run(args, cache: Path) -> str:
    env = {**os.environ, "XDG_CACHE_HOME": str(cache), "NUMBA_NUM_THREADS": "1"}
    env.pop("NUMBA_CACHE_DIR", None)
    env.pop("_FESNOW_NUMBA_CACHE", None)
    p = subprocess.run([sys.executable, *args], env=env, capture_output=True, text=True, timeout=900)
    assert p.returncode == 0, p.stderr[-2000:]
    return p.stdout.strip().splitlines()[-1]


@pytest.mark.slow
def test_bits_do_not_depend_on_which_process_filled_the_cache(tmp_path):
    own = _run(["-c", PROBE, str(CASE)], tmp_path / "own")
    _run(["-m", "fesnow", "material", "drucker_prager_cap", "--preset", "thesis_fresh_snow", "--path",
          "confined", "--max", "0.3", "--steps", "20", "--csv", str(tmp_path / "m.csv")], tmp_path / "laws_first")
    laws_first = _run(["-c", PROBE, str(CASE)], tmp_path / "laws_first")
    assert own == laws_first
