"""Case -> model: parts as element blocks over the mesh (hexahedra, S4R shells), unused nodes dropped,
rigid facets kept, reference operators prepared; the checks that need the built model (stage
references, initial stresses, rotation BCs, the step budget)."""
from __future__ import annotations

import math

import numpy as np

from fesnow.case.shells import is_shell
from fesnow.errors import CaseError, did_you_mean
from fesnow.model import ElementBlock, Hourglass, Model
from fesnow.wheel.travel import check_bed_length

from .interactions import keep_facet_nodes, model_facets
from .mesh import build_mesh, resolve_sets
from .particles import build_particle_part
from .shells import build_shell_part, check_rotation_bcs, shell_surfaces


def build_model(case) -> Model:
    mesh = build_mesh(case)
    bad = np.nonzero(~np.isfinite(mesh.X).all(axis=1))[0]
    if bad.size:
        raise CaseError(f"mesh: node {int(bad[0])} has a non-finite coordinate {mesh.X[bad[0]].tolist()} "
                        f"({bad.size} such node(s))")
    sets, surfaces = resolve_sets(case, mesh)
    taken = np.full(len(mesh.conn), -1)
    blocks = []
    shell_taken = np.full(len(mesh.shell_conn), -1)
    for i, p in enumerate(case.data["part"]):
        if is_shell(p):  # S4R parts over the mesh's shell quadrilaterals
            blocks.append(build_shell_part(i, p, case.materials, mesh.shell_conn, mesh.shell_sets, shell_taken,
                                           case.data["part"]))
            continue
        es = p["elements"]
        if es not in mesh.element_sets:
            raise CaseError(f"part[{i}].elements = {es!r}: no such element set"
                            f"{did_you_mean(es, mesh.element_sets)}; sets: {sorted(mesh.element_sets)}")
        ids = mesh.element_sets[es]
        clash = ids[taken[ids] >= 0]
        if clash.size:
            raise CaseError(f"part[{i}].elements = {es!r}: element {int(clash[0])} already belongs to part "
                            f"{case.data['part'][taken[clash[0]]]['name']!r}")
        taken[ids] = i
        law, params = case.materials[p["material"]]
        if p["formulation"] == "MPM":  # material points seeded from the part's hexahedra (build/particles.py)
            blk, xp = build_particle_part(i, p, law, params, mesh.X, mesh.conn[ids], len(mesh.X))
            mesh.X = np.vstack([mesh.X, xp])
            blocks.append(blk)
            continue
        if p.get("mpm") is not None:
            raise CaseError(f"part[{i}].mpm: only for formulation 'MPM' (got {p['formulation']!r})")
        hg = Hourglass(**p["hourglass"])
        if p.get("erosion") is not None and not law.history:
            raise CaseError(f"part[{i}].erosion: erosion needs a law that stores F (a law with history); "
                            f"{law.name!r} has none")
        blocks.append(ElementBlock(p["name"], p["name"], p["formulation"], mesh.conn[ids], law, params,
                                   law.pack(params), hg))
    # drop nodes used by no part, renumbering connectivity and sets
    used = np.zeros(len(mesh.X), bool)
    for b in blocks:
        used[b.conn.reshape(-1)] = True
    keep_facet_nodes(case, mesh, used)  # the rigid bodies' facet nodes stay
    new = np.cumsum(used) - 1
    for b in blocks:
        b.conn = new[b.conn]
    sets = {k: new[v[used[v]]] for k, v in sets.items()}
    for b in blocks:  # '<part>_particles': the nodes of an MPM part
        if b.formulation == "MPM":
            sets.setdefault(f"{b.part}_particles", b.conn[:, 0].copy())
    surfaces = {k: new[f[used[f].all(axis=1)]] for k, f in surfaces.items()}
    surfaces.update(shell_surfaces(blocks))  # '<part>.SPOS' / '<part>.SNEG' of shell parts
    X, facets = model_facets(case, mesh, used, new)  # kept nodes, then generated rigid facet grids
    model = Model(X, blocks, sets, {}, surfaces, facets=facets)
    try:
        model.prepare()
    except ValueError as e:
        raise CaseError(f"mesh: {e}") from None
    names = [b.name for b in blocks]
    for j, ist in enumerate(case.data["initial_stress"]):
        if ist["part"] not in names:
            raise CaseError(f"initial_stress[{j}].part = {ist['part']!r}: no such part"
                            f"{did_you_mean(ist['part'], names)}")
        law = blocks[names.index(ist["part"])].law
        if law.history_from_stress is None:
            raise CaseError(f"initial_stress[{j}].part = {ist['part']!r}: law {law.name!r} cannot start "
                            "from an initial stress")
    check_rotation_bcs(case, model)  # rx/ry/rz BCs on shell nodes only
    check_stage_references(case, sets, surfaces)
    return model


def check_stage_references(case, sets: dict, surfaces: dict) -> None:
    """Every set and surface a stage names exists in the built model."""
    for i, st in enumerate(case.stages):
        for kind, key, pool in (("bc", "set", sets), ("load", "set", sets), ("pressure", "surface", surfaces),
                                ("initial_velocity", "set", sets)):
            for j, item in enumerate(st[kind]):
                if item[key] not in pool:
                    raise CaseError(f"stage[{i}].{kind}[{j}].{key} = {item[key]!r}: no such "
                                    f"{'node set' if key == 'set' else 'surface'}"
                                    f"{did_you_mean(item[key], pool)}; defined: {sorted(pool)}")
        for key in ("reaction_sets", "displacement_sets", "column_sets"):
            for name in st["output"][key]:
                if name not in sets:
                    raise CaseError(f"stage[{i}].output.{key}: {name!r} is not a node set"
                                    f"{did_you_mean(name, sets)}")


MAX_STEPS_PER_STAGE = 1e9


def check_runnable(case, model: Model) -> list[str]:
    """The checks ``fesnow run`` makes on the built model before any work: the step budget
    (:func:`check_step_budget`) and that every rolling stage fits its snow bed
    (:func:`fesnow.wheel.travel.check_bed_length`, whose report lines it returns). Raises CaseError."""
    check_step_budget(case, model)
    return check_bed_length(case, model)


def check_step_budget(case, model: Model, safety: float | None = None) -> None:
    """Refuse a stage whose duration needs more than MAX_STEPS_PER_STAGE steps.

    The stable step is estimated without running anything: dt ~ s L / c per hexahedron block with
    L = V0^(1/3) / sqrt(3) (the one-point bound of ``hex8_kernels`` for a cube), L = h for a particle
    block (the grid's CFL bound, ``mpm.kernels.particle_stress``), and the dilatational wave
    speed c = sqrt((K + 4G/3) / rho) (Belytschko, Liu & Moran, Nonlinear Finite Elements, 2000, §6.3);
    a mass-scaling target raises it, ``dt_max_s`` lowers it. Quasi-static stages count max_duration_s
    (default 3 x duration_s)."""
    s = case.data["solver"]["safety_factor"] if safety is None else safety
    dts = []
    for b in model.blocks:
        mpm = getattr(b, "formulation", "") == "MPM"
        if (getattr(b, "cell_type", "") != "hexahedron" and not mpm) or b.V0 is None or not b.ne:
            continue
        K, G = b.law.moduli(b.params)
        c = math.sqrt(max(K + 4.0 * G / 3.0, 1e-300) / b.props[0])
        L = float(np.min(b.grid.h)) if mpm else float(np.min(b.V0)) ** (1.0 / 3.0) / math.sqrt(3.0)
        dts.append((b.part, s * L / c))
    if not dts:
        return
    for i, st in enumerate(case.stages):
        ms = st.get("mass_scaling") or {}
        parts = ms.get("parts") or [p for p, _ in dts]
        dt = min(max(d, ms["target_dt_s"]) if ms and p in parts else d for p, d in dts)
        if st.get("dt_max_s"):
            dt = min(dt, st["dt_max_s"])
        T = st.get("max_duration_s") or 3.0 * st["duration_s"] if st["kind"] == "quasi_static" else st["duration_s"]
        n = T / dt
        if n > MAX_STEPS_PER_STAGE:
            raise CaseError(f"stage[{i}].duration_s = {st['duration_s']!r}: about {n:.3g} steps at the estimated "
                            f"stable step {dt:.3g} s, more than the limit of {MAX_STEPS_PER_STAGE:.3g} per stage")
