"""Shared helpers of the element, dynamics, case and run tests: box models built directly from the
core classes (no case file), distorted meshes, and a small TOML writer for case dictionaries."""
from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from fesnow.materials.registry import get_law
from fesnow.meshing.box import box_mesh
from fesnow.model import ElementBlock, Hourglass, Model


def distort(X: np.ndarray, size, divisions, amount: float, seed: int = 0) -> np.ndarray:
    """Perturb the nodes of a box mesh by up to ``amount`` element sizes: interior nodes in all three
    directions, face nodes only within their face plane, edges along their edge, corners not at all.
    The boundary stays the box, so the mesh volume stays size_x * size_y * size_z."""
    rng = np.random.default_rng(seed)
    size = np.asarray(size, float)
    h = size / np.asarray(divisions, float)
    lo, hi = X.min(axis=0), X.max(axis=0)
    tol = 1e-9 * size.max()
    on = (np.abs(X - lo) < tol) | (np.abs(X - hi) < tol)  # (nn, 3): on a boundary plane normal to axis i
    d = rng.uniform(-amount, amount, X.shape) * h
    d[on] = 0.0
    return X + d


def box_model(size=(1.0, 1.0, 1.0), divisions=(2, 2, 2), law="linear_elastic", params=None,
              formulation="C3D8R", hourglass: Hourglass | None = None, distortion: float = 0.0,
              seed: int = 0) -> tuple[Model, dict]:
    """A prepared one-block model of a box (optionally distorted) and its node sets."""
    X, conn, sets, _ = box_mesh(size, divisions)
    if distortion:
        X = distort(X, size, divisions, distortion, seed)
    lw = get_law(law)
    p = lw.resolve(params or {"density": 1000.0, "E": 1e7, "nu": 0.3})
    blk = ElementBlock("blk", "part", formulation, conn, lw, p, lw.pack(p), hourglass or Hourglass())
    model = Model(X, [blk], sets)
    model.prepare()
    return model, sets


# --- case files --------------------------------------------------------------------------------

def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{json.dumps(k)} = {_toml_value(x)}" for k, x in v.items()) + "}"
    raise TypeError(f"cannot write {type(v).__name__} to TOML")


def to_toml(data: dict) -> str:
    """TOML text of a case dictionary (every table inline; tomllib reads it back unchanged)."""
    return "\n".join(f"{json.dumps(k)} = {_toml_value(v)}" for k, v in data.items()) + "\n"


def write_case(path: Path, data: dict) -> Path:
    path = Path(path)
    path.write_text(to_toml(data))
    return path


def block_case(*, divisions=(3, 3, 2), size=(0.03, 0.03, 0.02), material=None, stages=None,
               solver=None, formulation="C3D8R") -> dict:
    """A small valid case: a rubber block on a frictionless base, pressed from the top and released."""
    return {
        "schema_version": 1,
        "title": "test block",
        "mesh": {"generator": "box", "size_m": list(size), "divisions": list(divisions)},
        "materials": {"rubber": material or {"law": "mooney_rivlin", "preset": "tread"}},
        "part": [{"name": "block", "material": "rubber", "formulation": formulation}],
        "sets": {"bottom": {"from": "zmin"}, "top": {"from": "zmax"}, "x0": {"from": "xmin"},
                 "y0": {"from": "ymin"}},
        "amplitudes": {"press": {"type": "smooth_step", "t1_s": 0.002}},
        "solver": solver or {},
        "stage": stages if stages is not None else [
            {"name": "press", "kind": "dynamic", "duration_s": 0.002,
             "bc": [{"set": "bottom", "dof": "z", "type": "fixed"},
                    {"set": "x0", "dof": "x", "type": "fixed"},
                    {"set": "y0", "dof": "y", "type": "fixed"},
                    {"set": "top", "dof": "z", "type": "displacement", "value": -0.002,
                     "amplitude": "press"}],
             "output": {"reaction_sets": ["top"], "displacement_sets": ["top"], "history_points": 20,
                        "field_frames": 4}},
            {"name": "release", "kind": "dynamic", "duration_s": 0.001,
             "bc": [{"set": "bottom", "dof": "z", "type": "fixed"},
                    {"set": "x0", "dof": "x", "type": "fixed"},
                    {"set": "y0", "dof": "y", "type": "fixed"}],
             "output": {"history_points": 10, "field_frames": 2}},
        ],
    }


def pytest_configure(config):
    """Under pytest-xdist (the suite's ``-n 2``: one worker process per core) each worker runs its
    in-process kernels on one numba thread, so that two workers do not share a core through the thread
    pools' barriers. Tests that need two threads set them themselves; subprocesses keep the default."""
    import os
    if os.environ.get("PYTEST_XDIST_WORKER"):
        import numba
        numba.set_num_threads(1)


def pytest_collection_modifyitems(config, items):
    """Tests marked slow run only when selected (-m slow) or with FESNOW_SLOW=1."""
    import os
    if os.environ.get("FESNOW_SLOW") == "1" or "slow" in (config.getoption("markexpr") or ""):
        return
    skip = pytest.mark.skip(reason="slow verification run: select with -m slow or FESNOW_SLOW=1")
    for item in items:
        if "slow" in item.keywords:
            item.add_marker(skip)


@pytest.fixture
def one_thread():
    """Run the test's in-process kernels on one numba thread: for the small models of these tests the
    thread pool's barrier per kernel launch dominates, by far so on a loaded machine. (Results do not
    depend on the thread count; tests/test_run.py checks that in subprocesses.)"""
    import numba
    n = numba.get_num_threads()
    numba.set_num_threads(1)
    yield
    numba.set_num_threads(n)


@pytest.fixture
def case_dict():
    return block_case()
