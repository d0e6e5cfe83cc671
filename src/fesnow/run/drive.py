"""A stage table -> the solver's drive: BCs (translations, shell rotations), point loads, pressures,
gravity, damping, mass scaling, amplitudes, rigid-body and rigid-group drives and initial
velocities (docs/case_format.md, "Stages"; docs/contact.md, "stage.rigid")."""
from __future__ import annotations

import numpy as np

from fesnow.errors import CaseError
from fesnow.explicit import amplitudes as amp
from fesnow.explicit.solver import Solver
from fesnow.names import DOF_INDEX, DOFS, ROT_DOFS


def stage_drives(stage: dict, amp_index) -> tuple[dict, dict]:
    """stage.rigid entries -> ({body: [(dof, kind, value, amp)]}, {body: (V, W) initial})."""
    drives: dict = {}
    initial: dict = {}
    for d in stage.get("rigid", []):
        dofs = [d["dof"]] if isinstance(d["dof"], str) else d["dof"]
        a = amp_index(d.get("amplitude"))
        for name in dofs:
            k = DOF_INDEX[name]
            drives.setdefault(d["body"], []).append((k, d["type"], d.get("value", 0.0), a))
            if d.get("damping"):
                drives[d["body"]].append((k, "damping", d["damping"], 0))
            if d.get("initial_velocity") is not None:
                V, W = initial.get(d["body"], (None, None))
                V = np.zeros(3) if V is None else V
                W = np.zeros(3) if W is None else W
                (V if k < 3 else W)[k % 3] = d["initial_velocity"]
                initial[d["body"]] = (V, W)
    for e in stage.get("extend", []):  # [[stage.extend]] of a rigid group
        drives.setdefault(e["group"], []).append(("extend", e["distance_m"], amp_index(e.get("amplitude"))))
    return drives, initial


def _dofs(d) -> list[int]:
    return [DOFS.index(x) for x in ([d] if isinstance(d, str) else d)]


def stage_drive(solver: Solver, case, stage: dict, hooks=(), resumed: bool = False) -> None:
    """Translate a validated stage table into the solver's drive; each stage hook (``run.hooks``) adds
    its rigid-body drives (the wheel's axle). ``resumed``: the stage continues from a checkpoint (its
    contact peaks so far are kept)."""
    m = solver.model
    names = ["__unit__"]
    amps = [amp.UNIT]

    def amp_index(name):
        if name is None:
            return 0
        if isinstance(name, dict):  # an amplitude made by a protocol (the wheel's sweep tables)
            names.append(f"__anon{len(names)}__")
            amps.append(amp.from_spec(name))
            return len(amps) - 1
        if name not in names:
            names.append(name)
            amps.append(amp.from_spec(case.data["amplitudes"][name]))
        return names.index(name)

    bcs, rot_bcs = [], []
    for bc in stage["bc"]:
        nodes = m.node_sets[bc["set"]]
        for d in ([bc["dof"]] if isinstance(bc["dof"], str) else bc["dof"]):
            item = (nodes, ROT_DOFS.index(d) if d in ROT_DOFS else DOFS.index(d), bc["type"], bc.get("value", 0.0),
                    amp_index(bc.get("amplitude")))
            (rot_bcs if d in ROT_DOFS else bcs).append(item)
    loads = []
    for ld in stage["load"]:
        nodes = m.node_sets[ld["set"]]
        v = ld["value_N"] / (len(nodes) if ld["distribute"] == "total" else 1)
        loads.append((nodes, DOFS.index(ld["dof"]), v, amp_index(ld.get("amplitude"))))
    pressures = [(m.surfaces[p["surface"]], p["value_pa"], amp_index(p.get("amplitude")))
                 for p in stage["pressure"]]
    relax = stage["relaxation"]
    qs = stage["kind"] == "quasi_static"
    inter = solver.interactions
    if inter:  # rigid-body dof drives ([[stage.rigid]]); their amplitudes join the list first
        rigid_drives = stage_drives(stage, amp_index)[0]
        for h in hooks:  # e.g. the axle drive of [stage.wheel]
            h.drives(stage, rigid_drives, amp_index, solver)
    try:
        solver.set_drive(bcs=bcs, rotation_bcs=rot_bcs, loads=loads, pressures=pressures, amplitudes=amps,
                         gravity=stage.get("gravity_mps2"),
                         alpha=relax.get("alpha_per_s", 0.0) if qs and relax["damping"] == "mass" else 0.0,
                         kinetic_damping=qs and relax["damping"] == "kinetic")
    except ValueError as e:  # a rotational BC on a node without rotations (also checked on the case)
        raise CaseError(f"stage {stage['name']!r}: {e}") from None
    solver.dt_max = stage.get("dt_max_s", np.inf)
    ms = stage.get("mass_scaling")
    if ms:
        parts = ms.get("parts") or [b.part for b in m.blocks]
        solver.mass_scaling = {"target_dt": ms["target_dt_s"], "interval": 0 if ms["mode"] == "fixed"
                               else ms["interval_steps"], "blocks": [i for i, b in enumerate(m.blocks)
                                                                      if b.part in parts]}
    else:
        solver.mass_scaling = None
    if inter:
        try:
            inter.stage_setup(solver, rigid_drives, reset_peaks=not resumed,
                              sealed={c["name"]: c["seal_pa"] for c in stage.get("cavity", [])})
        except ValueError as e:
            raise CaseError(f"stage {stage['name']!r}: {e}") from None
    solver.update_limiting_blocks()


def apply_initial_velocity(solver: Solver, stage: dict) -> None:
    for iv in stage["initial_velocity"]:
        solver.state.v[solver.model.node_sets[iv["set"]]] = iv["velocity_mps"]
    if solver.interactions:  # stage.rigid initial_velocity of free body dofs
        for name, (V, W) in stage_drives(stage, lambda a: 0)[1].items():
            solver.interactions.body(name).set_initial_velocity(V, W)
