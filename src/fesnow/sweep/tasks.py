"""What a Dask worker runs: one shared prefix or one point, into its own directory.

Both are idempotent: a task whose record (``prefix.json`` / ``point.json``) already exists returns it,
so a result that Dask recomputes (after losing the worker that held it) costs nothing, and a task
rerun after its worker was killed starts its directory afresh. Errors of the case or the run
(CaseError, SolverError, ...) are recorded in the record with their message and traceback and are
not retried; any other exception (I/O, memory, a lost worker) propagates so that Dask retries the
task (``retries``) and reschedules it when its worker dies.
"""
from __future__ import annotations

import json
import os
import shutil
import socket
import time
import traceback
from pathlib import Path

__all__ = ["run_prefix", "run_point", "read_record", "POINT_RECORD", "PREFIX_RECORD"]

POINT_RECORD = "point.json"
PREFIX_RECORD = "prefix.json"
ATTEMPTS = "attempts.log"


class UpstreamFailed(RuntimeError):
    """The shared prefix a point starts from failed."""


def read_record(path: str | os.PathLike) -> dict | None:
    try:
        with open(path, encoding="utf-8") as f:
            return json.load(f)
    except (OSError, ValueError):
        return None


def _deterministic() -> tuple:
    from fesnow.errors import CaseError
    from fesnow.explicit.solver import SolverError
    from fesnow.run.stages import RunInterrupted
    from fesnow.materials.base import MaterialError
    return (CaseError, MaterialError, SolverError, RunInterrupted, UpstreamFailed)


def _set_threads(n: int | None) -> None:
    if not n:
        return
    import numba
    numba.set_num_threads(max(1, min(int(n), numba.config.NUMBA_NUM_THREADS)))


def _worker_address() -> str | None:
    try:
        from distributed import get_worker
        return get_worker().address
    except Exception:  # not inside a Dask worker (in-process use)
        return None


def _log_attempt(d: Path) -> int:
    d.mkdir(parents=True, exist_ok=True)
    line = json.dumps({"pid": os.getpid(), "host": socket.gethostname(), "worker": _worker_address(),
                       "time": time.time()})
    with open(d / ATTEMPTS, "a", encoding="utf-8") as f:
        f.write(line + "\n")
        f.flush()
    with open(d / ATTEMPTS, encoding="utf-8") as f:
        return sum(1 for ln in f if ln.strip())


def _clean(d: Path) -> None:
    shutil.rmtree(d / "stages", ignore_errors=True)
    for name in ("checkpoint.h5", "last_good_state.h5", "run.json"):
        try:
            (d / name).unlink()
        except FileNotFoundError:
            pass


def _stage_summary(runner) -> list[dict]:
    out = []
    for r in runner.results:
        d = dict(r.__dict__)
        out.append(d)
    return out


def _finals(d: Path, stages: list[dict]) -> dict:
    from fesnow.io.history import read_history
    out = {}
    for st in stages:
        h = d / "stages" / st["name"] / "history.h5"
        if not h.exists():
            continue
        try:
            data = read_history(h)
        except (OSError, ValueError, KeyError):
            continue
        out[st["name"]] = {k: float(v[-1]) for k, v in data.items() if len(v)}
    return out


def _execute(spec: dict, upstream: dict | None, record_name: str) -> dict:
    from fesnow.build import validate_case
    from fesnow.run.stages import StageRunner
    from fesnow.io.atomic import atomic_write_json

    d = Path(spec["dir"])
    old = read_record(d / record_name)
    if old is not None and old.get("hash") == spec["hash"]:
        return old
    t0 = time.perf_counter()
    _set_threads(spec.get("threads"))
    attempts = _log_attempt(d)
    rec = {"hash": spec["hash"], "kind": spec["kind"], "status": "failed", "error": None, "traceback": None,
           "dir": str(d), "depth": len(spec["raw"]["stage"]), "prefix": None, "shared_stages": 0,
           "attempts": attempts, "worker": _worker_address(), "host": socket.gethostname(), "pid": os.getpid(),
           "started": time.time(), "stages": [], "final": {},
           "numba_cache_dir": os.environ.get("NUMBA_CACHE_DIR")}
    runner = None
    try:
        _clean(d)
        if upstream is not None and upstream.get("status") != "completed":
            raise UpstreamFailed(f"shared prefix {upstream.get('hash')} ({upstream.get('dir')}) failed: "
                                 f"{upstream.get('error')}")
        bp = spec.get("base_path")
        case = validate_case(spec["raw"], Path(bp) if bp else None)
        tb = time.perf_counter()
        runner = StageRunner(case, d, progress=False)
        rec["model_build_s"] = time.perf_counter() - tb
        start, init = 0, None
        if upstream is not None:
            start = int(upstream["depth"])
            init = runner.adopt_stages(Path(upstream["dir"]), upstream["stages"], start)
            rec["prefix"], rec["shared_stages"] = upstream["hash"], start
        runner.run(start_stage=start, initial_state=init)
        rec["status"] = "completed"
    except _deterministic() as e:
        rec["error"] = f"{type(e).__name__}: {e}"
        rec["traceback"] = traceback.format_exc()
    if runner is not None:
        rec["stages"] = _stage_summary(runner)
        rec["solve_wall_s"] = float(sum(r.wall_s for r in runner.results[rec["shared_stages"]:]))
        if spec["kind"] == "point":
            rec["final"] = _finals(d, rec["stages"])
    rec["finished"] = time.time()
    rec["task_wall_s"] = time.perf_counter() - t0
    atomic_write_json(d / record_name, rec)
    return rec


def run_prefix(spec: dict, parent: dict | None = None) -> dict:
    """Run the first ``len(spec['raw']['stage'])`` stages (from ``parent``'s end state when given)."""
    return _execute(spec, parent, PREFIX_RECORD)


def run_point(spec: dict, prefix: dict | None = None) -> dict:
    """Run one point's case (its first stages restarted from ``prefix`` when given)."""
    return _execute(spec, prefix, POINT_RECORD)
