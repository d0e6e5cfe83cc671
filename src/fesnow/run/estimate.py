"""What ``fesnow check`` prints: counts, memory, stable time step and cost per stage, from the
validated case without running it (a short timing sample measures ns per element-cycle on this
machine).

The timing sample: a model of at most ``SAMPLE_ABOVE`` elements is stepped whole (``FULL_STEPS``
steps after a warm-up). A larger one (the thesis-size tire on snow, 10^6 elements and more, about a
second per step on two cores) is timed per block instead: each block's element kernel on samples
of contiguous elements of it (same law, parameters, formulation and section; ``measure_sampled``),
and what is not element work (nodal update, contact, ties, rigid bodies) on two steps of the full
model. The projection is then, per stage,

    steps x (sum over blocks of elements x ns per element-cycle + per-step overhead).
"""
from __future__ import annotations

import dataclasses
import resource
import time

import numpy as np

from fesnow.build.model import build_model, check_runnable
from fesnow.case.load import Case
from fesnow.explicit.solver import Solver
from fesnow.model import Model

from .check import check_report
from .columns import Column

SAMPLE_ABOVE = 200_000  #: elements; above this the timing is sampled per block
SAMPLE_ELEMENTS = 65536  #: elements per block in the (larger) sample
SAMPLE_STEPS = 10
FULL_STEPS = 20


def stage_time_step(solver: Solver, stage: dict) -> float:
    """The step a stage runs at from the reference configuration: the smallest stable step of the
    blocks that limit it (a mass-scaled block at no less than the stage's ``target_dt_s``), the
    constraints' (rigid bodies on soft material) and ``dt_max_s``. Uses the first stage's prescribed
    dofs (which blocks are moved by constraints only)."""
    m = solver.model
    ms = stage.get("mass_scaling") or {}
    target = ms.get("target_dt_s")
    parts = ms.get("parts") or [b.part for b in m.blocks]
    dts = []
    for b, bs, lim in zip(m.blocks, solver.state.blocks, solver.limits_dt):
        if not lim or not bs["dte"].size:
            continue
        d = solver.safety * float(bs["dte"].min())
        if target and b.part in parts:
            d = max(d, target)
        dts.append(d)
    dts.append(solver.safety * solver.constraints_dt())
    dt = min(dts + [np.inf])
    if stage.get("dt_max_s"):
        dt = min(dt, stage["dt_max_s"])
    return dt


def project_cost(steps: int, elements: int, ns_per_element_cycle: float) -> float:
    """Wall seconds of ``steps`` explicit steps of ``elements`` elements at the measured figure."""
    return steps * elements * ns_per_element_cycle * 1e-9


def measure_full(solver: Solver, n: int) -> float:
    """ns per element-cycle of whole steps of the model (after a warm-up), per-step overhead included."""
    ne = sum(b.ne for b in solver.model.blocks)
    for _ in range(3):  # warm-up: compilation of the nodal kernels
        solver.step()
    t0 = time.perf_counter()
    for _ in range(n):
        solver.step()
    return (time.perf_counter() - t0) / n / max(ne, 1) * 1e9


def sample_block(model, b, n: int):
    """A prepared one-block model of at most ``n`` contiguous elements of block ``b`` (from the middle
    of the block) with its law, parameters, formulation, section and hourglass control."""
    k = min(n, b.ne)
    s0 = (b.ne - k) // 2
    conn = np.asarray(b.conn[s0:s0 + k], np.int64)
    nodes, inv = np.unique(conn.reshape(-1), return_inverse=True)
    kw = {}
    for f in dataclasses.fields(b):  # the block's inputs; its reference operators are rebuilt
        if f.init and (f.default is not None or f.name == "hourglass"):
            kw[f.name] = getattr(b, f.name)
    kw["conn"] = inv.reshape(conn.shape).astype(np.int64)
    sub = Model(np.ascontiguousarray(model.X[nodes]), [type(b)(**kw)], {})
    sub.prepare()
    return sub


def _timed_compute(blocks, acc: dict):
    """Wrap each block's ``compute`` to add its wall time into acc[name]; returns an undo function."""
    for b in blocks:
        f = b.compute

        def timed(*a, _f=f, _n=b.name, **k):
            t = time.perf_counter()
            _f(*a, **k)
            acc[_n] = acc.get(_n, 0.0) + time.perf_counter() - t
        b.compute = timed

    def undo():
        for b in blocks:
            b.__dict__.pop("compute", None)
    return undo


def _kernel_seconds(model, block, sv: dict, gravity, n: int, steps: int, repeats: int) -> float:
    """Median over ``repeats`` of the mean wall time of one call of the element kernel of a sample of
    ``n`` elements of ``block`` (after a warm-up)."""
    sub = sample_block(model, block, n)
    s = Solver(sub, bulk_viscosity=tuple(sv["bulk_viscosity"]), safety=sv["safety_factor"])
    s.set_drive(gravity=gravity)
    acc: dict[str, float] = {}
    undo = _timed_compute(sub.blocks, acc)
    try:
        for _ in range(3):
            s.step()
        times = []
        for _ in range(repeats):
            acc.clear()
            for _ in range(steps):
                s.step()
            times.append(acc[block.name] / steps)
    finally:
        undo()
    return float(np.median(times))


def measure_sampled(solver: Solver, sv: dict, n: int | None = None, steps: int | None = None,
                    repeats: int = 3):
    """(ns per element-cycle of each block, per-step overhead in s, elements sampled per block).

    A block of at most ``n`` elements is timed whole. A larger one is timed on samples of n/4 and n
    elements: the difference gives the cost per element, the rest the cost per call (thread start-up
    and per-chunk work, which a small sample would spread over too few elements), so that a call on
    the whole block costs ``per_call + per_element x ne``. The overhead is what one step of the full
    model takes beyond its element kernels (the better of two steps after a warm-up)."""
    n = SAMPLE_ELEMENTS if n is None else n
    steps = SAMPLE_STEPS if steps is None else steps
    model = solver.model
    acc: dict[str, float] = {}
    undo = _timed_compute(model.blocks, acc)
    try:
        solver.step()  # warm-up (compilation at this size, first contact search)
        over = []
        for _ in range(2):
            acc.clear()
            t0 = time.perf_counter()
            solver.step()
            over.append(time.perf_counter() - t0 - sum(acc.values()))
        full = dict(acc)
    finally:
        undo()
    overhead = max(min(over), 0.0)
    ns, sampled = {}, {}
    for b in model.blocks:
        try:
            if b.ne <= n:
                call = _kernel_seconds(model, b, sv, solver.drive.gravity, b.ne, steps, repeats)
                sampled[b.name] = b.ne
            else:
                n1 = max(n // 4, 1)
                t1 = _kernel_seconds(model, b, sv, solver.drive.gravity, n1, steps, repeats)
                t2 = _kernel_seconds(model, b, sv, solver.drive.gravity, n, steps, repeats)
                per_el = (t2 - t1) / (n - n1)
                if not per_el > 0.0:  # too noisy to separate: the larger sample's mean figure
                    per_el, t1 = t2 / n, 0.0
                call = max(t1 - per_el * n1, 0.0) + per_el * b.ne
                sampled[b.name] = n
        except Exception:  # a block kind the sampler cannot rebuild: its figure from the full step
            call, sampled[b.name] = full[b.name], b.ne
        ns[b.name] = call / max(b.ne, 1) * 1e9
    return ns, overhead, sampled


def estimate(case: Case, measure: bool = True) -> str:
    """The check's report; a stage over the step budget is refused (CaseError), as ``fesnow run`` does."""
    model = build_model(case)
    bed = check_runnable(case, model)  # the step budget; rolling stages fit the snow bed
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
    lines += check_report(case, solver)  # rigid bodies (their 2 sqrt(m/k) step), contact pairs, ties
    for name in dict.fromkeys(n for st in case.stages for n in st["output"]["column_sets"]):
        lines.append(Column(model, name).describe(model))  # the rut-density columns (run/columns.py)
    lines += bed
    dt = solver.stable_dt()
    lines.append(f"stable time step: {dt:.4g} s (safety factor {solver.safety})")
    stage_dt = [stage_time_step(solver, st) for st in case.stages]  # before the sample steps scale masses
    ns = None
    per_step = None  # seconds per step of the whole model
    if measure and ne > SAMPLE_ABOVE:
        ns_b, overhead, sampled = measure_sampled(solver, sv)
        per_step = sum(ns_b[b.name] * b.ne for b in model.blocks) * 1e-9 + overhead
        ns = per_step / ne * 1e9
        lines.append(f"measured cost: {ns:.0f} ns per element-cycle (sampled: at most {SAMPLE_ELEMENTS} elements "
                     f"of each block, 3 x {SAMPLE_STEPS} steps, and the per-step overhead of the full model)")
        for b in model.blocks:
            lines.append(f"  block {b.name!r}: {ns_b[b.name]:.0f} ns per element-cycle ({sampled[b.name]} of "
                         f"{b.ne} elements)")
        lines.append(f"  per-step overhead (nodes, contact, ties, rigid bodies): {overhead:.3g} s; "
                     f"{per_step:.3g} s per step in all")
    elif measure:
        ns = measure_full(solver, FULL_STEPS)
        lines.append(f"measured cost: {ns:.0f} ns per element-cycle ({FULL_STEPS} steps, incl. per-step overhead)")
    if measure:
        lines.append(f"peak memory of this check: {resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024:.0f} "
                     "MiB resident")
    total = 0.0
    for st, sdt in zip(case.stages, stage_dt):
        dur = st["duration_s"]
        if st["kind"] == "quasi_static":
            dur_max = st.get("max_duration_s", 3.0 * dur)
        else:
            dur_max = dur
        steps = int(np.ceil(dur / sdt))
        steps_max = int(np.ceil(dur_max / sdt))
        cost = f", about {project_cost(steps, ne, ns):.1f} s" if ns else ""
        if ns:
            total += project_cost(steps, ne, ns)
        extra = f" (quasi-static: at most {steps_max} steps)" if st["kind"] == "quasi_static" else ""
        lines.append(f"stage {st['name']!r}: {st['kind']}, {dur:g} s, about {steps} steps at {sdt:.3g} s{cost}{extra}")
    if ns:
        hours = f" ({total / 3600:.1f} h)" if total >= 3600 else ""
        lines.append(f"estimated total: {total:.1f} s{hours}")
    lines.append("case is valid")
    return "\n".join(lines)
