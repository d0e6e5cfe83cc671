"""``block.csv`` of a tread-block drag run (``cases/tread_block_on_snow.toml``, docs/effects.md,
"Sub-model: tread block on snow"): block force against displacement and slip speed, sinkage and
contact area, per stage, from the stage's history (src/fesnow/io/history.py) alone.

Columns (SI), per history row:

* ``time_s``            run time t
* ``displacement_m``    u_x(t) - u_x(t_stage start) of the backing's reference node (``RB_<b>_U_x``)
* ``slip_speed_mps``    v_x of the backing (``RB_<b>_V_x``)
* ``Fx_N``              horizontal force of the snow on the block: the x resultant of the contact pair
                        on the block, F_x = (C_<p>_Fn_x + C_<p>_Ft_x) - (C_<p>_pass2_Fn_x + C_<p>_pass2_Ft_x)
                        (pass 1: block nodes on snow faces; pass 2, two_pass: snow nodes on block faces,
                        force on the snow, so minus); the drag in +x makes it negative
* ``Fz_N``              vertical force of the snow on the block, the same resultant in z (> 0 pushing up)
* ``mu_apparent``       -Fx/Fz · sign(v_x): the drag resistance over the normal force (0 where Fz <= 0)
* ``drive_Fx_N``        the backing's x-drive reaction ``RB_<b>_RF_x`` (the force that drags the block;
                        equals -Fx_N in steady drag up to the block's inertia)
* ``sinkage_m``         depth of the block's bottom below the initial snow surface,
                        z_s0 - (z_bottom0 + mean u_z of the bottom nodes) (``U_<bottom>_z``)
* ``contact_area_m2``   active contact nodes of pass 1 x the bottom face's area per node, n_act A_b/N_b
                        (an estimate: exact for a flat full contact of the bottom face)
"""
from __future__ import annotations

import csv
import io
import json
from pathlib import Path

import numpy as np

from fesnow.io.atomic import atomic_write_text
from fesnow.io.history import read_history

COLUMNS = ("time_s", "displacement_m", "slip_speed_mps", "Fx_N", "Fz_N", "mu_apparent", "drive_Fx_N",
           "sinkage_m", "contact_area_m2")


def _resultant(h: dict, pair: str, ax: str, sign: float = 1.0) -> np.ndarray:
    """x/y/z force of the pair on its pass-1 slave (the block): pass 1 minus pass 2 (if two_pass);
    ``sign`` -1 when the snow is the slave (material points), so that it is the force on the block."""
    f = h[f"C_{pair}_Fn_{ax}"] + h[f"C_{pair}_Ft_{ax}"]
    if f"C_{pair}_pass2_Fn_{ax}" in h:
        f = f - (h[f"C_{pair}_pass2_Fn_{ax}"] + h[f"C_{pair}_pass2_Ft_{ax}"])
    return sign * f


def block_table(h: dict, body: str, pair: str, bottom: str, z_bottom0: float, z_surface0: float,
                area_per_node: float, sign: float = 1.0) -> dict[str, np.ndarray]:
    """The block.csv columns of one stage's history ``h`` (module docstring)."""
    need = [f"RB_{body}_U_x", f"RB_{body}_V_x", f"RB_{body}_RF_x", f"C_{pair}_Fn_x", f"C_{pair}_active",
            f"U_{bottom}_z"]
    miss = [k for k in need if k not in h]
    if miss:
        raise KeyError(f"history has no column {miss[0]!r} (body {body!r}, pair {pair!r}, bottom set {bottom!r}; "
                       f"the stage's output needs displacement_sets = [{bottom!r}])")
    fx, fz = _resultant(h, pair, "x", sign), _resultant(h, pair, "z", sign)
    v = h[f"RB_{body}_V_x"]
    with np.errstate(divide="ignore", invalid="ignore"):
        mu = np.where(fz > 0, -fx * np.sign(v) / np.where(fz > 0, fz, 1.0), 0.0)
    ux = h[f"RB_{body}_U_x"]
    return {"time_s": h["time"], "displacement_m": ux - ux[0], "slip_speed_mps": v, "Fx_N": fx, "Fz_N": fz,
            "mu_apparent": mu, "drive_Fx_N": h[f"RB_{body}_RF_x"],
            "sinkage_m": z_surface0 - (z_bottom0 + h[f"U_{bottom}_z"]),
            "contact_area_m2": h[f"C_{pair}_active"] * area_per_node}


_GEOMETRY: dict = {}  # (mesh, bottom, surface) -> geometry: sweep points share a mesh


def _geometry(run_dir: Path, bottom: str, surface: str, pair: str) -> tuple[float, float, float, float]:
    """Initial mean z of the bottom set, top z of the snow surface set, bottom face area per node and the
    sign of the pair's force on the block, from the run's case: case.toml (fesnow run) or case.json (a
    sweep point). With material-point snow (docs/mpm.md) the snow is the pair's slave (sign -1) and its
    surface the top of its seed mesh."""
    from fesnow.build import load_case, validate_case
    from fesnow.build.mesh import build_mesh
    if (run_dir / "case.toml").is_file():
        case = load_case(run_dir / "case.toml")
    else:
        case = validate_case(json.loads((run_dir / "case.json").read_text()), None)
    key = (json.dumps(case.data["mesh"], sort_keys=True, default=str), bottom, surface, pair)
    if key in _GEOMETRY:
        return _GEOMETRY[key]
    mesh = build_mesh(case)
    mpm = {p["name"]: p for p in case.data["part"] if p.get("formulation") == "MPM"}
    pairs = {c["name"]: c for c in case.data.get("contact", [])}
    sign = -1.0 if pair in pairs and pairs[pair]["slave"] in mpm else 1.0
    if surface not in mesh.node_sets and mpm:
        seeds = np.concatenate([mesh.conn[mesh.element_sets[p["elements"]]].reshape(-1) for p in mpm.values()])
        z_top = float(mesh.X[seeds, 2].max())
    elif surface in mesh.node_sets:
        z_top = float(mesh.X[mesh.node_sets[surface], 2].max())
    else:
        raise KeyError(f"node set {surface!r} not in the run's mesh")
    if bottom not in mesh.node_sets:
        raise KeyError(f"node set {bottom!r} not in the run's mesh")
    zb = mesh.X[mesh.node_sets[bottom]]
    lo, hi = zb[:, :2].min(axis=0), zb[:, :2].max(axis=0)
    area = float(np.prod(hi - lo))  # the bottom of a box block: its x-y extent
    _GEOMETRY[key] = (float(zb[:, 2].mean()), z_top, area / len(zb), sign)
    return _GEOMETRY[key]


def write_block_csv(run_dir: str | Path, body: str = "backing", pair: str = "block_snow",
                    bottom: str = "block_zmin", surface: str = "snow_top",
                    stages: list[str] | None = None, name: str = "block.csv") -> list[Path]:
    """Write ``stages/<stage>/<name>`` (atomically) for each stage whose history holds the drive's
    x velocity (default: the stages where the backing moved in x); returns the paths."""
    run_dir = Path(run_dir)
    zb0, zs0, a_node, sign = _geometry(run_dir, bottom, surface, pair)
    out = []
    for h5 in sorted((run_dir / "stages").glob("*/history.h5")):
        h = read_history(h5)
        if stages is not None and h5.parent.name not in stages:
            continue
        if stages is None and not (f"RB_{body}_V_x" in h and np.abs(h[f"RB_{body}_V_x"]).max() > 0):
            continue
        t = block_table(h, body, pair, bottom, zb0, zs0, a_node, sign)
        buf = io.StringIO()
        w = csv.writer(buf, lineterminator="\n")
        w.writerow(COLUMNS)
        for i in range(len(t["time_s"])):
            w.writerow([repr(float(t[c][i])) for c in COLUMNS])
        p = h5.parent / name
        atomic_write_text(p, buf.getvalue())
        out.append(p)
    return out
