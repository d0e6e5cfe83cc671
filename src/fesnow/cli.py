"""fesnow command line: check, run, material, bench, sweep, report (see ``fesnow --help``)."""
from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path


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
    from fesnow.case.load import load_case
    from fesnow.explicit.estimate import estimate
    case = load_case(args.case)
    print(estimate(case, measure=not args.no_timing))
    return 0


def cmd_run(args) -> int:
    from fesnow.case.load import load_case
    from fesnow.explicit.stages import RunInterrupted, StageRunner
    if args.resume:
        out = Path(args.resume)
        case_path = args.case or (out / "case.toml")
    else:
        if not args.case:
            print("fesnow run: give CASE (or --resume DIR)", file=sys.stderr)
            return 2
        out = Path(args.out or Path("runs") / Path(args.case).stem)
        case_path = args.case
    case = load_case(case_path)
    out.mkdir(parents=True, exist_ok=True)
    if not args.resume:
        from fesnow.io.atomic import atomic_write_text
        atomic_write_text(out / "case.toml", Path(case_path).read_text())
    runner = StageRunner(case, out, progress=not args.quiet)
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


def cmd_material(args) -> int:
    from fesnow.materials.registry import LAWS
    if args.list or not args.law:
        for name, law in LAWS.items():
            print(f"{name:20s} {law.description}  presets: {', '.join(sorted(law.presets)) or '-'}")
        return 0
    params = {"preset": args.preset} if args.preset else {}
    for kv in args.set or []:
        k, _, v = kv.partition("=")
        params[k] = float(v)
    if args.law == "drucker_prager_cap":
        from fesnow.materials.cap_paths import run_cap_path
        unload = [float(x) for x in args.unload_at.split(",")] if args.unload_at else []
        run_cap_path(params, args.path, args.max, args.steps, confining_pa=args.confining_pa,
                     unload_at=unload, csv_path=args.csv)
    else:
        from fesnow.materials.point_driver import run_hyperelastic_path
        run_hyperelastic_path(args.law, params, args.path, args.max, args.steps, csv_path=args.csv)
    if args.csv:
        print(f"wrote {args.csv}")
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
                                   "'fesnow run --resume DIR' continues it.")
    r.add_argument("case", nargs="?")
    r.add_argument("--out", help="run directory (default runs/<case name>)")
    r.add_argument("--resume", metavar="DIR", help="continue the interrupted run in DIR")
    r.add_argument("--quiet", action="store_true", help="no progress bar")
    r.add_argument("--no-plots", action="store_true", help="do not draw the history plots")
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
    b.add_argument("what", choices=("hex8", "snow", "contact", "shell"))
    b.add_argument("--elements", type=int, default=100_000)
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
    rp.set_defaults(func=cmd_report)
    return p


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    threads = getattr(args, "bench_threads", None) or args.threads
    _threads(threads)
    from fesnow.case.errors import CaseError
    from fesnow.explicit.solver import SolverError
    from fesnow.materials.base import MaterialError
    try:
        return args.func(args)
    except (CaseError, MaterialError) as e:
        print(f"fesnow: invalid input: {e}", file=sys.stderr)
        return 2
    except SolverError as e:
        print(f"fesnow: run stopped: {e}", file=sys.stderr)
        return 3
    except FileNotFoundError as e:
        print(f"fesnow: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
