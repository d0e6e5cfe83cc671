"""How much snow a groove of the block holds: per field frame of a run of cases/grooved_block_mpm.toml,
the volume of the material points inside the groove (x within the groove as the block moved, |y| within
the block, above the block's bottom) over the groove's volume, and the height the snow reaches in it.
A particle's volume is its ``volume`` field (V0 J).

    python postproc/groove_fill.py RUN_DIR [--x0 MM] [--width MM] [--depth MM] [--half-width MM]

Defaults: the groove of meshes/grooved_block.inp as included by the case (x from -13.32 mm, 4.44 mm
wide and deep, block half-width 5.55 mm). Prints one row per frame and writes RUN_DIR/groove_fill.csv."""
from __future__ import annotations

import argparse
import csv
import json
from pathlib import Path

import numpy as np

from fesnow.io.fields import read_frame, read_mesh_file


def groove_fill(run: Path, x0: float, width: float, depth: float, half_width: float) -> list[dict]:
    rows = []
    for name in [s["name"] for s in json.loads((run / "run.json").read_text())["stages"]]:
        st = run / "stages" / name
        mesh = st / "fields_fields" / "mesh.h5"
        if not mesh.is_file():
            continue
        pts, blocks = read_mesh_file(mesh)
        cells = {name: conn for _, conn, name in blocks}
        snow, block = cells["snow"][:, 0], np.unique(cells["block"])
        off = {name: sum(len(c) for _, c, n in blocks[:i]) for i, (_, _, name) in enumerate(blocks)}
        for fr in sorted((st / "fields_fields").glob("frame_*.h5")):
            t, pdat, cd = read_frame(fr)[:3]
            x = pts + pdat["displacement"]
            ux = float(np.median(pdat["displacement"][block, 0]))
            zb = x[block, 2]
            bottom = float(np.median(zb[zb < zb.min() + 0.25 * depth]))
            xs = x[snow]
            inside = ((xs[:, 0] > x0 + ux) & (xs[:, 0] < x0 + ux + width) & (np.abs(xs[:, 1]) < half_width)
                      & (xs[:, 2] > bottom))
            vol = float(cd["volume"][off["snow"]:off["snow"] + len(snow)][inside].sum())
            rows.append({"stage": st.name, "time_s": float(t), "fill": vol / (width * depth * 2 * half_width),
                         "snow_height_mm": float((xs[inside, 2].max() - bottom) * 1e3) if inside.any() else 0.0})
    return rows


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("run_dir", type=Path)
    ap.add_argument("--x0", type=float, default=-13.32, help="groove start x (mm)")
    ap.add_argument("--width", type=float, default=4.44, help="groove width (mm)")
    ap.add_argument("--depth", type=float, default=4.44, help="groove depth (mm)")
    ap.add_argument("--half-width", type=float, default=5.55, help="block half-width in y (mm)")
    a = ap.parse_args(argv)
    rows = groove_fill(a.run_dir, a.x0 * 1e-3, a.width * 1e-3, a.depth * 1e-3, a.half_width * 1e-3)
    with open(a.run_dir / "groove_fill.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    for r in rows:
        print(f"{r['stage']:>6} t {r['time_s']:.4f} s  fill {r['fill']:.2f}  snow {r['snow_height_mm']:.2f} mm up the groove")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
