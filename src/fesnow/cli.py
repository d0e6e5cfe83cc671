"""fesnow command line: check, run, material, bench, sweep, report; the study tools (effects, block, gap,
gap-bench) in cli_studies.py (see ``fesnow --help``)."""
from __future__ import annotations

import argparse
import json
import re
import sys
import time
from pathlib import Path

from fesnow.cli_studies import add_study_commands
from fesnow.errors import EXIT_BAD_INPUT, EXIT_INTERRUPTED, EXIT_NOT_CONVERGED, EXIT_RUN_FAILED, BadInput


def _threads(n: int | None) -> None:
    """Use n numba threads, at most the pool's size (NUMBA_NUM_THREADS, default: the cores).

    Through numba.set_num_threads: setting NUMBA_NUM_THREADS in this process would make numba, which
    re-reads its environment at every compilation, refuse any later cold-cache compilation ("Cannot
    set NUMBA_NUM_THREADS to a different value once the threads have been launched")."""
    if not n:
        return
    import numba
    pool = numba.config.NUMBA_NUM_THREADS
    if n > pool:
        print(f"fesnow: --threads {n}: numba's pool has {pool} thread(s) (NUMBA_NUM_THREADS); using {pool}",
              file=sys.stderr)
    numba.set_num_threads(max(1, min(int(n), pool)))


def cmd_check(args) -> int:
    from fesnow.build import load_case
    from fesnow.run.estimate import estimate
    case = load_case(args.case)
    print(estimate(case, measure=not args.no_timing))
    return 0


def _pid_alive(pid) -> bool:
    import os
    try:
        os.kill(int(pid), 0)
    except ProcessLookupError:
        return False
    except (PermissionError, OverflowError, ValueError, TypeError):
        return True
    return True


def _resume_check(out: Path) -> None:
    """Before resuming DIR: refuse a run that is still alive; report a dead 'running' run as died."""
    import json as _json
    if not out.is_dir():
        raise BadInput(f"--resume {out}: no such run directory")
    rj = out / "run.json"
    try:
        run = _json.loads(rj.read_text())
    except (OSError, ValueError):
        run = {}
    if not isinstance(run, dict):
        run = {}
    if run.get("status") == "running" and run.get("pid") is not None:
        if _pid_alive(run["pid"]):
            raise BadInput(f"--resume {out}: the run is still running (pid {run['pid']}); stop it first")
        beat = run.get("heartbeat")
        age = f", last heartbeat {time.time() - float(beat):.0f} s ago" if isinstance(beat, (int, float)) else ""
        print(f"fesnow: the run in {out} died (pid {run['pid']} is gone{age})", file=sys.stderr)
        if not (out / "checkpoint.h5").exists():
            from fesnow.io.atomic import atomic_write_json
            run.update(status="died", message=f"the process (pid {run['pid']}) died before the first checkpoint")
            atomic_write_json(rj, run)
            raise BadInput(f"nothing to resume: the run in {out} died before its first checkpoint; "
                           f"start it again with fesnow run CASE --out {out}")


def _absolute_files(text: str, base: Path) -> str:
    """The case text with every relative ``file = "..."`` (mesh sources, includes) made absolute from
    ``base``, so that the copy in a run directory reads the same meshes from anywhere."""
    def absolute(m):
        p = Path(m.group(2))
        return m.group(1) + json.dumps(str(p if p.is_absolute() else (base / p).resolve()))
    return re.sub(r'((?:"file"|\bfile)\s*=\s*)"([^"]*)"', absolute, text)


def cmd_run(args) -> int:
    from fesnow.build import check_step_budget, load_case
    from fesnow.run.stages import RunInterrupted, StageRunner
    if not args.case and args.out and len(args.out) > 1:  # "fesnow run --out DIR CASE": argparse gave CASE to --out
        raise BadInput(f"--out {' '.join(args.out)}: --out takes the run directories, one per case; give the "
                       f"case(s) first: fesnow run CASE... --out DIR...")
    if len(args.case) > 1:
        return _run_several(args)
    if args.out and len(args.out) > 1:
        raise BadInput(f"--out: {len(args.out)} directories for one case")
    if args.resume:
        out = Path(args.resume)
        _resume_check(out)
        case_path = args.case[0] if args.case else (out / "case.toml")
    else:
        if not args.case:
            print("fesnow run: give CASE (or --resume DIR)", file=sys.stderr)
            return 2
        out = Path(args.out[0] if args.out else Path("runs") / Path(args.case[0]).stem)
        case_path = args.case[0]
        if out.exists() and not out.is_dir():
            raise BadInput(f"--out {out}: exists and is not a directory")
    # the case is validated completely (schema, model, step budget) before anything is written to DIR
    case = load_case(case_path)
    runner = StageRunner(case, out, progress=False if args.quiet else ("json" if args.progress == "json" else True),
                         profile=args.profile)
    check_step_budget(case, runner.model)
    out.mkdir(parents=True, exist_ok=True)
    args._log_dir = out
    if not args.resume:
        from fesnow.io.atomic import atomic_write_text
        text = Path(case_path).read_text()
        base = (Path(case_path).parent / str(case.data.get("_extends", ""))).resolve() \
            if case.data.get("_extends") else None
        if base is not None:  # the copy in DIR (for --resume) names its base case by its absolute path
            text = re.sub(r'(?m)^extends\s*=\s*"[^"]*"', lambda _m: f'extends = {json.dumps(str(base))}', text)
        text = _absolute_files(text, Path(case_path).parent)  # and its mesh files too
        atomic_write_text(out / "case.toml", text)
    t0 = time.perf_counter()
    try:
        results = runner.run(resume=bool(args.resume))
    except RunInterrupted as e:
        print(f"fesnow: {e}. Resume with: fesnow run --resume {out}", file=sys.stderr)
        return 130
    for r in results:
        crit = f", criterion {r.criterion}" if r.criterion else ""
        print(f"stage {r.name}: {r.steps} steps, {r.wall_s:.2f} s wall, dt {r.dt_min:.3g}..{r.dt_max:.3g} s, "
              f"energy error {r.health.get('energy_error', float('nan')):.2e}{crit}")
    if not args.no_plots:
        from fesnow.postproc_run import plot_run
        for p in plot_run(out):
            print(f"plot: {p}")
    if case.data.get("wheel") and not args.no_report:  # a wheel protocol: the slip-traction report
        from fesnow.report import build_report
        summary = build_report([out], out / "report", plots_on=not args.no_plots)
        for k, v in summary["series"].items():
            print(f"{k}: peak Fx/Fz {v['peak_traction_coeff']}, slip at peak {v['slip_at_peak']}, "
                  f"peak braking {v['peak_braking_coeff']}, r_e {v['r_e_m']}")
        print(f"report: {out / 'report' / 'index.html'}")
    print(f"results in {out} ({time.perf_counter() - t0:.1f} s)")
    return 0


def _run_several(args) -> int:
    """``fesnow run A B --out DA DB``: all validated first, then side by side (run/side_by_side.py)."""
    from fesnow.build import build_model, check_runnable, load_case
    from fesnow.run.side_by_side import run_side_by_side
    if args.resume:
        raise BadInput("--resume takes one run directory, not several cases")
    outs = args.out or [str(Path("runs") / Path(c).stem) for c in args.case]
    if len(outs) != len(args.case):
        raise BadInput(f"--out: {len(outs)} directories for {len(args.case)} cases (give one per case)")
    if len(set(map(lambda o: Path(o).resolve(), outs))) != len(outs):
        raise BadInput(f"--out {' '.join(outs)}: two cases would write to the same directory")
    if args.jobs is not None and args.jobs < 1:
        raise BadInput(f"--jobs {args.jobs}: must be at least 1")
    stages = []
    for c, o in zip(args.case, outs):
        if Path(o).exists() and not Path(o).is_dir():
            raise BadInput(f"--out {o}: exists and is not a directory")
        case = load_case(c)  # every case valid before any of them starts
        check_runnable(case, build_model(case))
        stages.append(len(case.stages))
    import os
    jobs = args.jobs or min(len(args.case), os.cpu_count() or 1)
    return run_side_by_side(args.case, outs, jobs=jobs, stage_counts=stages, quiet=args.quiet,
                            no_plots=args.no_plots, no_report=args.no_report, profile=args.profile)


MAX_MATERIAL_STEPS = 10_000_000


def _material_args(args) -> tuple[dict, list]:
    """Check the ``fesnow material`` arguments; BadInput names the option and the value."""
    import math
    from fesnow.materials.cap_paths import PATHS as CAP_PATHS
    from fesnow.materials.point_driver import PATHS
    from fesnow.materials.registry import LAWS
    from fesnow.errors import did_you_mean
    if args.law not in LAWS:
        raise BadInput(f"law {args.law!r}: unknown{did_you_mean(str(args.law), LAWS)}; known: {sorted(LAWS)}")
    paths = CAP_PATHS if args.law == "drucker_prager_cap" else PATHS
    if args.path not in paths:
        raise BadInput(f"--path {args.path!r}: unknown path for {args.law}{did_you_mean(args.path, paths)}; "
                       f"choices: {', '.join(paths)}")
    if not math.isfinite(args.max) or (args.max <= 0 and args.path != "simple_shear") or args.max == 0:
        raise BadInput(f"--max {args.max!r}: must be a finite number"
                       + (" != 0" if args.path == "simple_shear" else " > 0"))
    if not 1 <= args.steps <= MAX_MATERIAL_STEPS:
        raise BadInput(f"--steps {args.steps}: must be an integer from 1 to {MAX_MATERIAL_STEPS}")
    if not math.isfinite(args.confining_pa):
        raise BadInput(f"--confining-pa {args.confining_pa!r}: must be a finite number")
    params = {"preset": args.preset} if args.preset else {}
    for kv in args.set or []:
        k, eq, v = kv.partition("=")
        if not eq or not k.strip():
            raise BadInput(f"--set {kv!r}: expected KEY=VALUE")
        try:
            x = float(v)
        except ValueError:
            raise BadInput(f"--set {kv!r}: {v!r} is not a number") from None
        if not math.isfinite(x):
            raise BadInput(f"--set {kv!r}: must be a finite number")
        params[k.strip()] = x
    unload = []
    if args.unload_at:
        for x in args.unload_at.split(","):
            try:
                unload.append(float(x))
            except ValueError:
                raise BadInput(f"--unload-at {args.unload_at!r}: {x!r} is not a number (give comma-separated "
                               "strains)") from None
            if not math.isfinite(unload[-1]):
                raise BadInput(f"--unload-at {args.unload_at!r}: {x!r} must be finite")
    if args.csv and Path(args.csv).is_dir():
        raise BadInput(f"--csv {args.csv}: is a directory; give a file name")
    return params, unload


def cmd_material(args) -> int:
    import io
    import numpy as np
    from fesnow.materials.registry import LAWS
    if args.list or not args.law:
        for name, law in LAWS.items():
            print(f"{name:20s} {law.description}  presets: {', '.join(sorted(law.presets)) or '-'}")
        return 0
    params, unload = _material_args(args)
    try:
        if args.law == "drucker_prager_cap":
            from fesnow.materials.cap_paths import COLUMNS, run_cap_path
            table = run_cap_path(params, args.path, args.max, args.steps, confining_pa=args.confining_pa,
                                 unload_at=unload)
        else:
            from fesnow.materials.point_driver import COLUMNS, run_hyperelastic_path
            table = run_hyperelastic_path(args.law, params, args.path, args.max, args.steps)
    except ValueError as e:  # the drivers' argument checks (MaterialError included)
        raise BadInput(str(e)) from None
    buf = io.StringIO()
    fmt = "%.10g" if args.law == "drucker_prager_cap" else "%.17g"  # the drivers' own CSV formats
    np.savetxt(buf, np.asarray(table) + 0.0, delimiter=",", header=",".join(COLUMNS), comments="", fmt=fmt)
    if args.csv:
        from fesnow.io.atomic import atomic_write_text
        atomic_write_text(args.csv, buf.getvalue())
        print(f"wrote {args.csv} ({len(table)} rows)")
    else:
        sys.stdout.write(buf.getvalue())
    return 0


def cmd_bench(args) -> int:
    from fesnow.bench import run_bench
    result = run_bench(args.what, args)
    print(json.dumps(result))
    return 0


def cmd_sweep(args) -> int:
    import signal

    from fesnow.sweep import SweepError, load_sweep, prepare_sweep, run_sweep

    def _term(signum, frame):  # a batch system's SIGTERM stops the sweep like Ctrl-C: cleanly
        raise KeyboardInterrupt
    signal.signal(signal.SIGTERM, _term)
    try:
        spec = load_sweep(args.sweep)
        retries = spec.retries if args.retries is None else args.retries
        if args.dry_run:
            print(prepare_sweep(spec.base_case, spec.points, args.out, fixed=spec.fixed,
                                retry_failed=args.retry_failed).describe())
            return 0
        security = None
        if args.tls_ca_file or args.tls_cert or args.tls_key:
            from distributed.security import Security
            c, k = args.tls_cert, args.tls_key  # also the local cluster's, when there is no --scheduler
            security = Security(tls_ca_file=args.tls_ca_file, tls_client_cert=c, tls_client_key=k,
                                tls_scheduler_cert=c, tls_scheduler_key=k, tls_worker_cert=c, tls_worker_key=k,
                                require_encryption=True)
        res = run_sweep(spec.base_case, spec.points, args.out, scheduler=args.scheduler, workers=args.workers,
                        threads=args.sweep_threads, fixed=spec.fixed, retries=retries,
                        retry_failed=args.retry_failed, progress=not args.quiet, security=security,
                        dashboard=args.dashboard, title=spec.title, design=spec.design)
    except SweepError as e:
        print(f"fesnow: invalid sweep: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"fesnow: sweep interrupted; the points done are kept in {args.out}. Resume with the same "
              "command.", file=sys.stderr)
        return 130
    print(f"{res.n_points} points ({res.n_unique} distinct): {res.n_run} run, {res.n_skipped} already done, "
          f"{res.n_failed} failed; {res.n_prefixes} shared prefixes run; {res.wall_s:.1f} s")
    if res.n_failed:
        for _, row in res.table[res.table["status"] == "failed"].iterrows():
            print(f"  point {row['point']} failed: {row['error']}", file=sys.stderr)
    print(f"table: {res.table_path}")
    return 0 if res.n_failed == 0 else 1


def cmd_report(args) -> int:
    from fesnow.report import build_report
    for d in args.run_dirs:
        if not Path(d).is_dir():
            print(f"fesnow report: {d} is not a directory", file=sys.stderr)
            return 2
    try:
        summary = build_report(args.run_dirs, args.out, measured=args.measured, plots_on=not args.no_plots)
    except ValueError as e:
        print(f"fesnow report: {e}", file=sys.stderr)
        return 2
    out = Path(args.out)
    for k, v in summary["series"].items():
        print(f"{k}: peak Fx/Fz {v['peak_traction_coeff']}, slip at peak {v['slip_at_peak']}, "
              f"peak braking {v['peak_braking_coeff']}, r_e {v['r_e_m']}")
    for n in summary["notes"]:
        print(f"note: {n}")
    print(f"report: {out / 'index.html'}; summary: {out / 'summary.json'}")
    if summary["problems"]:
        for q in summary["problems"]:
            print(f"fesnow report: data not read: {q}", file=sys.stderr)
        if not args.allow_partial:
            print(f"fesnow report: {len(summary['problems'])} problem(s) above: the report is partial (listed in "
                  "it); --allow-partial accepts that", file=sys.stderr)
            return EXIT_RUN_FAILED
    return 0


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="fesnow",
        description="Explicit finite-element solver for tire-snow interaction. Describe a staged case in "
                    "TOML (see cases/ and docs/case_format.md), validate it with 'fesnow check', run it with "
                    "'fesnow run', open the XDMF fields in ParaView.")
    p.add_argument("--threads", type=int, default=None, help="numba threads (default: all cores)")
    sub = p.add_subparsers(dest="command", required=True)

    c = sub.add_parser("check", help="validate a case and print counts, memory, stable time step and cost",
                       description="Validate CASE without running it: node, element and block counts, memory, "
                                   "the stable time step and the step count and cost estimate per stage.")
    c.add_argument("case")
    c.add_argument("--no-timing", action="store_true", help="skip the short timing sample")
    c.set_defaults(func=cmd_check)

    r = sub.add_parser("run", help="run a case (progress bar, checkpoints, XDMF fields, history)",
                       description="Run the stages of CASE into --out DIR. Ctrl-C or SIGTERM writes a checkpoint; "
                                   "'fesnow run --resume DIR' continues it. Several cases with as many --out "
                                   "directories run side by side, one process each (every case is validated "
                                   "first); the exit status is the worst of theirs.")
    r.add_argument("case", nargs="*", help="one case, or several to run side by side (one process each)")
    r.add_argument("--out", nargs="+", metavar="DIR",
                   help="run directory (default runs/<case name>), one per case")
    r.add_argument("--jobs", type=int, default=None,
                   help="several cases: how many run at once (default: all, at most one per core); the cores "
                        "are shared out among them as numba threads")
    r.add_argument("--resume", metavar="DIR", help="continue the interrupted run in DIR")
    r.add_argument("--quiet", action="store_true", help="no progress bar")
    r.add_argument("--progress", choices=("bar", "json"), default="bar",
                   help="json: one progress line of JSON on stdout every 2 s instead of the bar (for a parent "
                        "process)")
    r.add_argument("--no-plots", action="store_true", help="do not draw the history plots")
    r.add_argument("--profile", action="store_true",
                   help="time each component of every stage (each element block's compute, the gather into "
                        "f_int, each contact pair, tie and mounting, rigid bodies and groups, external forces, "
                        "central difference, energies, erosion, history and wheel sampling, field output, "
                        "checkpoints): a table of ms per step and %% of the stage's wall time after each stage "
                        "and DIR/profile.json; results are identical to a run without it")
    r.add_argument("--no-report", action="store_true",
                   help="a case with a [wheel] protocol writes DIR/report (fesnow report DIR); skip it")
    r.set_defaults(func=cmd_run)

    m = sub.add_parser("material", help="drive one material point along a homogeneous path",
                       description="Drive one integration point of LAW from the undeformed state to --max in "
                                   "--steps equal increments and write steps+1 CSV rows. Hyperelastic paths: "
                                   "uniaxial, equibiaxial, planar (X = stretch), simple_shear (X = gamma); columns "
                                   "stretch,sigma11,sigma22,sigma33,sigma12. drucker_prager_cap paths: hydrostatic, "
                                   "confined, triaxial (X = log strain, compression positive); columns "
                                   "eps_axial,eps_vol,p,q,sigma11,sigma22,sigma33,eps_vol_pl,density.")
    m.add_argument("law", nargs="?")
    m.add_argument("--list", action="store_true", help="list the laws and their presets")
    m.add_argument("--preset")
    m.add_argument("--set", action="append", metavar="KEY=VALUE", help="override a parameter")
    m.add_argument("--path", default="uniaxial")
    m.add_argument("--max", type=float, default=2.0)
    m.add_argument("--steps", type=int, default=50)
    m.add_argument("--csv")
    m.add_argument("--confining-pa", type=float, default=0.0, help="triaxial confining pressure (Pa)")
    m.add_argument("--unload-at", help="comma-separated strains at which to unload and reload")
    m.set_defaults(func=cmd_material)

    b = sub.add_parser("bench", help="benchmarks: print ns per element-cycle as a JSON last line",
                       description="Time the explicit step on a block of elements (median of repeats after "
                                   "warm-up) and print a JSON object as the last line.")
    b.add_argument("what", choices=("hex8", "snow", "contact", "shell", "mpm"))
    b.add_argument("--elements", type=int, default=100_000, help="elements (mpm: particles)")
    b.add_argument("--threads", dest="bench_threads", type=int, default=1)
    b.add_argument("--steps", type=int, default=20)
    b.add_argument("--repeats", type=int, default=5)
    b.add_argument("--formulation", default="C3D8R", choices=("C3D8R", "C3D8"))
    b.add_argument("--nodes", type=int, default=10_000, help="contact: slave nodes (bottom of the block)")
    b.add_argument("--master", default="facets", choices=("facets", "plane"), help="contact: road as R3D4 "
                   "facets or an analytic plane")
    b.add_argument("--distribution", default="node", choices=("node", "mortar"), help="contact: master side")
    b.set_defaults(func=cmd_bench)

    w = sub.add_parser("sweep", help="run a parameter sweep of a case on a Dask cluster (docs/sweep.md)",
                       description="Run every point of SWEEP.toml (a base case and the dotted keys to vary: "
                                   "grid, list of points, random or Latin hypercube) into --out DIR: one run "
                                   "directory per point and results.parquet. Every point is validated before "
                                   "any runs; shared first stages run once; rerunning into DIR skips the points "
                                   "already done. Exit status 1 if a point failed.")
    w.add_argument("sweep", help="the sweep file (TOML)")
    w.add_argument("--out", required=True, help="sweep directory")
    w.add_argument("--scheduler", metavar="ADDRESS", help="run on this Dask scheduler (tcp://host:8786, tls://...) "
                                                          "instead of a local cluster on 127.0.0.1")
    w.add_argument("--workers", type=int, help="local cluster: worker processes (default: cores / threads)")
    w.add_argument("--threads", dest="sweep_threads", type=int,
                   help="numba threads per worker (default: cores / workers); workers x threads <= cores")
    w.add_argument("--retries", type=int, help="reruns of a point whose task crashed (default: the file's, or 2)")
    w.add_argument("--retry-failed", action="store_true", help="rerun points recorded as failed")
    w.add_argument("--dry-run", action="store_true", help="validate and print the plan; run nothing")
    w.add_argument("--quiet", action="store_true", help="no progress bar")
    w.add_argument("--dashboard", action="store_true", help="local cluster: Dask dashboard on 127.0.0.1:8787")
    w.add_argument("--tls-ca-file", help="TLS: CA certificate (with --tls-cert/--tls-key; scheduler tls://...)")
    w.add_argument("--tls-cert", help="TLS: this client's certificate")
    w.add_argument("--tls-key", help="TLS: this client's private key")
    w.set_defaults(func=cmd_sweep)

    rp = sub.add_parser("report", help="HTML report with plots and a JSON summary of rolling runs",
                        description="Read RUN_DIR... (stages/<stage>/traction.csv, loading.csv, footprint.npz, "
                                    "run.json) and write DIR/index.html, DIR/summary.json and PNG plots: traction "
                                    "against time and slip with a smoothing fit and band, studded against "
                                    "non-studded per slip band, loading curves, footprints, the numerical health "
                                    "of every stage (docs/report.md).")
    rp.add_argument("run_dirs", nargs="+", metavar="RUN_DIR")
    rp.add_argument("--out", required=True, metavar="DIR", help="report directory")
    rp.add_argument("--measured", metavar="CSV", help="measured data to overlay (columns slip and Fx_Fz or mu; "
                                                      "optional label)")
    rp.add_argument("--no-plots", action="store_true", help="numbers only: HTML and JSON without the PNGs")
    rp.add_argument("--allow-partial", action="store_true",
                    help="exit 0 even when some data could not be read (a damaged or empty table, a truncated "
                         "run.json, a directory that is not a run); without it that is exit 3. Either way the "
                         "problems are listed in the report and in summary.json 'problems'")
    rp.set_defaults(func=cmd_report)

    add_study_commands(sub)  # effects, block, gap, gap-bench (cli_studies.py)
    return p


def _log_traceback(args, exc) -> Path:
    """Write the full traceback to DIR/fesnow-error.log (a run) or a temporary file; return its path."""
    import tempfile
    import traceback
    text = "".join(traceback.format_exception(exc))
    d = getattr(args, "_log_dir", None)
    try:
        if d is not None and Path(d).is_dir():
            p = Path(d) / "fesnow-error.log"
            p.write_text(text)
            return p
    except OSError:
        pass
    fd, name = tempfile.mkstemp(prefix="fesnow-error-", suffix=".log")
    with open(fd, "w") as f:
        f.write(text)
    return Path(name)


def _one_line(e) -> str:
    return " ".join(str(e).split()) or type(e).__name__


def main(argv=None) -> int:
    """Run one command. Every error ends as one line on stderr and an exit status: 2 bad input (case,
    arguments, checkpoint), 3 a failed run (numerical stop, or an internal error: its traceback goes to
    a log file named in the line), 4 a quasi-static stage that did not converge, 130 interrupted."""
    args = build_parser().parse_args(argv)
    threads = getattr(args, "bench_threads", None) or args.threads
    from fesnow.errors import CaseError
    from fesnow.explicit.solver import SolverError, StageNotConverged
    from fesnow.io.checkpoint import CheckpointError
    from fesnow.materials.base import MaterialError
    try:
        _threads(threads)
        return args.func(args)
    except (CaseError, MaterialError) as e:
        print(f"fesnow: invalid input: {_one_line(e)}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except CheckpointError as e:
        print(f"fesnow: unusable checkpoint: {_one_line(e)}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except BadInput as e:
        print(f"fesnow {args.command}: {_one_line(e)}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except SolverError as e:
        print(f"fesnow: run stopped: {_one_line(e)}", file=sys.stderr)
        return EXIT_RUN_FAILED
    except StageNotConverged as e:
        print(f"fesnow: not converged: {_one_line(e)}", file=sys.stderr)
        return EXIT_NOT_CONVERGED
    except (FileNotFoundError, IsADirectoryError, NotADirectoryError, PermissionError) as e:
        print(f"fesnow: {_one_line(e)}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        print("fesnow: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except (MemoryError, RecursionError) as e:
        log = _log_traceback(args, e)
        print(f"fesnow: input too large for this machine ({type(e).__name__}); details in {log}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except Exception as e:  # noqa: BLE001 - the catch-all: a line and a log, never a bare traceback
        log = _log_traceback(args, e)
        print(f"fesnow: internal error: {type(e).__name__}: {_one_line(e)[:300]}; traceback in {log}",
              file=sys.stderr)
        return EXIT_RUN_FAILED


if __name__ == "__main__":
    sys.exit(main())
