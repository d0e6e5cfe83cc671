"""Every ``fesnow bench`` kind in one sitting, at 1 and 2 threads, as one markdown table with the ratios
issue 17 names and the machine's state (load average at the start and the end).

    python benchmarks/bench_all.py [--elements 100000] [--steps 20] [--repeats 5] [--out benchmarks/results.md]

Kinds: hex8 (C3D8R, Neo-Hookean), fbar (``hex8 --formulation C3D8``), snow (the cap law in compaction),
shell (S4R, three rebar layers), contact (block sliding on R3D4 road facets), and any further kind
``fesnow bench --help`` lists (e.g. mpm). Each run is its own process with ``NUMBA_NUM_THREADS`` set to
its thread count (numba fixes the pool when it starts). F-bar, snow and shell, 5-15x the hex8's cost per
element, run on ``--elements / 4`` (cost per element is flat in the size at these sizes, issue 17).
The table goes to stdout and to ``--out``.
"""
from __future__ import annotations

import argparse
import datetime
import json
import os
import re
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
#: kind -> (fesnow bench arguments, elements divisor)
KINDS = {"hex8": (["hex8", "--formulation", "C3D8R"], 1), "fbar": (["hex8", "--formulation", "C3D8"], 4),
         "snow": (["snow"], 4), "shell": (["shell"], 4), "contact": (["contact"], 1), "mpm": (["mpm"], 4)}


def listed_kinds() -> list[str]:
    """The kinds ``fesnow bench --help`` offers (its positional choices)."""
    out = subprocess.run([sys.executable, "-m", "fesnow", "bench", "--help"], capture_output=True, text=True,
                         check=True).stdout
    m = re.search(r"positional arguments:\s*\{([\w,]+)\}", out)
    if not m:
        raise RuntimeError(f"fesnow bench --help lists no kinds:\n{out}")
    return m.group(1).split(",")


def run_one(kind: str, threads: int, elements: int, steps: int, repeats: int) -> dict:
    args, div = KINDS.get(kind, ([kind], 1))
    cmd = [sys.executable, "-m", "fesnow", "bench", *args, "--threads", str(threads), "--steps", str(steps),
           "--repeats", str(repeats)]
    if kind != "contact":
        cmd += ["--elements", str(max(1000, elements // div))]
    env = dict(os.environ, NUMBA_NUM_THREADS=str(threads))
    t0 = time.perf_counter()
    p = subprocess.run(cmd, capture_output=True, text=True, env=env)
    if p.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)} failed ({p.returncode}):\n{p.stderr[-2000:]}")
    r = json.loads(p.stdout.strip().splitlines()[-1])
    r["kind"], r["wall_s"] = kind, time.perf_counter() - t0
    return r


def _f(x, fmt="{:.0f}") -> str:
    return "–" if x is None else fmt.format(x)


def table(rows: list[dict], load0, load1, started: str, wall: float) -> str:
    by = {(r["kind"], r["threads"]): r for r in rows}
    ns = {k: r.get("ns_per_element_cycle") for k, r in by.items()}
    state = "not idle" if load0[0] > 0.5 else "idle"
    lines = [f"# fesnow bench, all kinds ({started}, {wall:.0f} s)", "",
             f"Machine: {os.cpu_count()} cores, load average {load0[0]:.2f} {load0[1]:.2f} {load0[2]:.2f} at "
             f"the start ({state}: 1-min load {'>' if load0[0] > 0.5 else '<='} 0.5), {load1[0]:.2f} "
             f"{load1[1]:.2f} {load1[2]:.2f} at the end. Command: "
             f"`{' '.join(['python benchmarks/bench_all.py', *sys.argv[1:]])}`.", "",
             "| kind | law | elements | threads | ns per element-cycle | steps/s | bytes/element | peak RSS MiB "
             "| 2-thread speed-up | other |", "|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        k, t = r["kind"], r["threads"]
        sp = ns.get((k, 1)) / ns[(k, t)] if t > 1 and ns.get((k, 1)) and ns.get((k, t)) else None
        if k == "contact":
            sp = by[(k, 1)]["ns_per_contact_node_step"] / r["ns_per_contact_node_step"] if t > 1 else None
            other = (f"{r['ns_per_contact_node_step']:.0f} ns per contact node-step, contact / touching hex "
                     f"{r['contact_to_touching_hex']:.2f}, {r['slave_nodes']} slave nodes, "
                     f"{r['broad_phase_builds']} rebuilds in {r['steps']} steps")
            steps_s = 1e9 / r["ns_per_step"]
        else:
            other = ", ".join(f"{x} {r[x]:.2f}" if isinstance(r[x], float) else f"{x} {r[x]}"
                              for x in ("plastic_fraction", "rebar_layers", "grid_nodes", "ratio_to_cap_hex")
                              if x in r)
            steps_s = r.get("steps_per_s")
        lines.append(f"| {k} | {r.get('law', r.get('master', ''))} | {r.get('elements')} | {t} | "
                     f"{_f(r.get('ns_per_element_cycle'))} | {_f(steps_s, '{:.1f}')} | "
                     f"{_f(r.get('bytes_per_element'))} | {_f(r.get('peak_rss_mib'), '{:.0f}')} | "
                     f"{_f(sp, '{:.2f}')} | {other} |")
    hex1 = ns.get(("hex8", 1))
    ratios = [("snow cap hex / Neo-Hookean hex (aim <= 2)", "snow"), ("shell / hex8 (aim <= 1.5)", "shell"),
              ("F-bar / hex8 (F-bar aim <= 1000 ns)", "fbar")]
    if ("mpm", 1) in by:  # a particle-step against the cap hexahedron of the same run (issue 16: aim <= 2)
        lines_mpm = [("MPM particle-step / cap hex element-cycle, same process (aim <= 2)",
                      by[("mpm", 1)].get("ratio_to_cap_hex"))]
    else:
        lines_mpm = []
    lines += ["", "| ratio (1 thread) | value |", "|---|---|"]
    for label, k in ratios:
        v = ns.get((k, 1)) / hex1 if hex1 and ns.get((k, 1)) else None
        lines.append(f"| {label} | {_f(v, '{:.2f}')} |")
    for label, v in lines_mpm:
        lines.append(f"| {label} | {_f(v, '{:.2f}')} |")
    if hex1:
        lines.append(f"| hex8 ns per element-cycle, 1 thread (aim <= 150) | {hex1:.0f} |")
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--elements", type=int, default=100_000, help="hex8 elements (F-bar, snow, shell: a quarter)")
    ap.add_argument("--steps", type=int, default=20, help="steps per repeat (fesnow bench's default)")
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--threads", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--kinds", nargs="+", help="only these kinds (default: all that fesnow bench lists)")
    ap.add_argument("--out", default=str(ROOT / "benchmarks" / "results.md"))
    a = ap.parse_args(argv)
    started = datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
    load0, t0 = os.getloadavg(), time.perf_counter()
    listed = listed_kinds()
    kinds = [k for k in KINDS if KINDS[k][0][0] in listed] + [k for k in listed if k not in KINDS and k != "hex8"]
    if a.kinds:
        unknown = sorted(set(a.kinds) - set(kinds))
        if unknown:
            raise SystemExit(f"--kinds {' '.join(unknown)}: not offered (fesnow bench lists {', '.join(listed)})")
        kinds = [k for k in kinds if k in a.kinds]
    rows = []
    for k in kinds:
        for t in a.threads:
            print(f"bench {k}, {t} thread(s) ...", file=sys.stderr, flush=True)
            rows.append(run_one(k, t, a.elements, a.steps, a.repeats))
    text = table(rows, load0, os.getloadavg(), started, time.perf_counter() - t0)
    print(text)
    Path(a.out).write_text(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
