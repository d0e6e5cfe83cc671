"""The Dask side: a loopback LocalCluster sized to the cores, and the numba cache warm-up.

Workers x numba threads never exceed the usable cores: each worker is a process (``processes=True``)
with one Dask thread (one point at a time) and ``NUMBA_NUM_THREADS`` set in its environment by the
nanny before the process is spawned (so before numba is imported). The scheduler, the nannies and the
workers listen on 127.0.0.1 only, and so does the scheduler's HTTP server (the dashboard when bokeh
is installed): on 127.0.0.1:8787 when asked for, else on a free port.

The kernels are ``@njit(cache=True)``: :func:`warm_numba_cache` runs two steps of each stage of a
case in this process before any worker starts, so the on-disk cache (``__pycache__``) holds every
kernel the sweep uses and each worker loads it instead of compiling.
"""
from __future__ import annotations

import contextlib
import os
import time

from .spec import SweepError

__all__ = ["usable_cores", "thread_plan", "start_local_cluster", "warm_numba_cache", "LOOPBACK"]

LOOPBACK = "127.0.0.1"


def usable_cores() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


def thread_plan(workers: int | None, threads: int | None, cores: int | None = None) -> tuple[int, int]:
    """(workers, numba threads per worker) with workers x threads <= cores. Defaults: one thread per
    worker and one worker per core; given only one of the two, the other fills the cores."""
    cores = cores or usable_cores()
    if workers is not None and workers < 1:
        raise SweepError(f"workers = {workers}: must be >= 1")
    if threads is not None and threads < 1:
        raise SweepError(f"threads = {threads}: must be >= 1")
    if workers is None and threads is None:
        workers, threads = cores, 1
    elif workers is None:
        workers = max(1, cores // threads)
    elif threads is None:
        threads = max(1, cores // workers)
    if workers * threads > cores:
        raise SweepError(f"{workers} workers x {threads} numba threads = {workers * threads} exceeds the "
                         f"{cores} usable cores of this machine")
    return workers, threads


@contextlib.contextmanager
def parent_numba_env():
    """Keep this process's NUMBA_NUM_THREADS as it was. A nanny writes its pre-spawn environment into
    the parent's ``os.environ`` at every worker (re)start; numba in the parent would then refuse to
    compile ("Cannot set NUMBA_NUM_THREADS ... once the threads have been launched")."""
    old = os.environ.get("NUMBA_NUM_THREADS")
    try:
        yield
    finally:
        if old is None:
            os.environ.pop("NUMBA_NUM_THREADS", None)
        else:
            os.environ["NUMBA_NUM_THREADS"] = old


def start_local_cluster(workers: int, threads: int, *, dashboard: bool = False, **kwargs):
    """A LocalCluster of ``workers`` processes on 127.0.0.1, each with one task thread and
    ``threads`` numba threads. ``kwargs`` go to LocalCluster (memory_limit=..., security=...);
    ``host``, ``processes`` and ``threads_per_worker`` cannot be overridden.

    NUMBA_NUM_THREADS goes into the nanny's *pre-spawn* environment, so a worker process has it from
    its first instruction: the post-spawn ``env`` comes too late when the parent's main module,
    which a spawned process re-imports, imports numba at its top."""
    import dask
    from distributed import LocalCluster
    for k in ("host", "ip", "interface", "processes", "threads_per_worker", "n_workers"):
        if k in kwargs:
            raise SweepError(f"start_local_cluster: {k!r} is fixed by the sweep runner")
    pre = dict(dask.config.get("distributed.nanny.pre-spawn-environ", {}) or {})
    pre.update({"NUMBA_NUM_THREADS": str(threads), "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1",
                "OPENBLAS_NUM_THREADS": "1"})
    with dask.config.set({"distributed.nanny.pre-spawn-environ": pre}), parent_numba_env():
        return LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, host=LOOPBACK,
                            dashboard_address=f"{LOOPBACK}:{8787 if dashboard else 0}", **kwargs)


def cluster_addresses(client) -> list[str]:
    info = client.scheduler_info()
    addrs = [info.get("address", "")]
    for a, w in info.get("workers", {}).items():
        addrs.append(a)
        if w.get("nanny"):
            addrs.append(w["nanny"])
    return addrs


def warm_numba_cache(raw: dict, base_path=None, steps: int = 2) -> float:
    """Run every stage of the case ``raw`` for ``steps`` steps (its drive, durations and outputs as
    they are: a cut duration would turn every ramp into a jump) through the StageRunner, into a
    temporary directory, so that each jitted kernel a run uses (forces, drive, output fields, state
    I/O) is compiled into the on-disk cache. Returns the seconds spent."""
    import copy
    import shutil
    import tempfile

    from fesnow.build import validate_case
    from fesnow.run.stages import RunInterrupted, StageRunner

    t0 = time.perf_counter()
    raw = copy.deepcopy(raw)
    for st in raw["stage"]:
        st["allow_unconverged"] = True  # a quasi-static stage cannot converge in a few steps
    raw.setdefault("solver", {})["energy_error_limit"] = 1e300
    case = validate_case(raw, base_path)
    tmp = tempfile.mkdtemp(prefix="fesnow-warm-")
    try:
        runner = StageRunner(case, tmp, progress=False)
        runner.steps_per_stage = steps
        runner.run()
    except RunInterrupted:  # the runner's SIGINT/SIGTERM handler caught a Ctrl-C
        raise KeyboardInterrupt from None
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return time.perf_counter() - t0


def kernel_signature(case) -> tuple:
    """What decides which kernels a case compiles: formulations, laws, hourglass kinds, stage features."""
    mats = case.data["materials"]
    parts = sorted({(p["formulation"], mats[p["material"]]["law"], p["hourglass"]["kind"])
                    for p in case.data["part"]})
    feats = sorted({(s["kind"], bool(s["load"]), bool(s["pressure"]), bool(s.get("mass_scaling")),
                     s["relaxation"]["damping"]) for s in case.stages})
    return tuple(parts), tuple(feats)
