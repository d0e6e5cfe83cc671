"""What ``fesnow check`` prints: counts, memory, stable time step and cost per stage, from the
validated case without running it (a short timing sample of the real model measures ns per
element-cycle on this machine)."""
from __future__ import annotations

import time

import numpy as np

from fesnow.case.load import Case, build_model
from fesnow.explicit.solver import Solver


def estimate(case: Case, measure: bool = True) -> str:
    model = build_model(case)
    sv = case.data["solver"]
    solver = Solver(model, bulk_viscosity=tuple(sv["bulk_viscosity"]), safety=sv["safety_factor"])
    solver.internal_forces()  # stable time step at the reference configuration
    ne = sum(b.ne for b in model.blocks)
    lines = [f"case: {case.path}  ({case.data['title']})",
             f"nodes: {model.nn}   elements: {ne}   blocks: {len(model.blocks)}",
             f"memory (model + state): {model.nbytes() / 2**20:.1f} MiB"]
    for b, bs in zip(model.blocks, solver.state.blocks):
        dte = bs["dte"]
        K, G = b.law.moduli(b.params)
        lines.append(f"  block {b.name!r}: {b.ne} x {b.formulation}, law {b.law.name}, {b.nip} point(s) x "
                     f"{len(b.law.history)} history, rho0 {b.props[0]:g} kg/m^3, K/G {K / G:.3g}, "
                     f"stable dt {solver.safety * dte.min():.3g} s (element {int(dte.argmin())}), "
                     f"mass {b.element_mass().sum():.4g} kg")
    from fesnow.contact.build import check_report
    lines += check_report(case, solver)  # rigid bodies (their 2 sqrt(m/k) step), contact pairs, ties
    from fesnow.wheel.travel import check_bed_length
    lines += check_bed_length(case, model)  # rolling stages fit the snow bed
    dt = solver.stable_dt()
    lines.append(f"stable time step: {dt:.4g} s (safety factor {solver.safety})")
    ns = None
    if measure:
        n = 20
        for _ in range(3):  # warm-up: compilation of the nodal kernels
            solver.step()
        t0 = time.perf_counter()
        for _ in range(n):
            solver.step()
        ns = (time.perf_counter() - t0) / n / max(ne, 1) * 1e9
        lines.append(f"measured cost: {ns:.0f} ns per element-cycle ({n} steps, incl. per-step overhead)")
    total = 0.0
    for st in case.stages:
        dur = st["duration_s"]
        if st["kind"] == "quasi_static":
            dur_max = st.get("max_duration_s", 3.0 * dur)
        else:
            dur_max = dur
        target = (st.get("mass_scaling") or {}).get("target_dt_s")
        sdt = max(dt, target) if target else dt
        if st.get("dt_max_s"):
            sdt = min(sdt, st["dt_max_s"])
        steps = int(np.ceil(dur / sdt))
        steps_max = int(np.ceil(dur_max / sdt))
        cost = f", about {steps * ne * ns * 1e-9:.1f} s" if ns else ""
        if ns:
            total += steps * ne * ns * 1e-9
        extra = f" (quasi-static: at most {steps_max} steps)" if st["kind"] == "quasi_static" else ""
        lines.append(f"stage {st['name']!r}: {st['kind']}, {dur:g} s, about {steps} steps at {sdt:.3g} s{cost}{extra}")
    if ns:
        lines.append(f"estimated total: {total:.1f} s")
    lines.append("case is valid")
    return "\n".join(lines)
