"""Per-step record of the deepest contact penetration (docs/tire_on_snow.md, "Penetration").

Runs the last stage of CASE as a branch of a finished run SRC_RUN (its earlier stages' folders are
linked, ``StageRunner.adopt_stages``; the stage starts from the previous stage's end_state.h5) with a monitor that, after every step,
records each contact pair's deepest slave node where it is deeper than ``--min-mm``: the step, node,
penetration, episode penalty stiffness k, normal force, nodal mass, velocity and position. Writes
OUT/probe.json (a list of records) and prints, per pair, the deepest records and the nodes most often
deepest; a static penetration sits at fn/k, a single-step event does not.

    python postproc/penetration_probe.py CASE.toml OUT SRC_RUN [--damping 0.2] [--min-mm 0.2] [--sudden 1]
"""
from __future__ import annotations

import argparse
import collections
import json
from pathlib import Path

import numpy as np

from fesnow.build import validate_case
from fesnow.case.load import read_raw_case
from fesnow.explicit.protocol import Monitor
from fesnow.run.stages import StageRunner


class Probe(Monitor):
    def __init__(self, pairs, min_m: float):
        self.pairs, self.min_m, self.step, self.rows = pairs, min_m, 0, []

    def after_step(self, solver) -> None:
        self.step += 1
        for p in self.pairs:
            if p.gap.size == 0:
                continue
            j = int(np.argmin(p.gap))
            if p.gap[j] < -self.min_m:
                n = int(p.slaves[j])
                self.rows.append({"step": self.step, "pair": p.name, "node": n, "pen_mm": -1e3 * float(p.gap[j]),
                                  "k": float(p.kfz[j]), "fn": float(p.fn[j]), "m": float(solver.mass[n]),
                                  "v": solver.state.v[n].tolist(),
                                  "x": (solver.model.X[n] + solver.state.u[n]).tolist()})


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("case")
    ap.add_argument("out")
    ap.add_argument("src_run", help="a finished run of the same case's earlier stages")
    ap.add_argument("--damping", type=float, default=0.0, help="normal contact damping on every pair naming snow")
    ap.add_argument("--min-mm", type=float, default=0.2, help="record penetrations deeper than this (mm)")
    ap.add_argument("--sudden", type=float, default=None,
                    help="sudden_penetration on every pair (1: resist every penetration, docs/contact.md)")
    a = ap.parse_args()
    out, src = Path(a.out), Path(a.src_run)
    raw = read_raw_case(Path(a.case))
    raw.pop("_extends", None)
    for c in raw.get("contact", []):
        if a.damping > 0 and "snow" in c["name"]:
            c["damping"] = a.damping
        if a.sudden is not None:
            c["sudden_penetration"] = a.sudden
    case = validate_case(raw, Path(a.case))
    i = len(case.stages) - 1
    runner = StageRunner(case, out, progress=False)
    init = runner.adopt_stages(src, json.loads((src / "run.json").read_text())["stages"], i)
    probe = Probe(runner.interactions.pairs, 1e-3 * a.min_mm)
    runner.solver.attach(monitors=[probe])
    runner.run(start_stage=i, initial_state=init)
    (out / "probe.json").write_text(json.dumps(probe.rows))
    by = collections.defaultdict(list)
    for r in probe.rows:
        by[r["pair"]].append(r)
    for name, rs in by.items():
        rs.sort(key=lambda r: -r["pen_mm"])
        print(f"{name}: {len(rs)} steps deeper than {a.min_mm} mm")
        for r in rs[:8]:
            print(f"  step {r['step']} node {r['node']} pen {r['pen_mm']:.3f} mm, fn/k {1e3 * r['fn'] / max(r['k'], 1e-30):.3f}"
                  f" mm, fn {r['fn']:.3g} N, m {1e3 * r['m']:.2f} g, v {np.round(r['v'], 2)}, x {np.round(r['x'], 4)}")
        print("  most often deepest:", collections.Counter(r["node"] for r in rs).most_common(6))


if __name__ == "__main__":
    main()
