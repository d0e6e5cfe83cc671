"""Does a rolling stage fit its snow bed? The check ``fesnow check`` and ``fesnow run`` make before any
work starts (docs/tire_on_snow.md)."""
from __future__ import annotations

import numpy as np

from fesnow.errors import CaseError

#: the reach of the snow a braking tire pushes ahead of its contact (m): a steady braking point at s = -0.2
#: on the coarse tire felt the bed's far end once the contact's leading edge was 0.12 m from it (H/Fz
#: from -0.244 to -0.20 and Fz 2 % down in 20 ms; docs/tire_on_snow.md, "Steady slip"), driving points
#: did not; braking steady-slip stages keep this much more bed ahead
BOW_WAVE_M = 0.15


def stage_travel(stage: dict) -> float:
    """Distance the axle travels in a stage (m): sweep T (V0 + V1)/2, steady slip V (T - ramp/2),
    free rolling V T, others 0."""
    ws = stage.get("wheel")
    if not ws:
        return 0.0
    T = stage["duration_s"]
    if ws["mode"] == "sweep":
        return 0.5 * T * (ws["speed_mps"][0] + ws["speed_mps"][1])
    if ws["mode"] == "steady_slip":
        return ws["speed_mps"] * max(T - 0.5 * ws["ramp_s"], 0.0)
    if ws["mode"] == "free_rolling":
        return ws["speed_mps"] * T
    return 0.0


def check_bed_length(case, model) -> list[str]:
    """For each sweep or steady-slip stage on snow: start position (the wheel reference plus the travel of
    the stages it restarts from), travel, and the usable bed ahead of the wheel: the bed's far end minus
    the half contact length sqrt(2 R d) at the deepest press d, and for a braking steady-slip stage also
    :data:`BOW_WAVE_M`. Raises CaseError when a stage overruns."""
    w = case.data.get("wheel")
    zs = w.get("snow_surface_z_m") if w else None
    if not w or zs is None:
        return []
    bodies = {b["name"]: b for b in case.data.get("rigid_body", [])}
    x0 = float(bodies[w["body"]]["reference_m"][0]) if w["body"] in bodies else 0.0
    z0 = float(bodies[w["body"]]["reference_m"][2]) if w["body"] in bodies else 0.0
    tire = np.zeros(model.nn, bool)
    for b in model.blocks:
        if b.part in w["tire_parts"]:
            tire[b.conn.reshape(-1)] = True
    fac = bodies.get(w["body"], {}).get("facets")
    if fac and fac in model.facets:  # a rigid wheel of facets
        tire[np.unique(model.facets[fac])] = True
    Xt = model.X[tire]
    R = float(np.sqrt((Xt[:, 0] - x0) ** 2 + (Xt[:, 2] - z0) ** 2).max())
    ground = np.zeros(model.nn, bool)
    parts = {b.part for b in model.blocks} - set(w["tire_parts"])
    for b in model.blocks:
        if b.part in parts:
            ground[b.conn.reshape(-1)] = True
    if not ground.any():
        return []
    x_end = float(model.X[ground, 0].max())
    stages = case.stages
    names = [s["name"] for s in stages]
    start, depth = {}, 0.0
    for i, st in enumerate(stages):
        rf = st.get("restart_from")
        prev = names.index(rf) if rf is not None else i - 1
        start[i] = (start[prev] + stage_travel(stages[prev])) if prev >= 0 else x0
        ws = st.get("wheel") or {}
        if ws.get("mode") == "press":
            depth = max(depth, zs - (z0 + ws["displacement_m"] - R))
    half = float(np.sqrt(2.0 * R * depth)) if depth > 0 else 0.0
    lines = []
    for i, st in enumerate(stages):
        ws = st.get("wheel") or {}
        if ws.get("mode") not in ("sweep", "steady_slip"):
            continue
        travel = stage_travel(st)
        bow = BOW_WAVE_M if ws["mode"] == "steady_slip" and ws["slip"] < 0 else 0.0
        usable = x_end - start[i] - half - bow
        what = f"half contact length {half:.3f} m" + (f", braking bow wave {bow:.2f} m" if bow else "")
        lines.append(f"  stage {st['name']!r}: travel {travel:.3f} m from x = {start[i]:.3f} m; usable bed ahead "
                     f"{usable:.3f} m (bed end {x_end:.3f} m, {what})")
        if travel > usable + 1e-9:
            raise CaseError(f"stage[{i}] ({st['name']!r}): the wheel travels {travel:.3f} m but the bed offers "
                            f"{usable:.3f} m ahead of it (bed end x = {x_end:.3f} m, start x = {start[i]:.3f} m, "
                            f"{what}): shorten duration_s, lower the speed or lengthen the bed")
    return lines
