"""Several cases side by side (``fesnow run A.toml B.toml --out DA DB``): one process per case, the cores
shared out among them, one progress bar per run.

On a small model a step is partly serial (Python orchestration of the kernels, small parallel loops), so
two one-thread runs on two cores finish sooner than the same runs one after the other on two threads each.
Every case is validated (schema, model, step budget) before any process starts; each child is an ordinary
``fesnow run CASE --out DIR`` with ``NUMBA_NUM_THREADS`` set to its share, writing its console output to
``DIR/console.log`` and its progress as JSON lines (``--progress json``) that this parent draws.
"""
from __future__ import annotations

import json
import os
import subprocess
import sys
import threading
import time
from pathlib import Path

from fesnow.errors import EXIT_INTERRUPTED

NOT_STARTED = -1


def child_command(case: str, out: str, *, no_plots: bool, no_report: bool, profile: bool = False) -> list[str]:
    cmd = [sys.executable, "-m", "fesnow", "run", case, "--out", out, "--progress", "json"]
    return cmd + (["--no-plots"] if no_plots else []) + (["--no-report"] if no_report else []) \
        + (["--profile"] if profile else [])


def _reader(proc: subprocess.Popen, log, bar, label: str) -> None:
    """Copy the child's output to its log; JSON progress lines move its bar instead."""
    for line in proc.stdout:
        if line.startswith('{"progress"'):
            try:
                p = json.loads(line)["progress"]
            except (ValueError, KeyError, TypeError):
                p = None
            if p and bar is not None:
                bar.set_description_str(f"{label}: {p['stage']}", refresh=False)
                bar.n = min(p["index"] + p["fraction"], bar.total)
                bar.set_postfix_str(f"{p['steps_per_s']:.0f} steps/s", refresh=False)
                bar.refresh()
            continue
        log.write(line)
        log.flush()


def run_side_by_side(cases: list[str], outs: list[str], *, jobs: int, stage_counts: list[int],
                     quiet: bool = False, no_plots: bool = False, no_report: bool = False,
                     profile: bool = False) -> int:
    """Run ``cases`` into ``outs``, ``jobs`` at a time, each with cores // jobs numba threads; the
    largest exit status of the children (0 when all completed). ``profile``: each child runs with
    ``--profile`` (its tables in DIR/console.log, DIR/profile.json)."""
    threads = max(1, (os.cpu_count() or 1) // jobs)
    env = dict(os.environ, NUMBA_NUM_THREADS=str(threads))
    todo = list(range(len(cases)))
    running: dict[int, tuple] = {}
    status: dict[int, int] = {}
    interrupted = False
    try:
        while todo or running:
            while todo and len(running) < jobs:
                i = todo.pop(0)
                running[i] = _start(outs[i], env, stage_counts[i], i, quiet,
                                    child_command(cases[i], outs[i], no_plots=no_plots, no_report=no_report,
                                                  profile=profile))
            for i in list(running):
                if running[i][0].poll() is None:
                    continue
                status[i] = _finish(*running.pop(i))
            if running:
                time.sleep(0.5)
    except KeyboardInterrupt:  # Ctrl-C reached the children too: each writes its checkpoint and stops
        interrupted = True
        for i in list(running):
            running[i][0].wait()
            status[i] = _finish(*running.pop(i))
        for i in todo:
            status[i] = NOT_STARTED
    for i, case in enumerate(cases):
        rc = status[i]
        word = {0: "completed", EXIT_INTERRUPTED: f"interrupted: fesnow run --resume {outs[i]}",
                NOT_STARTED: "not started"}.get(rc, f"FAILED (exit {rc})")
        print(f"{case} -> {outs[i]}: {word}; console output in {Path(outs[i]) / 'console.log'}")
        if rc not in (0, NOT_STARTED):
            for line in _tail(Path(outs[i]) / "console.log"):
                print(f"  {line}")
    return EXIT_INTERRUPTED if interrupted else max(status.values(), default=0)


def _start(out, env, n_stages, position, quiet, cmd):
    from tqdm import tqdm
    Path(out).mkdir(parents=True, exist_ok=True)
    log = open(Path(out) / "console.log", "w")
    proc = subprocess.Popen(cmd, env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, bufsize=1)
    bar = None if quiet else tqdm(total=n_stages, position=position, leave=True, desc=Path(out).name,
                                  bar_format="{desc}: {percentage:3.0f}%|{bar}| [{elapsed}<{remaining}{postfix}]")
    th = threading.Thread(target=_reader, args=(proc, log, bar, Path(out).name), daemon=True)
    th.start()
    return proc, log, bar, th


def _finish(proc, log, bar, th) -> int:
    """The child's exit status; killed by a signal: 128 + its number, as a shell reports it."""
    th.join()
    log.close()
    if bar is not None:
        bar.close()
    return proc.returncode if proc.returncode >= 0 else 128 - proc.returncode


def _tail(path: Path, n: int = 6) -> list[str]:
    try:
        return path.read_text().splitlines()[-n:]
    except OSError:
        return []
