"""``run_sweep``: validate every point, plan shared prefixes, run them on Dask, write the table.

Sweep directory layout::

    sweep.json                    the sweep: base case, fixed keys, varied keys, every point and its hash
    results.parquet               the table (fesnow.sweep.results), rewritten atomically as points finish
    runs/<case_hash>/             one run directory per distinct point (StageRunner layout, plus:)
        point.json                the point's record: status, error, stage summaries, final values
        attempts.log              one line per time a worker started it
        case.json                 the resolved case dictionary
    prefixes/<key>/               a shared prefix: the first stages of several points (prefix.json)

The hash of the resolved case names the run directory, so a rerun of the same sweep into the same
directory skips every point that has a record (completed, or failed unless ``retry_failed``).
"""
from __future__ import annotations

import time
import uuid
import warnings
from dataclasses import dataclass, field
from pathlib import Path

from fesnow.io.atomic import atomic_write_json

from .cluster import (cluster_addresses, kernel_signature, parent_numba_env, start_local_cluster, thread_plan,
                      warm_numba_cache)
from .plan import Prefix, plan_prefixes
from .resolve import ResolvedPoint, prefix_key, read_base_case, resolve_points
from .results import TABLE_NAME, build_table, write_table
from .spec import SweepError
from .tasks import ATTEMPTS, POINT_RECORD, PREFIX_RECORD, read_record, run_point, run_prefix

__all__ = ["run_sweep", "prepare_sweep", "SweepResult", "SweepPlan"]

TABLE_WRITE_INTERVAL_S = 2.0


@dataclass
class SweepPlan:
    out_dir: Path
    base_path: Path | None
    points: list[ResolvedPoint]
    unique: dict  # hash -> first ResolvedPoint with it
    records: dict  # hash -> record of a point already done
    todo: list[str]  # hashes to run
    prefixes: dict  # key -> Prefix (for the points to run)
    point_prefix: dict  # hash -> prefix key or None
    keys: list[str]

    def describe(self) -> str:
        done = len(self.unique) - len(self.todo)
        lines = [f"{len(self.points)} points, {len(self.unique)} distinct cases; {done} already done, "
                 f"{len(self.todo)} to run"]
        shared = sum(1 for h in self.todo if self.point_prefix.get(h))
        if self.prefixes:
            lines.append(f"{len(self.prefixes)} shared prefixes used by {shared} points:")
            for k, p in sorted(self.prefixes.items(), key=lambda kv: (kv[1].depth, kv[0])):
                lines.append(f"  prefix {k}: stages {p.stage_names} shared by {len(p.points)} points"
                             + (f" (starts from prefix {p.parent})" if p.parent else ""))
        else:
            lines.append("no shared prefixes")
        return "\n".join(lines)


@dataclass
class SweepResult:
    out_dir: Path
    table: object  # pandas.DataFrame
    n_points: int
    n_unique: int
    n_run: int  # points run by this call
    n_skipped: int  # distinct points already done
    n_failed: int  # points whose record says failed (this call or before)
    n_prefixes: int  # shared prefixes run by this call
    wall_s: float
    timings: dict = field(default_factory=dict)
    cluster: dict = field(default_factory=dict)

    @property
    def table_path(self) -> Path:
        return self.out_dir / TABLE_NAME


def prepare_sweep(base_case, points, out_dir, *, fixed: dict | None = None, retry_failed: bool = False,
                  min_shared: int = 2) -> SweepPlan:
    """Resolve and validate every point (raises SweepError naming point and key), find what is done in
    ``out_dir`` and plan the shared prefixes of the rest. Runs nothing, writes nothing."""
    base_raw, base_path = read_base_case(base_case)
    points = list(points)
    if not points:
        raise SweepError("the sweep has no points")
    resolved = resolve_points(base_raw, base_path, points, fixed)
    out = Path(out_dir).resolve()
    unique: dict[str, ResolvedPoint] = {}
    for p in resolved:
        unique.setdefault(p.hash, p)
    records, todo = {}, []
    for h in unique:
        rec = read_record(out / "runs" / h / POINT_RECORD)
        if rec is not None and rec.get("hash") == h and (rec.get("status") == "completed" or
                                                          (rec.get("status") == "failed" and not retry_failed)):
            records[h] = rec
        else:
            todo.append(h)
    prefixes, point_prefix = plan_prefixes([unique[h] for h in todo], min_points=min_shared)
    _reuse_done_prefixes(out, unique, todo, prefixes, point_prefix)
    keys = list(dict.fromkeys(k for p in points for k in p))
    return SweepPlan(out, base_path, resolved, unique, records, todo, prefixes, point_prefix, keys)


def _reuse_done_prefixes(out: Path, unique: dict, todo: list, prefixes: dict, point_prefix: dict) -> None:
    """A point still to run starts from the deepest completed prefix on disk whose stages it shares, when
    that is deeper than its planned one: a lone remaining point of an earlier sweep (or of another sweep
    into the same directory) then reruns none of the stages already run."""
    for h in todo:
        p = unique[h]
        have = prefixes[point_prefix[h]].depth if point_prefix.get(h) else 0
        for k in range(len(p.case.stages) - 1, have, -1):
            key = prefix_key(p.case, k)
            rec = read_record(out / "prefixes" / key / PREFIX_RECORD)
            if rec is not None and rec.get("hash") == key and rec.get("status") == "completed":
                pr = prefixes.setdefault(key, Prefix(key, k, None, [], [st["name"] for st in p.case.stages[:k]],
                                                      None, p.case.path))
                pr.points.append(h)
                point_prefix[h] = key
                break
    used = set()  # a planned prefix whose points all start deeper now is not run
    for h in todo:
        k = point_prefix.get(h)
        while k is not None and k not in used:
            used.add(k)
            k = prefixes[k].parent
    for k in [k for k in prefixes if k not in used]:
        del prefixes[k]


def _spec(kind: str, h: str, raw: dict, base_path, d: Path, threads) -> dict:
    return {"kind": kind, "hash": h, "raw": raw, "base_path": str(Path(base_path).resolve()) if base_path else None,
            "dir": str(d), "threads": threads}


def _driver_failure(kind: str, h: str, d: Path, exc: BaseException) -> dict:
    try:
        attempts = sum(1 for ln in open(d / ATTEMPTS, encoding="utf-8") if ln.strip())
    except OSError:
        attempts = 0
    return {"hash": h, "kind": kind, "status": "failed", "error": f"{type(exc).__name__}: {exc}",
            "traceback": None, "dir": str(d), "prefix": None, "shared_stages": 0, "attempts": attempts,
            "stages": [], "final": {}, "finished": time.time()}


def _connect(scheduler, security):
    """(client, owns_client) for an address, a Cluster or a Client."""
    from distributed import Client
    if isinstance(scheduler, Client):
        return scheduler, False
    if isinstance(scheduler, str):
        return Client(scheduler, security=security), True
    if hasattr(scheduler, "scheduler_address"):  # a Cluster object (LocalCluster, SLURMCluster, ...)
        return Client(scheduler, security=security), True
    raise SweepError(f"scheduler = {scheduler!r}: give an address (tcp://host:8786), a Cluster or a Client")


def run_sweep(base_case, points, out_dir, scheduler=None, workers: int | None = None, *,
              threads: int | None = None, fixed: dict | None = None, retries: int = 2,
              retry_failed: bool = False, progress: bool = True, security=None, dashboard: bool = False,
              title: str = "", design: dict | None = None, cluster_kwargs: dict | None = None,
              warm: bool = True, min_shared: int = 2) -> SweepResult:
    """Run every point of a sweep; return the table and counts.

    base_case: a case file path, a raw case dict (as tomllib gives it) or a loaded Case with a path.
    points: dicts ``{dotted key: value}`` (``fesnow.sweep.keys``), e.g. from ``grid_points`` or code.
    out_dir: the sweep directory (layout in this module's docstring); rerunning into it resumes.
    scheduler: None for a LocalCluster on 127.0.0.1 with ``workers`` processes of ``threads`` numba
        threads (workers x threads <= cores; defaults fill the cores); or the address of an existing
        scheduler (``tcp://host:8786``, ``tls://...`` with ``security``), a Cluster or a Client. Workers
        of an existing cluster need fesnow installed and ``out_dir`` (and the case's files) at the same
        path, e.g. on a shared file system.
    fixed: keys applied to every point before its own.
    retries: Dask reruns of a point whose task raised something other than a case or solver error
        (a point lost with its worker is rerun by the scheduler in any case, up to
        ``distributed.scheduler.allowed-failures`` times).
    retry_failed: rerun points whose earlier record says failed (default: they count as done).
    security: a ``distributed.Security`` for TLS (also used for the LocalCluster when given).
    min_shared: the fewest points that make a shared prefix.
    """
    import pandas  # noqa: F401  (fail early, before any work, if the sweep extra is missing)
    import distributed  # noqa: F401

    with parent_numba_env():  # worker (re)starts write the workers' NUMBA_NUM_THREADS into os.environ
        return _run_sweep(base_case, points, out_dir, scheduler, workers, threads, fixed, retries, retry_failed,
                          progress, security, dashboard, title, design, cluster_kwargs, warm, min_shared)


def _run_sweep(base_case, points, out_dir, scheduler, workers, threads, fixed, retries, retry_failed, progress,
               security, dashboard, title, design, cluster_kwargs, warm, min_shared) -> SweepResult:
    t0 = time.perf_counter()
    plan = prepare_sweep(base_case, points, out_dir, fixed=fixed, retry_failed=retry_failed,
                         min_shared=min_shared)
    timings = {"validate_s": time.perf_counter() - t0}
    out = plan.out_dir
    (out / "runs").mkdir(parents=True, exist_ok=True)
    atomic_write_json(out / "sweep.json", {
        "sweep_version": 1, "title": title, "base_case": str(plan.base_path.resolve()) if plan.base_path else None,
        "fixed": fixed or {}, "keys": plan.keys, "design": design or {},
        "points": [{"point": p.index, "hash": p.hash, "params": p.params} for p in plan.points],
        "updated": time.time()})
    records = dict(plan.records)
    for h in plan.todo:
        d = out / "runs" / h
        d.mkdir(parents=True, exist_ok=True)
        atomic_write_json(d / "case.json", plan.unique[h].raw)
        try:
            (d / POINT_RECORD).unlink()  # a failed record being retried
        except FileNotFoundError:
            pass

    def table():
        return build_table(plan.points, records, plan.keys)

    write_table(table(), out / TABLE_NAME)
    result = SweepResult(out, None, len(plan.points), len(plan.unique), 0, len(plan.unique) - len(plan.todo),
                         0, 0, 0.0, timings)
    if not plan.todo:
        return _finish(result, table(), records, t0)

    if warm:
        tw = time.perf_counter()
        seen = set()
        for h in plan.todo:
            sig = kernel_signature(plan.unique[h].case)
            if sig not in seen:
                seen.add(sig)
                try:
                    warm_numba_cache(plan.unique[h].raw, plan.base_path)
                except Exception as e:  # noqa: BLE001 - a speed-up only: the workers compile for themselves
                    warnings.warn(f"numba warm-up of point {h} failed ({type(e).__name__}: {e}); the workers "
                                  f"compile their kernels themselves", RuntimeWarning, stacklevel=2)
        timings["warm_s"] = time.perf_counter() - tw

    tc = time.perf_counter()
    cluster = None
    if scheduler is None:
        workers, threads = thread_plan(workers, threads)
        kw = dict(cluster_kwargs or {})
        if security is not None:
            kw.update(security=security, protocol="tls")
        cluster = start_local_cluster(workers, threads, dashboard=dashboard, **kw)
        client, owns = _connect(cluster, security)
    else:
        client, owns = _connect(scheduler, security)
    timings["cluster_s"] = time.perf_counter() - tc
    try:
        result.cluster = {"addresses": cluster_addresses(client), "workers": len(client.scheduler_info()["workers"]),
                          "threads_per_worker": threads, "local": cluster is not None}
        _submit_and_wait(client, plan, records, result, retries, threads, progress, table)
    finally:
        tr = time.perf_counter()
        try:
            if owns:
                client.close()
            if cluster is not None:
                cluster.close()
        finally:
            for h in plan.todo:  # points that finished on disk after an interrupt, say
                if h not in records:
                    rec = read_record(out / "runs" / h / POINT_RECORD)
                    if rec is not None and rec.get("hash") == h:
                        records[h] = rec
            write_table(table(), out / TABLE_NAME)
        timings["shutdown_s"] = time.perf_counter() - tr
    return _finish(result, table(), records, t0)


def _finish(result: SweepResult, df, records: dict, t0: float) -> SweepResult:
    result.table = df
    result.n_failed = int((df["status"] == "failed").sum()) if len(df) else 0
    result.wall_s = time.perf_counter() - t0
    return result


def _submit_and_wait(client, plan: SweepPlan, records: dict, result: SweepResult, retries: int, threads,
                     progress: bool, table) -> None:
    from distributed import as_completed
    from tqdm import tqdm

    out = plan.out_dir
    token = uuid.uuid4().hex[:8]
    ts = time.perf_counter()
    upstream: dict = {}  # prefix key -> record (done before) or future
    for key, pr in sorted(plan.prefixes.items(), key=lambda kv: kv[1].depth):
        d = out / "prefixes" / key
        rec = read_record(d / PREFIX_RECORD)
        if rec is not None and rec.get("hash") == key and rec.get("status") == "completed":
            upstream[key] = rec
            continue
        if rec is not None:
            (d / PREFIX_RECORD).unlink()
        d.mkdir(parents=True, exist_ok=True)
        parent = upstream[pr.parent] if pr.parent else None
        spec = _spec("prefix", key, pr.raw, pr.base_path, d, threads)
        upstream[key] = client.submit(run_prefix, spec, parent, key=f"fesnow-prefix-{key}-{token}",
                                      retries=retries, pure=False)
        result.n_prefixes += 1
    futs = {}
    for h in plan.todo:
        p = plan.unique[h]
        pk = plan.point_prefix.get(h)
        spec = _spec("point", h, p.raw, p.case.path, out / "runs" / h, threads)
        f = client.submit(run_point, spec, upstream[pk] if pk else None, key=f"fesnow-point-{h}-{token}",
                          retries=retries, pure=False)
        futs[f] = h
    bar = tqdm(total=len(futs), unit="point", desc="sweep", disable=not progress, smoothing=0.1,
               dynamic_ncols=True)
    failed = 0
    last = time.perf_counter()
    try:
        for f in as_completed(list(futs)):
            h = futs[f]
            if f.status == "finished":
                rec = f.result()
            else:
                d = out / "runs" / h
                try:
                    exc = f.exception()
                except BaseException as e:  # cancelled
                    exc = e
                rec = _driver_failure("point", h, d, exc)
                atomic_write_json(d / POINT_RECORD, rec)
            records[h] = rec
            result.n_run += 1
            failed += rec.get("status") != "completed"
            bar.set_postfix(failed=failed, refresh=False)
            bar.update(1)
            if time.perf_counter() - last > TABLE_WRITE_INTERVAL_S:
                write_table(table(), out / TABLE_NAME)
                last = time.perf_counter()
    except BaseException:
        client.cancel(list(futs) + [u for u in upstream.values() if not isinstance(u, dict)])
        raise
    finally:
        bar.close()
        result.timings["run_s"] = time.perf_counter() - ts
