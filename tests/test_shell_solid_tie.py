"""Shell-solid ties that carry moment (``[[tie]] rotations``) and shells in contact with their thickness
offset. All through case files (the builder path): a membrane patch test across a shell edge tied to a
solid's face, a cantilever whose root is a solid block and whose span is a shell plate tied to it (and the
hinge it becomes with ``rotations = false``), a free-flying tied pair (momentum, angular momentum,
energy), a shell plate pressed on a rigid plane (it stops at its half thickness, or at its section
offset), and a block on a shell plate on a rigid grid in general contact. Tolerances stated per test."""
from __future__ import annotations

from pathlib import Path

import numba
import numpy as np
import pytest

from conftest import write_case

from fesnow.case.errors import CaseError
from fesnow.explicit.solver import SolverError
from fesnow.build import load_case
from fesnow.run.stages import StageRunner
from fesnow.io import write_mesh
from fesnow.meshing.box import box_mesh
from fesnow.meshing.shells import plate

E, RHO = 2e11, 7850.0


@pytest.fixture(autouse=True, scope="module")
def _one_thread():
    old = numba.get_num_threads()
    numba.set_num_threads(1)
    yield
    numba.set_num_threads(old)


def _solid_and_plate(tmp: Path, block, plate_spec, name="m.inp", node_sets=None):
    """A hex block (origin, size, divisions) and a shell plate (lx, ly, nx, ny, origin) as separate nodes."""
    Xb, hexes, bsets, _ = box_mesh(block[1], block[2], origin=block[0])
    lx, ly, nx, ny, org = plate_spec
    Xp, quads, psets = plate(lx, ly, nx, ny, origin=org)
    off = len(Xb)
    X = np.vstack([Xb, Xp])
    sets = {f"b_{k}": v for k, v in bsets.items()}
    sets.update({f"p_{k}": v + off for k, v in psets.items()})
    sets.update(node_sets(X, sets) if node_sets else {})
    write_mesh(tmp / name, X, [("hexahedron", hexes, "BLOCK"), ("quad", quads + off, "PLATE")],
               node_sets=sets, abaqus_types=["C3D8", "S4R"])
    return X, sets


def _record(what, **kw):
    """Measured numbers (also written to $FESNOW_RECORD, one JSON line each, for the docs)."""
    import json
    import os
    print(what, kw)
    if os.environ.get("FESNOW_RECORD"):
        with open(os.environ["FESNOW_RECORD"], "a") as f:
            f.write(json.dumps({"test": what, **kw}, default=float) + "\n")


def _materials(nu):
    return {"steel": {"law": "linear_elastic", "density": RHO, "E": E, "nu": nu}}


def _run(tmp, case):
    c = load_case(write_case(tmp / "c.toml", case))
    r = StageRunner(c, tmp / "run", progress=False)
    res = r.run()
    return r, res


# --- (a) membrane patch test across a shell edge tied to a solid face -------------------------------------

def _patch_case(tmp, rotations, nu=0.3):
    """Solid slab [0, 0.02] x [0, 0.03] x [-t/2, t/2] (2 x 3 x 1 C3D8) and a shell strip x in [0.02, 0.06]
    (t, 4 x 4 S4R, non-matching across the width) whose edge x = 0.02 is tied to the slab's end face at
    mid-thickness. Uniform edge traction N at x = 0.06 (consistent nodal forces), slab end x = 0 held in x,
    symmetry y = 0, the loaded edge held in z. Quasi-static (kinetic damping)."""
    t, W, N = 0.01, 0.03, 1e5  # N/m

    def extra(X, sets):
        tip = sets["p_xmax"]
        ends = tip[(np.abs(X[tip, 1]) < 1e-9) | (np.abs(X[tip, 1] - W) < 1e-9)]
        return {"tip_mid": np.setdiff1d(tip, ends), "tip_end": ends,
                "p_ymin_free": np.setdiff1d(sets["p_ymin"], sets["p_xmin"])}

    _solid_and_plate(tmp, ((0, 0, -t / 2), (0.02, W, t), (2, 3, 1)), (0.04, W, 4, 4, (0.02, 0, 0)), node_sets=extra)
    dy = W / 4
    case = {
        "schema_version": 1, "mesh": {"file": "m.inp"}, "materials": _materials(nu),
        "part": [{"name": "slab", "material": "steel", "elements": "BLOCK", "formulation": "C3D8"},
                 {"name": "strip", "material": "steel", "formulation": "S4R", "elements": "PLATE",
                  "section": {"thickness_m": t, "frame": {"rule": "global", "direction": [1.0, 0.0, 0.0]}}}],
        "tie": [{"name": "edge", "slave": "strip", "master": "slab", **({} if rotations is None else
                                                                         {"rotations": rotations})}],
        "amplitudes": {"ramp": {"type": "smooth_step", "t1_s": 5e-4}},
        "stage": [{"name": "pull", "kind": "quasi_static", "allow_unconverged": True, "duration_s": 3e-3,
                   "bc": [{"set": "b_xmin", "dof": "x", "type": "fixed"},
                          {"set": "b_ymin", "dof": "y", "type": "fixed"},
                          {"set": "p_ymin_free", "dof": "y", "type": "fixed"},
                          {"set": "p_xmax", "dof": ["z", "ry"], "type": "fixed"}],
                   "load": [{"set": "tip_mid", "dof": "x", "value_N": N * dy, "distribute": "per_node",
                             "amplitude": "ramp"},
                            {"set": "tip_end", "dof": "x", "value_N": N * dy / 2, "distribute": "per_node",
                             "amplitude": "ramp"}],
                   "relaxation": {"ke_ratio": 1e-9, "residual": 1e-7},
                   "output": {"field_frames": 1, "history_points": 5}}],
    }
    return case, t, N


@pytest.mark.parametrize("rotations", [None, False])
def test_membrane_patch_test_across_shell_solid_tie(tmp_path, rotations):
    """Uniform membrane tension passes the shell-edge-to-solid-face tie unchanged: N11 of every shell
    element = N and sigma_xx of every solid integration point = N/t within 1 % (line mortar weights; the
    default rotations = true and rotations = false); the energy balance closes within 1e-6."""
    case, t, N = _patch_case(tmp_path, rotations)
    r, res = _run(tmp_path, case)
    tie = r.interactions.ties[0]
    assert tie.n_rot == (5 if rotations is None else 0)  # the 5 edge nodes of the strip carry rotations
    st = r.solver.state
    sxx = st.blocks[0]["sig"][:, :, 0] / (N / t)
    n11 = st.blocks[1]["res"][:, 0] / N
    _record("patch", rotations=rotations, solid=np.abs(sxx - 1).max(), shell=np.abs(n11 - 1).max(),
            energy_error=res[0].health["energy_error"])
    assert np.abs(sxx - 1.0).max() < 0.01
    assert np.abs(n11 - 1.0).max() < 0.01
    assert res[0].health["energy_error"] < 1e-6


# --- (b) cantilever: solid root block, shell span tied to its face -------------------------------------

L1, H1, B, L2, T2, P = 0.02, 0.02, 0.02, 0.06, 0.002, 0.8


def _beam_tip():
    """Euler-Bernoulli tip deflection of the two-segment cantilever (solid root L1 x B x H1, shell span L2 x
    B x T2, tip load P), with the root's shear deflection (kappa = 5/6, nu = 0: G = E/2)."""
    I1, I2 = B * H1 ** 3 / 12, B * T2 ** 3 / 12
    w1 = P * L1 ** 3 / (3 * E * I1) + P * L2 * L1 ** 2 / (2 * E * I1) + P * L1 / (5 / 6 * E / 2 * B * H1)
    th1 = P * L1 ** 2 / (2 * E * I1) + P * L2 * L1 / (E * I1)
    return w1 + th1 * L2 + P * L2 ** 3 / (3 * E * I2)


def _cantilever_case(tmp, rotations, duration):
    _solid_and_plate(tmp, ((0, 0, -H1 / 2), (L1, B, H1), (2, 2, 3)), (L2, B, 12, 3, (L1, 0, 0)))
    return {
        "schema_version": 1, "mesh": {"file": "m.inp"}, "materials": _materials(0.0),
        "part": [{"name": "root", "material": "steel", "elements": "BLOCK", "formulation": "C3D8"},
                 {"name": "span", "material": "steel", "formulation": "S4R", "elements": "PLATE",
                  "section": {"thickness_m": T2}}],
        "tie": [{"name": "joint", "slave": "span", "master": "root", "rotations": rotations}],
        "amplitudes": {"ramp": {"type": "smooth_step", "t1_s": 2e-3}},
        "stage": [{"name": "load", "kind": "quasi_static", "allow_unconverged": True, "duration_s": duration,
                   "bc": [{"set": "b_xmin", "dof": ["x", "y", "z"], "type": "fixed"}],
                   "load": [{"set": "p_xmax", "dof": "z", "value_N": -P, "amplitude": "ramp"}],
                   "relaxation": {"ke_ratio": 1e-8, "residual": 1e-6},
                   "output": {"field_frames": 1, "history_points": 5}}],
    }


def test_cantilever_solid_root_shell_span_carries_moment(tmp_path):
    """Solid root block (C3D8, 2 x 2 x 3) clamped at x = 0, shell plate (12 x 3 S4R, L/t = 30) tied to its
    end face, tip load: the tip deflection is the Euler-Bernoulli value of the two segments within 3 %, and
    the energy balance closes within 1e-3."""
    r, res = _run(tmp_path, _cantilever_case(tmp_path, True, 0.03))
    tip = r.model.node_sets["p_xmax"]
    w = -r.solver.state.u[tip, 2].mean()
    _record("cantilever", ratio=w / _beam_tip(), converged=res[0].criterion["converged"],
            energy_error=res[0].health["energy_error"], rotary_mass=r.interactions.ties[0].rotary_mass)
    assert abs(w / _beam_tip() - 1.0) < 0.03
    assert res[0].health["energy_error"] < 1e-3


def test_cantilever_without_rotations_is_a_hinge(tmp_path):
    """The same cantilever with rotations = false: the translational tie alone is a hinge along the shell
    edge, and within a tenth of the time the tip has fallen more than 10 times the beam deflection."""
    r, _ = _run(tmp_path, _cantilever_case(tmp_path, False, 0.003))
    tip = r.model.node_sets["p_xmax"]
    w = -r.solver.state.u[tip, 2].mean()
    _record("hinge", ratio=w / _beam_tip())
    assert w > 10 * _beam_tip()


# --- (c) free flight: momentum, angular momentum, energy ------------------------------------------------

def _momenta(sol, reg):
    """Linear momentum sum m v and angular momentum about the origin sum x^n x m v^(n-1/2) + sum I omega
    (the form central differences conserve exactly for torque-free internal forces)."""
    s = sol.state
    m = sol.mass[:, None]
    x = sol.model.X + s.u - sol.state.dt_prev * s.v  # x^(n-1), with v^(n-1/2): Q^(n-1)
    own = s.blocks[reg.block_indices(sol.model)[0]]
    return (m * s.v).sum(axis=0), np.cross(x, m * s.v).sum(axis=0) + (reg.inertia[:, None] * own["omega"]).sum(axis=0)


@pytest.mark.parametrize("rotations", [True, False])
def test_free_flying_tied_pair_conserves_momentum_and_energy(tmp_path, rotations):
    """The cantilever's pieces in free flight (no supports): a 1 ms sin^2 pulse of 2 N on the shell tip sets
    them moving, then 3 ms of free flight. Over the free flight the linear momentum stays constant within
    1e-12 of its value and the angular momentum (translations plus the shells' I omega) within 1e-9; the
    energy balance residual stays below 1e-4 of the pulse's work throughout; with rotations the tied edge turns with the root
    block (the tie's moment transfer works)."""
    from fesnow.run.stages import stage_drive
    case = _cantilever_case(tmp_path, rotations, 0.0)
    tt = np.linspace(0.0, 1e-3, 41)
    case["amplitudes"] = {"pulse": {"type": "table", "time_s": tt.tolist(),
                                    "value": (np.sin(np.pi * tt / 1e-3) ** 2).tolist()}}
    st = case["stage"][0]
    st.update(kind="dynamic", duration_s=4e-3, bc=[],
              load=[{"set": "p_xmax", "dof": "z", "value_N": 2.0, "amplitude": "pulse"}])
    st.pop("relaxation")
    c = load_case(write_case(tmp_path / "c.toml", case))
    r = StageRunner(c, tmp_path / "run", progress=False)
    sol = r.solver
    stage_drive(sol, c, c.stages[0])
    reg = r.model.blocks[1].registry
    res = []  # |E_kin + W_int + E_damp + E_contact - W_ext - E0| each step

    def residual():
        e = sol.state.energy
        return abs(e.E_kin + e.W_int + e.D_damp + e.E_contact - e.W_ext - e.E0)

    while sol.state.t < 1e-3:
        sol.step()
        res.append(residual())
    p1, h1 = _momenta(sol, reg)
    while sol.state.t < 4e-3:
        sol.step()
        res.append(residual())
    p2, h2 = _momenta(sol, reg)
    err = max(res) / sol.state.energy.W_ext  # relative to the work the pulse put in
    tie = r.interactions.ties[0]
    rot = np.abs(sol.state.blocks[1]["omega"][reg.index_of(tie.slaves)]).max()
    _record("flight", rotations=rotations, dP=float(np.abs(p2 - p1).max() / np.linalg.norm(p1)),
            dH=float(np.abs(h2 - h1).max() / np.linalg.norm(h1)), energy_error=err, omega_tied=float(rot),
            steps=sol.state.step)
    assert np.abs(p2 - p1).max() < 1e-12 * np.linalg.norm(p1)
    assert np.abs(h2 - h1).max() < 1e-9 * np.linalg.norm(h1)
    assert err < 1e-4
    if rotations:
        assert rot > 0.1  # rad/s


def test_rotational_tie_resume_matches_uninterrupted(tmp_path):
    """Interrupt the loaded cantilever (dynamic) after 300 steps and resume: the same end state as an
    uninterrupted run (displacements, rotations bitwise)."""
    from fesnow.run.stages import RunInterrupted
    case = _cantilever_case(tmp_path, True, 1e-3)
    case["stage"][0]["kind"] = "dynamic"
    case["stage"][0].pop("relaxation")
    c = load_case(write_case(tmp_path / "c.toml", case))
    a = StageRunner(c, tmp_path / "a", progress=False)
    a.run()
    b = StageRunner(c, tmp_path / "b", progress=False)
    with pytest.raises(RunInterrupted):
        b.run(stop_after_steps=300)
    b2 = StageRunner(c, tmp_path / "b", progress=False)
    b2.run(resume=True)
    np.testing.assert_array_equal(a.solver.state.u, b2.solver.state.u)
    np.testing.assert_array_equal(a.solver.state.blocks[1]["quat"], b2.solver.state.blocks[1]["quat"])


def test_rotations_true_on_solid_slaves_is_refused(tmp_path):
    """rotations = true for a tie whose slaves have no rotational dofs names the key."""
    case = _cantilever_case(tmp_path, True, 0.01)
    case["tie"][0].update(slave="root", master="span", rotations=True)
    with pytest.raises(CaseError, match=r"tie\[0\]"):
        _run(tmp_path, case)


# --- shells in contact with their thickness offset -------------------------------------------------------

@pytest.mark.parametrize("offset,flip,z_expect", [(0.0, False, 0.5), (-0.5, False, 0.0), (-0.5, True, 1.0)])
def test_shell_plate_pressed_on_rigid_plane_stops_at_its_face(tmp_path, offset, flip, z_expect):
    """A 4 x 4 S4R plate (t = 10 mm), 0.5 mm above its resting place, pressed by 0.1 MPa onto a rigid plane
    z = 0: the nodes stop where the shell's face touches the plane, at t/2 for a mid-surface shell, 0 with
    offset -0.5 (nodes on the bottom face), t with offset -0.5 and the normal pointing down (the nodes on
    the top face), within 1 % of t."""
    t = 0.01
    X, conn, sets = plate(0.1, 0.1, 4, 4)
    if flip:
        conn = conn[:, ::-1]
    X[:, 2] = z_expect * t + 5e-4
    write_mesh(tmp_path / "p.inp", X, [("quad", conn, "PLATE")], node_sets=sets)
    case = {
        "schema_version": 1, "mesh": {"file": "p.inp"}, "materials": _materials(0.3),
        "part": [{"name": "plate", "material": "steel", "formulation": "S4R", "elements": "PLATE",
                  "section": {"thickness_m": t, "offset": offset}}],
        "rigid_body": [{"name": "ground", "reference_m": [0.0, 0.0, 0.0],
                        "shape": [{"type": "plane", "point_m": [0.0, 0.0, 0.0], "normal": [0.0, 0.0, 1.0]}]}],
        "contact": [{"name": "c", "slave": "plate", "master": "ground"}],
        "stage": [{"name": "press", "kind": "quasi_static", "allow_unconverged": True, "duration_s": 4e-3,
                   "pressure": [{"surface": "plate.SNEG" if flip else "plate.SPOS", "value_pa": 1e5}],
                   "rigid": [{"body": "ground", "dof": ["x", "y", "z", "rx", "ry", "rz"], "type": "fixed"}],
                   "bc": [{"set": "xmin", "dof": "x", "type": "fixed"}, {"set": "ymin", "dof": "y", "type": "fixed"}],
                   "relaxation": {"ke_ratio": 1e-8, "residual": 1e-5},
                   "output": {"field_frames": 1, "history_points": 5}}],
    }
    r, res = _run(tmp_path, case)
    z = r.model.X[:, 2] + r.solver.state.u[:, 2]
    _record("plane", offset=offset, flip=flip, lo=(z.min() - z_expect * t) / t, hi=(z.max() - z_expect * t) / t)
    assert np.abs(z - z_expect * t).max() < 0.01 * t
    assert {p.name for p in r.interactions.pairs} == {"c_spos", "c_sneg"}


def test_block_on_shell_plate_on_rigid_grid_general_contact(tmp_path):
    """General contact of a steel block (4 x 4 x 2 C3D8, 20 mm high), a shell plate (t = 10 mm, 6 x 6 S4R,
    mid-surface nodes) and a rigid R3D4 grid z = 0, all 0.2-0.4 mm apart, under 1000 m/s^2 of gravity: the
    plate's nodes rest at t/2 and the block's bottom at t (on the plate's top face), within 1 % of t;
    the general contact made one pair per shell side; energy balance within 1e-2."""
    t = 0.01
    _solid_and_plate(tmp_path, ((0.03, 0.03, t + 4e-4), (0.04, 0.04, 0.02), (4, 4, 2)),
                     (0.1, 0.1, 6, 6, (0.0, 0.0, t / 2 + 2e-4)))
    case = {
        "schema_version": 1, "mesh": {"file": "m.inp"}, "materials": _materials(0.3),
        "part": [{"name": "block", "material": "steel", "elements": "BLOCK", "formulation": "C3D8"},
                 {"name": "plate", "material": "steel", "formulation": "S4R", "elements": "PLATE",
                  "section": {"thickness_m": t}}],
        "rigid_body": [{"name": "ground", "reference_m": [0.0, 0.0, 0.0],
                        "grid": {"origin_m": [-0.01, -0.01, 0.0], "size_m": [0.12, 0.12], "divisions": [3, 3]}}],
        "general_contact": {"parts": ["block", "plate", "ground"]},
        "stage": [{"name": "settle", "kind": "quasi_static", "allow_unconverged": True, "duration_s": 4e-3, "gravity_mps2": [0.0, 0.0, -1000.0],
                   "rigid": [{"body": "ground", "dof": ["x", "y", "z", "rx", "ry", "rz"], "type": "fixed"}],
                   "bc": [{"set": "p_xmin", "dof": "x", "type": "fixed"}, {"set": "p_ymin", "dof": "y", "type": "fixed"},
                          {"set": "b_xmin", "dof": "x", "type": "fixed"}, {"set": "b_ymin", "dof": "y", "type": "fixed"}],
                   "relaxation": {"ke_ratio": 1e-8, "residual": 1e-5},
                   "output": {"field_frames": 1, "history_points": 5}}],
    }
    r, res = _run(tmp_path, case)
    names = {p.name for p in r.interactions.pairs}
    assert {"gc_block_plate", "gc_block_plate_pass2_spos", "gc_block_plate_pass2_sneg",
            "gc_plate_ground_spos", "gc_plate_ground_sneg"} <= names, names
    z = r.model.X[:, 2] + r.solver.state.u[:, 2]
    zp = z[r.model.node_sets["p_all"]]
    zb = z[r.model.node_sets["b_zmin"]]
    _record("stack", plate=[(zp - t / 2).min() / t, (zp - t / 2).max() / t], block=[(zb - t).min() / t, (zb - t).max() / t],
            energy_error=res[0].health["energy_error"])
    assert np.abs(zp - t / 2).max() < 0.01 * t
    assert np.abs(zb - t).max() < 0.01 * t
    assert res[0].health["energy_error"] < 1e-2


@pytest.mark.parametrize("edges", [True, False])
def test_shell_plate_rests_on_a_solid_ridge_at_half_its_thickness(tmp_path, edges):
    """A 4 x 4 S4R plate (t = 10 mm, mid-surface nodes, x and y and the rotations fixed) pressed by 0.1 MPa
    onto the top edge of a fixed C3D8 ridge (a square prism turned 45 deg, faces at +-45 deg), one pass with
    the plate as slave: the node row above the ridge projects outside both ridge faces, so only the offset
    face's rounded edge (kernels.offset_edge_gap) holds it, at t/2 above the ridge within 2 % of t.
    Negative control: with ``offset_edges = false`` that row falls onto the ridge line (z < t/10; the run even stops, its contact pumping energy in).
    Tolerances: 2 % of t; the contact's net work under 1 % of the pressure's (a conservative edge)."""
    t, a = 0.01, 0.01
    Xb, hexes, _, _ = box_mesh((0.06, 2 * a, 2 * a), (4, 1, 1), origin=(-0.01, -a, -a))
    c = np.sqrt(0.5)
    y, z = Xb[:, 1].copy(), Xb[:, 2].copy()
    Xb[:, 1], Xb[:, 2] = c * (y - z), c * (y + z) - a * np.sqrt(2.0)  # ridge line at y = z = 0
    Xp, quads, psets = plate(0.04, 0.04, 4, 4, origin=(0.0, -0.02, t / 2 + 5e-4))
    off = len(Xb)
    X = np.vstack([Xb, Xp])
    sets = {"b_all": np.arange(off), "p_all": psets["all"] + off}
    write_mesh(tmp_path / "m.inp", X, [("hexahedron", hexes, "RIDGE"), ("quad", quads + off, "PLATE")],
               node_sets=sets, abaqus_types=["C3D8", "S4R"])
    case = {
        "schema_version": 1, "mesh": {"file": "m.inp"}, "materials": _materials(0.3),
        "part": [{"name": "ridge", "material": "steel", "elements": "RIDGE", "formulation": "C3D8"},
                 {"name": "plate", "material": "steel", "formulation": "S4R", "elements": "PLATE",
                  "section": {"thickness_m": t}}],
        "contact": [{"name": "c", "slave": "plate", "master": "ridge", "offset_edges": edges}],
        "stage": [{"name": "press", "kind": "quasi_static", "allow_unconverged": True, "duration_s": 4e-3,
                   "pressure": [{"surface": "plate.SPOS", "value_pa": 1e5}],
                   "bc": [{"set": "b_all", "dof": ["x", "y", "z"], "type": "fixed"},
                          {"set": "p_all", "dof": ["x", "y", "rx", "ry", "rz"], "type": "fixed"}],
                   "relaxation": {"ke_ratio": 1e-8, "residual": 1e-5},
                   "output": {"field_frames": 1, "history_points": 5}}],
    }
    r = StageRunner(load_case(write_case(tmp_path / "c.toml", case)), tmp_path / "run", progress=False)
    try:
        r.run()
        failed = None
    except SolverError as e:  # without the edges: the row sits on the ridge line between two faces
        failed = str(e)
    zp = (r.model.X[:, 2] + r.solver.state.u[:, 2])[off:]
    ridge_row = np.abs(Xp[:, 1]) < 1e-9
    _record("ridge", edges=edges, failed=failed, z_ridge_row=[zp[ridge_row].min() / t, zp[ridge_row].max() / t],
            E_contact=r.solver.state.energy.E_contact)
    if edges:
        assert failed is None
        assert np.abs(zp[ridge_row] - t / 2).max() < 0.02 * t
        assert abs(r.solver.state.energy.E_contact) < 0.01 * r.solver.state.energy.W_ext
    else:
        assert zp[ridge_row].max() < 0.1 * t
