"""What ``fesnow check`` says about the interactions: built into a solver with the first stage's drive,
each rigid body (mass, nodes, its stable step 2 sqrt(m/k) and whether it limits the run), rigid group,
contact pair and tie (docs/contact.md)."""
from __future__ import annotations

import numpy as np

from fesnow.build.interactions import build_interactions
from fesnow.contact import kernels as ck
from fesnow.contact.pair import NodeFacePair, NodeShapePair
from fesnow.names import RIGID_DOFS
from fesnow.rigid.group import RigidGroup

from .drive import stage_drive


def check_report(case, solver) -> list[str]:
    """Build the interactions into ``solver`` with the first stage's drive and describe them: bodies
    (mass, nodes, their stable step 2 sqrt(m/k) and whether it limits the run), pairs, ties."""
    inter = build_interactions(case, solver.model)
    if not inter:
        return []
    inter.attach(solver)
    stage_drive(solver, case, case.stages[0])
    lines = []
    dt_el = min(float(bs["dte"].min()) for bs in solver.state.blocks) if solver.state.blocks else np.inf
    for b in inter.bodies:
        if isinstance(b, RigidGroup):
            lines += check_lines(b, solver, dt_el)
            continue
        M, S, J = b.mass_properties(solver)
        d = b.stable_dt(solver)
        note = ""
        if np.isfinite(d):
            note = f", stable dt 2 sqrt(m/k) = {solver.safety * d:.3g} s with the elements it holds"
            if d < dt_el:
                note += " - LIMITS THE TIME STEP (a light body on stiff material: add mass or inertia, or " \
                        "mass-scale it)"
            else:
                note += " (does not limit: the nodes it holds bring their own mass)"
        if (b.drive_kind[:3] == 0).any() and M > 0 and np.isfinite(dt_el):
            for p in inter.pairs:  # contact springs on the body's analytic surfaces
                if not isinstance(p, NodeShapePair) or p.body is not b:
                    continue
                k1 = _typical_spring(p, solver, dt_el)
                if k1 > 0:
                    n_lim = M * (2.0 / dt_el) ** 2 / k1
                    if n_lim < p.slaves.size:
                        note += (f"; contact {p.name!r}: LIMITS THE TIME STEP once more than {n_lim:.0f} of its "
                                 f"{p.slaves.size} nodes touch (about {k1:.3g} N/m each)")
        free = [n for n, k in zip(RIGID_DOFS, b.drive_kind) if k == 0]
        lines.append(f"  {b.kind} {b.name!r}: {b.nodes.size} node(s), {len(b.shapes)} analytic surface(s), "
                     f"mass {M:.4g} kg, free dofs in stage 1: {','.join(free) or 'none'}{note}")
    for p in inter.pairs:
        what = (f"{p.master.nf} master faces" if isinstance(p, NodeFacePair) else
                f"{p.body.shapes[p.shape_index]['kind']} of {p.body.name!r}")
        fr = p.opts.friction_desc or {}
        lines.append(f"  contact {p.name!r}: {p.slaves.size} slave nodes vs {what}, penalty {p.opts.rule} "
                     f"(scale {p.opts.penalty_scale:g}/{p.opts.soft_scale:g}, cap {p.opts.cap:g} m*/dt^2), "
                     f"friction {fr.get('law', 'coulomb')} "
                     + ", ".join(f"{k} {v:g}" for k, v in fr.items() if k != "law"))
    for st in inter.studs:
        lines.append(f"  stud_law {st.name!r}: {st.slaves.size} studs on the slave nodes of {st.host.name!r}, "
                     f"protrusion {st.protrusion_m * 1e3:g} mm, rut density {st.density_kgm3:g} kg/m^3, table "
                     f"{st.table.path}")
    for c in inter.cavities:
        shut = (f"open at {c.rim_nodes.size} rim nodes, closed by {c.body.name!r} ({c.V_closure:.4g} m^3)"
                if c.rim_nodes.size else "closed")
        V = c.volume(solver.model.X, np.zeros_like(solver.model.X))
        lines.append(f"  cavity {c.name!r}: {len(c.faces)} faces, {shut}, volume {V:.5g} m^3 as meshed, gas "
                     f"exponent {c.n:g}")
    for t in inter.ties:
        rot = f", {t.n_rot} with rotations (master patch spin)" if t.n_rot else ""
        lines.append(f"  tie {t.name!r}: {t.n_tied} slave nodes{rot}")
    return lines


def _typical_spring(p, solver, dt) -> float:
    """A contact spring of pair p by its rule, for a median slave node at time step dt."""
    o = p.opts
    m = solver.mass[p.slaves]
    ms = float(np.median(m[m > 0])) if (m > 0).any() else 0.0
    A = float(np.median(p.s_area))
    kel = float(np.median(p.s_fkel)) if p.s_fkel.size else 0.0
    ke = o.penalty_scale * A * kel
    ks = o.soft_scale * ms / dt ** 2
    k = {ck.RULE_ELEMENT: ke, ck.RULE_SOFT: ks, ck.RULE_MAX: max(ke, ks),
         ck.RULE_CONSTANT: o.stiffness_pa_per_m * A}[ck.RULES[o.rule]]
    if ms > 0:
        k = min(k, o.cap * ms / dt ** 2)
    return k


def check_lines(group, solver, dt_el: float) -> list[str]:
    """What ``fesnow check`` says about a group."""
    M, _, _ = group.mass_properties(solver)
    d = group.attached_step(solver)
    fin = d[np.isfinite(d)]
    note = "no coupled elements" if not fin.size else (
        f"2 sqrt(M/k) of the elements they hold >= {solver.safety * fin.min():.3g} s (elements {solver.safety * dt_el:.3g} s)")
    mt = group.mounting
    if mt is not None:
        s = mt.spec
        return [f"  rigid_group {group.name!r}: {group.B} bodies, compliant mounting to {mt.n_host_nodes} host nodes "
                f"(k_axial {s.axial_N_per_m:.4g} N/m, k_lateral {s.lateral_N_per_m:.4g} N/m, k_tilt "
                f"{s.tilt_Nm_per_rad:.4g} N m/rad, k_torsion {s.torsion_Nm_per_rad:.4g} N m/rad, damping ratio "
                f"{s.damping_ratio:.3g}), own mass {group.M0.min():.4g}-{group.M0.max():.4g} kg; all dofs free; "
                f"stable dt of the connectors {solver.safety * mt.dt_stable:.3g} s (elements {solver.safety * dt_el:.3g} s"
                f"{': LIMITS THE TIME STEP' if mt.dt_stable < dt_el else ''})"]
    return [f"  rigid_group {group.name!r}: {group.B} bodies, {group.nodes.size} slave nodes "
            f"({group.shared_nodes} shared by two or more bodies), own mass {group.M0.min():.4g}-{group.M0.max():.4g} kg, "
            f"with their nodes {M.min():.4g}-{M.max():.4g} kg; all dofs free; rigid mounting, stable dt: no limit "
            f"(kinematic coupling adds no stiffness: each body carries its nodes' masses; {note})"]
