"""fesnow commands for studies beside the solver runs: ``effects`` (the registry), ``block`` (the
sub-models' force tables, docs/effects.md), ``gap`` and ``gap-bench`` (the sim-to-real diagnosis,
docs/gap.md). Registered on the main parser by :func:`add_study_commands` (cli.py)."""
from __future__ import annotations

import json
import sys
from pathlib import Path

from fesnow.errors import EXIT_BAD_INPUT, BadInput


def add_study_commands(sub) -> None:
    ef = sub.add_parser("effects", help="the physical effects a case can switch on ([effects.<name>])",
                        description="List the registered effects (docs/effects.md): name, strength (meaning, "
                                    "unit, default, range), further parameters, where they apply, the case keys "
                                    "they set and the channels they are expected to move.")
    ef.add_argument("action", choices=["list", "signatures"],
                    help="list: the registry; signatures: run CASE (a tread-block drag) with every applicable "
                         "effect at two strengths and write DIR/signatures.csv, .json and .png")
    ef.add_argument("case", nargs="?", help="signatures: the tread-block case (e.g. cases/tread_block_on_snow.toml)")
    ef.add_argument("--json", action="store_true", help="list: the registry as JSON")
    ef.add_argument("--out", help="signatures: output folder (runs cached in DIR/runs)")
    ef.add_argument("--effects", default="all", help="signatures: all, or a comma-separated list of effects")
    ef.add_argument("--factors", default="0.5,1",
                    help="signatures: the two strengths as factors of each effect's reference strength "
                         "(the registry default, capped at its range; default 0.5,1)")
    ef.add_argument("--budget", type=int, default=40, help="signatures: most solver runs (default 40)")
    ef.add_argument("--workers", type=int, default=1, help="signatures: sweep workers (default 1)")
    ef.set_defaults(func=cmd_effects)

    bk = sub.add_parser("block", help="block.csv of a tread-block drag run (cases/tread_block_on_snow.toml)",
                        description="Write stages/<stage>/block.csv (force against displacement and slip speed, "
                                    "sinkage, contact area; docs/effects.md, 'Sub-model: tread block on snow') "
                                    "for each stage of RUN_DIR in which the backing moves in x.")
    bk.add_argument("run_dir", help="a finished run directory (fesnow run --out DIR)")
    bk.add_argument("--body", default="backing", help="the backing's rigid body or coupling (default backing)")
    bk.add_argument("--pair", default="block_snow", help="the block-snow contact pair (default block_snow)")
    bk.add_argument("--bottom", default="block_zmin", help="node set of the block's bottom (default block_zmin)")
    bk.add_argument("--surface", default="snow_top", help="node set of the snow surface (default snow_top)")
    bk.add_argument("--name", default="block.csv",
                    help="file name in each stage directory (default block.csv; e.g. stud.csv with --pair pin_snow "
                         "for cases/stud_in_snow.toml)")
    bk.set_defaults(func=cmd_block)

    gp = sub.add_parser("gap", help="sim-to-real gap diagnosis: where, which effect, how far (docs/gap.md)",
                        description="fesnow gap --measured FILE.csv --model CASE.toml --out DIR: diagnose the gap "
                                    "between measurements and the model (gap.json, report.html). "
                                    "fesnow gap export RUN_DIR... --out FILE.csv: write fesnow runs in the "
                                    "measured-data format (docs/gap.md).")
    gp.add_argument("action", nargs="*", help="'export RUN_DIR...' to export runs; empty to diagnose")
    gp.add_argument("--measured", help="measured-data CSV (docs/gap.md)")
    gp.add_argument("--model", help="the model case, with a [gap] table")
    gp.add_argument("--out", required=True, help="diagnosis: output folder; export: the CSV file")
    gp.add_argument("--effects", default="all", help="registry effects to test: all, or a comma-separated list")
    gp.add_argument("--budget", type=int, default=50, help="most solver runs (default 50)")
    gp.add_argument("--cache", default=None, help="signature cache folder (default $FESNOW_GAP_CACHE or "
                                                  "~/.cache/fesnow/gap)")
    gp.add_argument("--noise-frac", type=float, default=0.0, help="export: Gaussian noise, fraction of the "
                                                                  "channel's mean magnitude (also its sigma)")
    gp.add_argument("--seed", type=int, default=0, help="export: noise seed; diagnosis: interval draws")
    gp.add_argument("--workers", type=int, default=1, help="diagnosis: model runs side by side, one process "
                                                           "each (default 1)")
    gp.add_argument("--quiet", action="store_true", help="no progress bar")
    gp.set_defaults(func=cmd_gap)

    gb = sub.add_parser("gap-bench", help="blind benchmark of fesnow gap on generated data (docs/gap.md)",
                        description="Generate measured data with hidden effects, decoys, noise and open-set "
                                    "causes (fesnow.gap_bench), diagnose each case blind with fesnow gap, score.")
    gb.add_argument("--tier", choices=["dev", "validation", "ci", "tire"], default="dev",
                    help="dev/validation/ci: the tread-block model; tire: the tire model (cases/gap_tire.toml)")
    gb.add_argument("--cases", type=int, default=30)
    gb.add_argument("--seed", type=int, default=0)
    gb.add_argument("--out", required=True)
    gb.add_argument("--model", default=None, help="model case (default cases/gap_tread_block.toml; tier tire: "
                                                  "cases/gap_tire.toml)")
    gb.add_argument("--workers", type=int, default=1, help="solver runs side by side, one process each")
    gb.add_argument("--cache", default=None, help="signature cache folder")
    gb.add_argument("--quiet", action="store_true")
    gb.set_defaults(func=cmd_gap_bench)


def cmd_gap(args) -> int:
    from fesnow.gap.data import GapDataError
    try:
        if args.action[:1] == ["export"]:
            from fesnow.gap.export import export_runs
            runs = args.action[1:]
            if not runs:
                raise BadInput("gap export: name at least one RUN_DIR")
            n = export_runs(runs, args.out, noise_frac=args.noise_frac, seed=args.seed)
            print(json.dumps({"rows": n, "out": str(args.out)}))
            return 0
        if args.action:
            raise BadInput(f"gap: unknown action {args.action[0]!r} (only 'export', or none to diagnose)")
        if not args.measured or not args.model:
            raise BadInput("gap: --measured FILE.csv and --model CASE.toml are required")
        from fesnow.gap.diagnose import diagnose
        eff = "all" if args.effects == "all" else [e.strip() for e in args.effects.split(",") if e.strip()]
        res = diagnose(args.measured, args.model, args.out, effects=eff, budget=args.budget, cache_root=args.cache,
                       progress=not args.quiet, seed=args.seed, workers=args.workers)
    except GapDataError as e:
        print(f"fesnow gap: {e}", file=sys.stderr)
        return EXIT_BAD_INPUT
    print(f"gap: {Path(args.out) / 'gap.json'}, {Path(args.out) / 'report.html'}")
    print(json.dumps({"verdict": res["verdict"], "runs_used": res["runs_used"]}))
    return 0


def cmd_gap_bench(args) -> int:
    from fesnow.gap_bench.bench import run_bench
    scores = run_bench(args.tier, args.cases, args.seed, args.out, model=args.model, cache_root=args.cache,
                       progress=not args.quiet, workers=args.workers)
    print(json.dumps(scores["summary"]))
    return 0


def cmd_block(args) -> int:
    from fesnow.postproc_block import write_block_csv
    if not (Path(args.run_dir) / "case.toml").is_file():
        print(f"fesnow block: {args.run_dir} is not a run directory (no case.toml)", file=sys.stderr)
        return 2
    try:
        if Path(args.name).name != args.name or not args.name.endswith(".csv"):
            raise BadInput(f"--name {args.name!r}: a file name ending in .csv, without a folder")
        paths = write_block_csv(args.run_dir, body=args.body, pair=args.pair, bottom=args.bottom,
                                surface=args.surface, name=args.name)
    except KeyError as e:
        print(f"fesnow block: {e.args[0]}", file=sys.stderr)
        return 2
    for q in paths:
        print(f"block: {q}")
    if not paths:
        print(f"fesnow block: no stage of {args.run_dir} drags the body {args.body!r}", file=sys.stderr)
        return 2
    return 0


def cmd_effects(args) -> int:
    if args.action == "signatures":
        return _effect_signatures(args)
    from fesnow.effects import effect_rows
    rows = effect_rows()
    if args.json:
        print(json.dumps(rows, indent=1))
        return 0
    for r in rows:
        st = r["strength"]
        print(f"{r['name']}: {r['summary']}")
        print(f"  strength {st['name']} [{st['unit']}] default {st['default']:g}, range [{st['lo']:g}, {st['hi']:g}]: "
              f"{st['meaning']}")
        for q in r["params"]:
            print(f"  {q['name']} [{q['unit']}] default {q['default']:g}, range [{q['lo']:g}, {q['hi']:g}]: "
                  f"{q['meaning']}")
        print(f"  applies to: {r['applies_to']}")
        print(f"  sets: {', '.join(r['sets'])}")
        print(f"  moves: {', '.join(r['channels'])}")
        print(f"  source: {r['source']}")
    return 0


def _effect_signatures(args) -> int:
    from fesnow.gap.signatures import signature_study
    if not args.case or not args.out:
        raise BadInput("fesnow effects signatures CASE --out DIR: both CASE and --out are needed")
    try:
        factors = [float(f) for f in args.factors.split(",")]
    except ValueError:
        raise BadInput(f"--factors {args.factors!r}: expected two numbers, e.g. 0.5,1") from None
    eff = "all" if args.effects == "all" else [e.strip() for e in args.effects.split(",") if e.strip()]
    res = signature_study(args.case, args.out, effects=eff, factors=factors, budget=args.budget,
                          workers=args.workers)
    for r in res["rows"]:
        if r["moves"] and r["factor"] == res["factors"][1]:
            print(f"{r['effect']:>22} {r['strength']:<9g} {r['channel']:>16}/{r['region']:<6} "
                  f"delta {r['delta']:+.4g} ({100 * r['delta_rel']:+.1f} %), z {r['z']:+.1f}")
    for p in res["alike"]:
        print(f"alike on {p['group']}: {p['a']} ~ {p['b']} (cos {p['cosine']:.3f})")
    for f in res["failed"]:
        print(f"failed: {f['effect']} {f['strength']:g}: {f['error'][:160]}")
    for n, why in res["effects_not_applicable"].items():
        print(f"not applicable: {n}: {why[:120]}")
    print(json.dumps({"runs_used": res["runs_used"], "out": str(args.out)}))
    return 0
