"""Compile-time inventory of a cold first run: which numba functions compile, for how long, and how many
type signatures each (a second signature of one kernel is a duplicate specialisation: int32 vs int64
indices, C vs A layout, a read-only array, and costs a whole compile again).

    python benchmarks/compile_inventory.py [CASE] [--steps N] [--json OUT] [--top 30] [--warm]

The measurement runs in a fresh child process with an empty numba cache (``XDG_CACHE_HOME`` set to a
temporary directory, ``NUMBA_CACHE_DIR`` unset, so that fesnow keys its cache there: fesnow/__init__.py)
and ``NUMBA_NUM_THREADS=1``. The child builds the case's ``StageRunner`` and runs the first ``--steps``
steps of every stage (each stage stopped as by an interrupt; its state is kept as the stage's end state,
so that a later ``restart_from`` finds one). numba's event API (``numba:compile``, one event per
dispatcher compile, nested for a callee compiled during its caller's type inference) gives per function
the inclusive time and the exclusive time (less the nested compiles); the total compile time is the sum
of the exclusive times (= the sum over the outermost compiles).
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DEFAULT_CASE = ROOT / "cases" / "tire_on_snow_plain.toml"


def _child(case_path: str, steps: int, out_json: str) -> None:
    import numba  # noqa: F401  (before fesnow: fesnow/__init__.py then re-reads the cache directory)
    from numba.core import event as ev

    records: dict[str, dict] = {}
    stack: list[list] = []  # [name, t_start, nested seconds]

    class Recorder(ev.Listener):
        def on_start(self, event):
            stack.append([_name(event.data["dispatcher"]), time.perf_counter(), 0.0])

        def on_end(self, event):
            name, t0, nested = stack.pop()
            dt = time.perf_counter() - t0
            if stack:
                stack[-1][2] += dt
            r = records.setdefault(name, {"inclusive_s": 0.0, "exclusive_s": 0.0, "signatures": []})
            r["inclusive_s"] += dt if not any(s[0] == name for s in stack) else 0.0
            r["exclusive_s"] += dt - nested
            r["signatures"].append(", ".join(str(a) for a in event.data["args"]))

    ev.register("numba:compile", Recorder())
    phases = {}
    t0 = time.perf_counter()
    from fesnow.build import load_case
    from fesnow.run.stages import RunInterrupted, StageRunner
    case = load_case(case_path)
    phases["import + load"] = time.perf_counter() - t0
    t1 = time.perf_counter()
    with tempfile.TemporaryDirectory() as run_dir:
        runner = StageRunner(case, run_dir, progress=False)
        runner.checkpoint_interval = 1e30
        runner.first_checkpoint = (1e30, 10 ** 12)
        runner.write_status("running")
        runner.apply_initial_stress()
        phases["build"] = time.perf_counter() - t1
        for i, stage in enumerate(case.stages):
            t1 = time.perf_counter()
            try:
                runner._run_stage(i, None, steps)
            except RunInterrupted:
                pass
            runner.save_state(runner._stage_dir(stage["name"]) / "end_state.h5", {"stage": stage["name"]})
            phases[f"stage {stage['name']}"] = time.perf_counter() - t1
    phases["total"] = time.perf_counter() - t0
    Path(out_json).write_text(json.dumps({"case": str(case_path), "steps": steps, "phases": phases,
                                          "functions": records}, indent=1))


def _name(dispatcher) -> str:
    f = dispatcher.py_func
    return f"{f.__module__}.{f.__qualname__}"


def measure(case: str, steps: int, warm: bool = False) -> dict:
    """Run the child with an empty cache; its JSON record. ``warm``: then once more on the cache the
    first run filled (record under "warm": what compiles again is what the cache does not keep)."""
    with tempfile.TemporaryDirectory() as tmp:
        env = {k: v for k, v in os.environ.items() if k not in ("NUMBA_CACHE_DIR", "_FESNOW_NUMBA_CACHE")}
        env.update(XDG_CACHE_HOME=tmp, NUMBA_NUM_THREADS=env.get("NUMBA_NUM_THREADS", "1"))
        recs = []
        for k in range(2 if warm else 1):
            out = Path(tmp) / f"inventory{k}.json"
            subprocess.run([sys.executable, __file__, "--child", case, "--steps", str(steps), "--json", str(out)],
                           env=env, check=True)
            recs.append(json.loads(out.read_text()))
        if warm:
            recs[0]["warm"] = recs[1]
        return recs[0]


def report(rec: dict, top: int) -> str:
    fns = rec["functions"]
    total = sum(r["exclusive_s"] for r in fns.values())
    n_sig = sum(len(r["signatures"]) for r in fns.values())
    lines = [f"case {rec['case']}, first {rec['steps']} steps of each stage, empty numba cache, "
             f"NUMBA_NUM_THREADS={os.environ.get('NUMBA_NUM_THREADS', '1')}",
             f"compile time {total:.1f} s in {len(fns)} functions, {n_sig} signatures; wall: "
             + ", ".join(f"{k} {v:.1f} s" for k, v in rec["phases"].items()), "",
             f"top {top} by exclusive compile time (inclusive: with the callees compiled inside it)",
             f"{'exclusive s':>11} {'inclusive s':>11} {'sigs':>4}  function"]
    for name, r in sorted(fns.items(), key=lambda kv: -kv[1]["exclusive_s"])[:top]:
        lines.append(f"{r['exclusive_s']:11.2f} {r['inclusive_s']:11.2f} {len(r['signatures']):4d}  {name}")
    dup = {k: r for k, r in fns.items() if len(r["signatures"]) > 1}
    lines += ["", f"functions with more than one signature: {len(dup)} "
              f"({sum(r['exclusive_s'] for r in dup.values()):.1f} s exclusive in all their signatures)"]
    for name, r in sorted(dup.items(), key=lambda kv: -kv[1]["exclusive_s"]):
        lines.append(f"  {name}: {len(r['signatures'])} signatures, {r['exclusive_s']:.2f} s")
        for s in r["signatures"]:
            lines.append(f"      ({s})")
    if "warm" in rec:
        w = rec["warm"]
        wt = sum(r["exclusive_s"] for r in w["functions"].values())
        lines += ["", f"second run on the filled cache: {wt:.1f} s compiling in {len(w['functions'])} functions "
                  "(not cached); wall: " + ", ".join(f"{k} {v:.1f} s" for k, v in w["phases"].items())]
        for name, r in sorted(w["functions"].items(), key=lambda kv: -kv[1]["exclusive_s"]):
            lines.append(f"  {r['exclusive_s']:8.2f} s  {len(r['signatures'])} sig.  {name}")
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("case", nargs="?", default=str(DEFAULT_CASE))
    ap.add_argument("--steps", type=int, default=3, help="steps of each stage (default 3)")
    ap.add_argument("--top", type=int, default=30)
    ap.add_argument("--json", help="also write the record as JSON here")
    ap.add_argument("--warm", action="store_true", help="then run again on the filled cache: what it does not keep")
    ap.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    a = ap.parse_args(argv)
    if a.child:
        _child(a.case, a.steps, a.json)
        return 0
    rec = measure(a.case, a.steps, a.warm)
    if a.json:
        Path(a.json).write_text(json.dumps(rec, indent=1))
    print(report(rec, a.top))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
