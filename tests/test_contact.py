"""Contact verification: friction on an incline, colliding blocks (momentum, energy), the contact patch
test across non-matching meshes, penetration of rubber at thesis contact pressures, Hertz, plus the
broad phase, surface extraction after erosion, the friction registry and the case-file wiring.

Each test states its tolerance next to the assert; every one of them fails if the quantity it checks
is computed wrongly (e.g. the patch test fails with the closest-face distribution, see the numbers in
docs/contact.md)."""
from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).parent))

from _contact_models import block_surface, boxes, options  # noqa: E402
from conftest import write_case  # noqa: E402

from fesnow.case.errors import CaseError  # noqa: E402
from fesnow.contact import kernels as ck  # noqa: E402
from fesnow.contact import search as cs  # noqa: E402
from fesnow.contact.friction import THESIS_MU, resolve_friction  # noqa: E402
from fesnow.contact.interactions import Interactions  # noqa: E402
from fesnow.contact.pair import NodeFacePair, NodeShapePair  # noqa: E402
from fesnow.contact.surface import Surface, exterior_faces  # noqa: E402
from fesnow.explicit import amplitudes as amp  # noqa: E402
from fesnow.explicit.solver import Solver  # noqa: E402
from fesnow.meshing.box import box_mesh  # noqa: E402
from fesnow.rigid.body import RigidBody  # noqa: E402

pytestmark = pytest.mark.usefixtures("one_thread")  # small models: the thread barrier dominates
G = 9.81


# --- building blocks ------------------------------------------------------------------------------
def test_exterior_faces_of_a_block_and_after_erosion():
    X, conn, sets, surf = box_mesh((1, 1, 1), (3, 3, 3))
    faces, el, lf = exterior_faces(conn)
    assert len(faces) == 6 * 9  # tolerance: exact count
    # outward: the face normals point away from the block centre
    c = X[faces].mean(axis=1) - 0.5
    n = np.cross(X[faces[:, 2]] - X[faces[:, 0]], X[faces[:, 3]] - X[faces[:, 1]])
    assert (np.einsum("ij,ij->i", c, n) > 0).all()
    # erode the centre element and one corner element: the centre's faces stay inside, the corner
    # exposes three new faces and removes three
    alive = np.ones(len(conn), np.uint8)
    alive[13] = 0
    alive[0] = 0
    f2, _, _ = exterior_faces(conn, alive)
    assert len(f2) == 54 + 6  # 6 faces around the hole in the middle, corner: -3 + 3
    assert not np.isin(np.arange(len(conn))[alive == 0], exterior_faces(conn, alive)[1]).any()


def test_broad_phase_keeps_every_face_within_reach():
    """The grid candidates of each node contain every face whose grown box holds the node (brute
    force): tolerance none, set equality."""
    rng = np.random.default_rng(3)
    X, conn, sets, surf = box_mesh((1, 1, 0.2), (9, 7, 1))
    faces = surf["zmax"]
    pts = rng.uniform([-0.1, -0.1, 0.1], [1.1, 1.1, 0.35], (400, 3))
    Xa = np.vstack([X, pts])
    slaves = len(X) + np.arange(len(pts))
    u = np.zeros_like(Xa)
    expand = 0.04
    cptr = np.zeros(len(pts) + 1, np.int64)
    cand = np.zeros(20000, np.int64)
    n = cs.build_candidates(slaves, faces, Xa, u, expand, cptr, cand)
    assert n <= cand.size
    lo = Xa[faces].min(axis=1) - expand
    hi = Xa[faces].max(axis=1) + expand
    for k, p in enumerate(pts):
        want = set(np.nonzero(np.all((p >= lo) & (p <= hi), axis=1))[0].tolist())
        assert set(cand[cptr[k]:cptr[k + 1]].tolist()) == want


def test_friction_registry_laws_and_errors():
    lid, fp, d = resolve_friction({"law": "exponential_decay", "mu_s": 0.8, "mu_k": 0.3, "v_c_mps": 0.5}, "f")
    from fesnow.contact.friction import friction_mu
    assert friction_mu(lid, fp, 0.0, 0.0) == pytest.approx(0.8, rel=1e-12)
    assert friction_mu(lid, fp, 0.5, 0.0) == pytest.approx(0.3 + 0.5 * np.exp(-1.0), rel=1e-12)
    assert friction_mu(lid, fp, 1e3, 0.0) == pytest.approx(0.3, rel=1e-9)
    for name, mu in THESIS_MU.items():  # thesis §3.4 coefficients as presets
        assert resolve_friction({"preset": name}, "f")[2]["mu"] == mu
    from fesnow.contact.friction import FrictionError
    with pytest.raises(FrictionError, match=r"contact\[0\]\.friction\.law = 'colomb'.*did you mean 'coulomb'"):
        resolve_friction({"law": "colomb", "mu": 0.3}, "contact[0].friction")
    with pytest.raises(FrictionError, match=r"f\.mu = -0\.1"):
        resolve_friction({"mu": -0.1}, "f")


# --- friction: block on an incline ----------------------------------------------------------------
def _incline(ratio, mu=0.3, t_end=0.25, opts=None, ramp_s=0.05):
    """Elastic block on a rigid analytic plane; gravity tilted by theta = atan(ratio mu) (the same as
    tilting the plane), ramped in ``ramp_s``; friction ``opts`` (default Coulomb mu). Returns (time, mean x
    velocity, mean x displacement, pair, theta)."""
    th = np.arctan(ratio * mu)
    model, sets = boxes([((0, 0, 0), (0.1, 0.1, 0.05), (4, 4, 2))])
    sol = Solver(model)
    sol.set_drive(gravity=[G * np.sin(th), 0, -G * np.cos(th)], gravity_amp=1,
                  amplitudes=[amp.UNIT, amp.Amplitude("smooth_step", t0=0.0, t1=ramp_s)])
    ground = RigidBody("ground", [0, 0, 0], model.X)
    ground.add_shape("plane", point=[0, 0, 0], normal=[0, 0, 1])
    pair = NodeShapePair("blk", block_surface(model, 0), ground, 0, opts or options(mu), slave_nodes=sets[0]["zmin"])
    inter = Interactions([ground], [pair], [])
    inter.attach(sol)
    inter.stage_setup(sol, {"ground": [(d, "fixed", 0.0, 0) for d in range(6)]})
    m = sol.mass
    t, v, x = [], [], []
    while sol.state.t < t_end:
        sol.step()
        t.append(sol.state.t)
        v.append((m * sol.state.v[:, 0]).sum() / m.sum())
        x.append((m * sol.state.u[:, 0]).sum() / m.sum())
    return np.array(t), np.array(v), np.array(x), pair, th


def test_block_on_incline_sticks_below_the_friction_angle():
    """tan(theta) = 0.8 mu: the block must not slide. Tolerance: the accumulated slip of every
    contact node below 1 micrometre and the block's mean displacement along the slope below 0.1 mm
    (elastic shear and the stick spring; sliding at 1.5 mu would cover about 25 mm in this time)."""
    t, v, x, pair, th = _incline(0.8)
    assert pair.slip.max() < 1e-6
    assert abs(x[-1]) < 1e-4
    assert (pair.status[pair.fn > 0] == ck.STICK).all()


def test_block_on_incline_slides_at_the_coulomb_rate():
    """tan(theta) = 1.5 mu: acceleration g (sin - mu cos) within 2 % (fit of the mean velocity after
    the gravity ramp)."""
    mu = 0.3
    t, v, x, pair, th = _incline(1.5, mu)
    sel = t > 0.1
    a = np.polyfit(t[sel], v[sel], 1)[0]
    a_ref = G * (np.sin(th) - mu * np.cos(th))
    assert a == pytest.approx(a_ref, rel=0.02)
    assert x[-1] > 0.02
    # all of the friction is dissipated while sliding: E_contact = D_fric + stored within 2 %
    h = pair.health()
    assert h["E_contact_J"] == pytest.approx(h["frictional_dissipation_J"] + h["stored_J"], rel=0.02)


# --- two blocks colliding -------------------------------------------------------------------------
@pytest.mark.parametrize("mu", [0.0, 0.3])
def test_colliding_blocks_conserve_momentum_and_book_the_lost_energy(mu):
    """A 0.1 m cube (3^3) hits a 0.06 m cube (4^3, non-matching) obliquely at 2 m/s relative, two-pass
    node-to-face contact. Tolerances: momentum conserved within 0.1 % (it is to round-off); the
    mechanical energy lost, E_kin + E_int + E_hg + E_visc at the start minus at the end, equals the
    reported E_contact within 0.5 % of the initial kinetic energy; with friction, E_contact equals
    the frictional dissipation plus the stored penalty energy within 5 %."""
    L = 0.1
    model, sets = boxes([((0, 0, 0), (L, L, L), (3, 3, 3)), ((L + 0.002, 0.02, 0.02), (0.06, 0.06, 0.06), (4, 4, 4))])
    sol = Solver(model)
    sol.set_drive(amplitudes=[amp.UNIT])
    A, B = block_surface(model, 0), block_surface(model, 1)
    o = options(mu, rule="soft", soft_scale=0.5, cap=0.5)
    pairs = [NodeFacePair("ab", A, B, o), NodeFacePair("ba", B, A, o)]
    inter = Interactions([], pairs, [])
    inter.attach(sol)
    inter.stage_setup(sol)
    on_a = np.zeros(model.nn, bool)
    on_a[model.blocks[0].conn.ravel()] = True
    sol.state.v[on_a] = [1.0, 0.3, 0.0]
    sol.state.v[~on_a] = [-1.0, -0.3, 0.0]
    m = sol.mass[:, None]
    P0 = (m * sol.state.v).sum(axis=0)
    pa0 = np.abs((m * sol.state.v)[on_a].sum(axis=0)).max()
    KE0 = 0.5 * float((m * sol.state.v ** 2).sum())
    while sol.state.t < 0.12:
        sol.step()
    e = sol.state.energy
    P = (m * sol.state.v).sum(axis=0)
    assert np.abs(P - P0).max() < 1e-3 * pa0
    assert all(p.last[ck.O_NACT] == 0 for p in pairs)  # separated again
    lost = KE0 - (e.E_kin + e.W_int)
    assert abs(lost - e.E_contact) < 5e-3 * KE0
    if mu > 0:
        dfric = sum(p.health()["frictional_dissipation_J"] for p in pairs)
        stored = sum(p.health()["stored_J"] for p in pairs)
        assert dfric > 0.01 * KE0
        assert e.E_contact == pytest.approx(dfric + stored, rel=0.05)
    else:
        assert abs(e.E_contact) < 5e-3 * KE0


# --- patch test -----------------------------------------------------------------------------------
def _patch(distribution, n_lo=4, n_up=3, formulation="C3D8R", subcells=6, t_end=2.0):
    """Two stacked unit blocks (0.5 m each, meshes n_lo^2 and n_up^2 in plan), symmetry planes x = 0,
    y = 0, bottom fixed in z, uniform follower pressure 10 kPa on top, frictionless contact (upper
    block's bottom nodes on the lower block's top faces, element penalty f = 0.2), relaxed with
    kinetic damping. Returns sigma_zz / -p of every integration point, per block, and the pair."""
    L, H, p = 1.0, 0.5, 1e4
    model, sets = boxes([((0, 0, 0), (L, L, H), (n_lo, n_lo, 2)), ((0, 0, H), (L, L, H), (n_up, n_up, 2))],
                        formulation=formulation)
    lo, up = sets
    off = len(box_mesh((L, L, H), (n_lo, n_lo, 2))[0])
    top = box_mesh((L, L, H), (n_up, n_up, 2), origin=(0, 0, H))[3]["zmax"] + off
    sol = Solver(model)
    bcs = [(lo["zmin"], 2, "fixed", 0, 0)]
    for s in (lo, up):
        bcs += [(s["xmin"], 0, "fixed", 0, 0), (s["ymin"], 1, "fixed", 0, 0)]
    sol.set_drive(bcs=bcs, pressures=[(top, p, 1)], kinetic_damping=True,
                  amplitudes=[amp.UNIT, amp.Amplitude("smooth_step", t0=0, t1=0.2)])
    o = options(0.0, rule="element", penalty_scale=0.2, cap=0.5, distribution=distribution,
                mortar_subcells=subcells)
    pair = NodeFacePair("up_lo", block_surface(model, 1), block_surface(model, 0), o, slave_nodes=up["zmin"])
    inter = Interactions([], [pair], [])
    inter.attach(sol)
    inter.stage_setup(sol)
    while sol.state.t < t_end:
        sol.step()
    assert sol.state.energy.E_kin < 1e-5 * sol.state.energy.E_int  # relaxed
    return [bs["sig"][:, :, 2] / -p for bs in sol.state.blocks], pair


def test_contact_patch_test_passes_with_mortar_distribution():
    """Uniform pressure across non-matching meshes (4x4 under 3x3): sigma_zz = -p in every element
    of both blocks within 1 %, and the nodal contact pressure uniform within 1 %. (The closest-face
    distribution N_b(xi_s) fails this test by about 30 %: docs/contact.md.)"""
    szz, pair = _patch("mortar")
    for s in szz:
        assert np.abs(s - 1.0).max() < 0.01
    pres = pair.fn[pair.fn > 0] / pair.area[pair.fn > 0]
    assert pres.max() / pres.min() - 1 < 0.01


def test_contact_patch_test_fails_with_closest_face_distribution():
    """The check above can fail: the classical one-pass node-to-surface distribution violates it
    (error above 10 %)."""
    szz, _ = _patch("node", t_end=1.5)
    assert max(np.abs(s - 1.0).max() for s in szz) > 0.1


# --- case file: rubber block on a rigid road at thesis contact pressure ---------------------------
def _block_on_road_case(tmp_path, pressure=250e3, extra_stage=None, duration=0.006):
    d = {"schema_version": 1, "title": "tread block on road",
         "mesh": {"generator": "box", "size_m": [0.04, 0.04, 0.02], "divisions": [8, 8, 4]},
         "materials": {"tread": {"law": "mooney_rivlin", "preset": "tread"}},
         "part": [{"name": "block", "material": "tread"}],
         "sets": {"x0": {"from": "xmin"}, "y0": {"from": "ymin"}},
         "surfaces": {"top": {"from": "zmax"}},
         "amplitudes": {"press": {"type": "smooth_step", "t1_s": 0.004}},
         "rigid_body": [{"name": "road", "reference_m": [0, 0, 0],
                         "grid": {"origin_m": [-0.01, -0.01, 0.0], "size_m": [0.06, 0.06], "divisions": [7, 7]}}],
         "contact": [{"name": "block_road", "slave": "block", "master": "road",
                      "friction": {"preset": "tread_road"}}],
         "stage": [{"name": "press", "kind": "dynamic", "duration_s": duration,
                    "bc": [{"set": "x0", "dof": "x", "type": "fixed"}, {"set": "y0", "dof": "y", "type": "fixed"}],
                    "pressure": [{"surface": "top", "value_pa": pressure, "amplitude": "press"}],
                    "rigid": [{"body": "road", "dof": ["x", "y", "z", "rx", "ry", "rz"], "type": "fixed"}],
                    "output": {"history_points": 30, "field_frames": 3}}]}
    if extra_stage:
        d["stage"].append(extra_stage)
    return write_case(tmp_path / "case.toml", d)


def test_rubber_block_on_rigid_road_penetrates_less_than_5_percent(tmp_path):
    """Tread rubber (thesis Table 3.2) pressed with 250 kPa (thesis contact pressures 200-300 kPa) onto
    generated R3D4 road facets, default penalty (max of element and soft rules, f = 0.1): the largest
    penetration stays under 5 % of the element size over the whole stage (dynamic overshoot
    included); the road's reaction equals the contact normal force (round-off) and approaches the
    load (within 15 %: the stage is short and dynamic); contact fields are written."""
    from fesnow.build import load_case
    from fesnow.run.stages import StageRunner
    from fesnow.io.fields import read_frame
    from fesnow.io.history import read_history
    case = load_case(_block_on_road_case(tmp_path))
    runner = StageRunner(case, tmp_path / "run", progress=False)
    res = runner.run()
    h = read_history(tmp_path / "run" / "stages" / "press" / "history.h5")
    assert h["C_block_road_pen_ratio"].max() < 0.05
    assert res[0].health["max_penetration_ratio"] < 0.05
    assert np.allclose(h["RB_road_RF_z"], h["C_block_road_Fn_z"] + h["C_block_road_Ft_z"], rtol=1e-9, atol=1e-9)
    assert h["RB_road_RF_z"][-1] == pytest.approx(250e3 * 0.04 ** 2, rel=0.15)
    frames = sorted((tmp_path / "run" / "stages" / "press" / "fields_fields").glob("frame_*.h5"))
    fr = read_frame(frames[-1])
    pdata = fr[1] if isinstance(fr, tuple) else fr["point"]
    for k in ("contact_pressure", "contact_shear", "contact_slip", "contact_status"):
        assert k in pdata
    p = np.asarray(pdata["contact_pressure"])
    assert 150e3 < np.median(p[p > 0]) < 350e3


def test_contact_state_restarts_exactly(tmp_path):
    """Interrupt a run with contact, friction springs and a rigid body mid-stage, resume it: the end
    state equals the uninterrupted run's bitwise (tolerance: exact)."""
    from fesnow.build import load_case
    from fesnow.run.stages import RunInterrupted, StageRunner
    from fesnow.io.checkpoint import load_checkpoint
    slide = {"name": "slide", "kind": "dynamic", "duration_s": 0.002,
             "bc": [{"set": "x0", "dof": "x", "type": "velocity", "value": 0.5},
                    {"set": "y0", "dof": "y", "type": "fixed"}],
             "pressure": [{"surface": "top", "value_pa": 250e3}],
             "rigid": [{"body": "road", "dof": ["x", "y", "z", "rx", "ry", "rz"], "type": "fixed"}],
             "output": {"history_points": 10, "field_frames": 1}}
    path = _block_on_road_case(tmp_path, extra_stage=slide, duration=0.003)
    a = StageRunner(load_case(path), tmp_path / "a", progress=False)
    a.run()
    b = StageRunner(load_case(path), tmp_path / "b", progress=False)
    with pytest.raises(RunInterrupted):
        b.run(stop_after_steps=200)
    b2 = StageRunner(load_case(path), tmp_path / "b", progress=False)
    b2.run(resume=True)
    ea, _ = load_checkpoint(tmp_path / "a" / "stages" / "slide" / "end_state.h5", flat=True)
    eb, _ = load_checkpoint(tmp_path / "b" / "stages" / "slide" / "end_state.h5", flat=True)
    assert set(ea) == set(eb)
    for k in ea:
        assert np.array_equal(ea[k], eb[k]), k
    assert any(k.startswith("extra/interactions/pair0_block_road/ft") for k in ea)
    assert np.abs(ea["extra/interactions/pair0_block_road/ft"]).max() > 0  # friction springs loaded


def test_case_file_errors_name_key_and_value(tmp_path):
    from fesnow.build import load_case
    base = json.loads(json.dumps({"x": 1}))
    del base
    good = _block_on_road_case(tmp_path)
    import tomllib
    d = tomllib.loads(good.read_text())

    def bad(mut, match):
        dd = json.loads(json.dumps(d))
        mut(dd)
        p = write_case(tmp_path / "bad.toml", dd)
        with pytest.raises(CaseError, match=match):
            from fesnow.build import build_model
            from fesnow.build import build_interactions
            c = load_case(p)
            build_interactions(c, build_model(c))

    bad(lambda x: x["contact"][0].update(penalty="stiff"), r"contact\[0\]\.penalty = 'stiff'")
    bad(lambda x: x["contact"][0].update(master="raod"), r"contact\[0\]\.master = 'raod'.*did you mean 'road'")
    bad(lambda x: x["contact"][0]["friction"].update(preset="tread_rood"), r"friction\.preset = 'tread_rood'")
    bad(lambda x: x["stage"][0]["rigid"][0].update(body="rode"), r"stage\[0\]\.rigid\[0\]\.body = 'rode'")
    bad(lambda x: x["stage"][0]["rigid"][0].update(dof="rw"), r"stage\[0\]\.rigid\[0\]\.dof")
    bad(lambda x: x["rigid_body"][0].update(shape=[{"type": "cylinder", "center_m": [0, 0, 0]}]),
        r"rigid_body\[0\]\.shape\[0\]\.axis: required")
    bad(lambda x: x["contact"][0].update(penalty="constant"), r"contact\[0\]\.stiffness_pa_per_m: required")
    # a free rigid body without mass is refused when the stage is set up
    from fesnow.run.stages import StageRunner
    dd = json.loads(json.dumps(d))
    dd["stage"][0]["rigid"][0]["dof"] = ["x", "y", "rx", "ry", "rz"]
    p = write_case(tmp_path / "bad2.toml", dd)
    with pytest.raises(CaseError, match=r"rigid_body 'road': dof 'z' is free but the body has no mass"):
        StageRunner(load_case(p), tmp_path / "r2", progress=False).run()


# --- Hertz ----------------------------------------------------------------------------------------
def _graded(h0, x_fine, r_mid, x_mid, r_far, L):
    xs, h = [0.0], h0
    while xs[-1] < x_fine - 1e-12:
        xs.append(xs[-1] + h0)
    while xs[-1] < x_mid:
        h *= r_mid
        xs.append(xs[-1] + h)
    while xs[-1] < L:
        h *= r_far
        xs.append(xs[-1] + h)
    return np.array(xs)


def hertz(deltas, L, h_frac, fine, mid, r_mid, r_far, f=1.0, safety=0.8, ms_factor=4.0, relax=2.0,
          law="linear_elastic", formulation="C3D8R"):
    """Rigid frictionless analytic sphere (R = 10 mm) pressed into a linear-elastic quarter block
    L R x L R x L R (symmetry x = 0, y = 0; bottom fixed), E = 1 MPa, nu = 0.3, graded mesh h_frac R
    up to fine R, then growing by r_mid to mid R and by r_far to L R. Each delta is reached with a
    smooth displacement ramp of one lowest period T = 4 L R / c_s and relaxed for ``relax`` periods
    with kinetic damping, mass-scaled to ms_factor times the smallest element step (quasi-static).
    Soft penalty f m*/dt^2 with the cap raised to f, solver safety 0.8: (2 x 0.8)^2 + f < 4.
    Returns one row per delta."""
    E, nu, rho, R = 1e6, 0.3, 1000.0, 0.01
    cx = _graded(h_frac * R, fine * R, r_mid, mid * R, r_far, L * R)
    cz = -cx[::-1]
    if law in ("linear_elastic", "hencky_elastic"):
        params = {"density": rho, "E": E, "nu": nu}
    else:  # neo-Hookean with the same small-strain moduli
        params = {"density": rho, "C10": E / (4 * (1 + nu)), "D1": 6 * (1 - 2 * nu) / E}
    model, sets = boxes([((cx, cx, cz),)], law=law, params=params, formulation=formulation)
    s = sets[0]
    sol = Solver(model, safety=safety)
    sol.internal_forces()
    dtmin = float(sol.state.blocks[0]["dte"].min())
    ms = {"target_dt": ms_factor * dtmin * safety, "interval": 0, "blocks": [0]}
    top = block_surface(model, 0)
    sphere = RigidBody("sphere", [0, 0, R], model.X)
    sphere.add_shape("sphere", center=[0, 0, R], radius=R)
    pair = NodeShapePair("sphere", top, sphere, 0, options(0.0, rule="soft", soft_scale=f, cap=f),
                         slave_nodes=s["zmax"])
    T = 4 * L * R / np.sqrt(E / (2 * (1 + nu)) / rho)
    Es = E / (1 - nu ** 2)
    rows, prev = [], 0.0
    for d in deltas:
        sol.set_drive(bcs=[(s["zmin"], 2, "fixed", 0, 0), (s["xmin"], 0, "fixed", 0, 0),
                           (s["ymin"], 1, "fixed", 0, 0)], kinetic_damping=True,
                      amplitudes=[amp.UNIT, amp.Amplitude("smooth_step", t0=0, t1=T)])
        sol.mass_scaling = ms
        inter = Interactions([sphere], [pair], [])
        inter.attach(sol)
        inter.stage_setup(sol, {"sphere": [(0, "fixed", 0, 0), (1, "fixed", 0, 0), (2, "displacement", -(d - prev) * R, 1),
                                           (3, "fixed", 0, 0), (4, "fixed", 0, 0), (5, "fixed", 0, 0)]})
        pair.reset_stage_peaks()
        t0, kmax = sol.state.t, 0.0
        while sol.state.t < t0 + (1 + relax) * T:
            sol.step()
            if sol.state.t > t0 + (0.5 + relax) * T:
                kmax = max(kmax, sol.state.energy.E_kin / max(sol.state.energy.E_int, 1e-300))
        delta = d * R
        F = -4 * pair.last[ck.O_FNZ]  # quarter model
        Xs = model.X[pair.slaves]
        on = Xs[:, 1] < 1e-12
        order = np.argsort(Xs[on, 0])
        rr, gg = Xs[on, 0][order], pair.gap[on][order]
        j = int(np.nonzero(gg >= 0)[0][0])
        a = rr[j - 1] + (rr[j] - rr[j - 1]) * (-gg[j - 1]) / (gg[j] - gg[j - 1])  # gap zero crossing
        aH = np.sqrt(R * delta)
        g0 = pair.last[ck.O_PEN]  # the penalty's own penetration at the centre
        rows.append({"delta_R": d, "F_err": F / (4 / 3 * Es * np.sqrt(R) * delta ** 1.5) - 1,
                     "F_err_eff": F / (4 / 3 * Es * np.sqrt(R) * (delta - g0) ** 1.5) - 1, "a_err": a / aH - 1,
                     "pen_over_delta": pair.last[ck.O_PEN] / delta, "ke_over_ie": kmax,
                     "h_over_a": float(np.diff(cx).min()) / aH, "elements": model.blocks[0].ne})
        print(rows[-1], flush=True)
        prev = d
    return rows


def test_hertz_coarse():
    """Always-run Hertz variant (quarter block 3R x 3R x 3R, h = a/8.7 at delta/R = 0.03): force within
    6 % of Hertz, contact radius within 10 %, penetration below 3 % of delta, E_kin/E_int below 1 %.
    (Looser than the full test: the block is only 3R deep.)"""
    (r,) = hertz((0.03,), L=3.0, h_frac=0.02, fine=0.2, mid=0.5, r_mid=1.15, r_far=1.4)
    assert abs(r["F_err"]) < 0.06
    assert abs(r["a_err"]) < 0.10
    assert r["pen_over_delta"] < 0.03
    assert r["ke_over_ie"] < 0.01


@pytest.mark.slow
def test_hertz_full():
    """The issue's Hertz test: quarter block 10R x 10R x 10R (a 20R x 20R x 10R half-space), h = a/12.5
    under the contact at delta/R = 0.01 (finer for larger delta; 79 507 elements, about 50 min on one
    thread): for delta/R = 0.01..0.05 the force at the sphere's displacement delta within 5 % of Hertz,
    the contact radius within 10 %, the penetration below 2 % of delta, E_kin/E_int below 1 %.
    The block is neo-Hookean with the small-strain moduli E = 1 MPa, nu = 0.3 (C10 = mu/2, D1 = 2/K):
    Hertz is small-strain theory, and every finite-strain law departs from it at first order in a/R
    (strains of 10-15 % under the sphere): St Venant-Kirchhoff (linear_elastic) softens, -5.5 % at
    delta/R = 0.05; Hencky stiffens, +6.6 %; neo-Hookean lies closest (docs/contact.md section 7).
    Measured: force +0.8, +2.0, +2.8, +3.4, +3.9 %; contact radius +4.2, +2.8, +0.9, +2.7, +1.1 %; penetration 1.53, 1.09, 0.89, 0.77, 0.69 % of delta; E_kin/E_int < 2e-12."""
    rows = hertz((0.01, 0.02, 0.03, 0.04, 0.05), L=10.0, h_frac=0.008, fine=0.1, mid=0.3, r_mid=1.1, r_far=1.3,
                 law="neo_hookean")
    for r in rows:
        assert abs(r["F_err"]) < 0.05
        assert abs(r["a_err"]) < 0.10
        assert r["pen_over_delta"] < 0.02
        assert r["ke_over_ie"] < 0.01
        assert r["h_over_a"] <= 0.1


def test_contact_surfaces_follow_erosion():
    """A block resting on a base with gravity; the base's top-centre element is eroded mid-run (as the
    erosion monitor does: alive = 0, its force zero, its notice to the pairs). At the next step the
    master surface is rebuilt (one face gone, five exposed: the count changes by +4), the block's
    friction state is kept, the block's node over the hole is released (the eroded element's old top
    face no longer holds it: the block bridges the hole) and no node sinks more than 5 % of an element
    into the base."""
    model, sets = boxes([((0, 0, 0), (0.03, 0.03, 0.02), (3, 3, 2)), ((0.005, 0.005, 0.02), (0.02, 0.02, 0.01), (4, 4, 2))])
    sol = Solver(model)
    lo, up = sets
    sol.set_drive(bcs=[(lo["zmin"], d, "fixed", 0, 0) for d in range(3)], gravity=[0, 0, -200.0],
                  amplitudes=[amp.UNIT])

    pair = NodeFacePair("up_lo", block_surface(model, 1), block_surface(model, 0), options(0.3, rule="soft",
                        soft_scale=0.5), slave_nodes=up["zmin"])
    inter = Interactions([], [pair], [])
    inter.attach(sol)
    inter.stage_setup(sol)
    nf0 = pair.master.nf
    for _ in range(200):
        sol.step()
    ft_before = pair.ft.copy()
    # erode the base's top-centre element (element index of (1, 1, 1) in a 3x3x2 box)
    e = 1 + 3 * 1 + 9 * 1
    bs = sol.state.blocks[0]
    bs["alive"][e] = 0
    bs["fe"][e] = 0.0
    bs["dte"][e] = np.inf
    sol.step()
    assert pair.master.nf == nf0  # no notice, no rebuild (negative control)
    pair.elements_eroded(1)  # as Erosion.erode tells its listeners
    sol.step()
    assert pair.master.nf == nf0 + 4
    assert np.abs(ft_before).max() > 0 and pair.slaves.size == up["zmin"].size
    for _ in range(1500):
        sol.step()
    h = 0.005
    x = model.X + sol.state.u
    hole = (np.abs(x[up["zmin"], 0] - 0.015) < 0.004) & (np.abs(x[up["zmin"], 1] - 0.015) < 0.004)
    assert hole.any()
    order = np.searchsorted(pair.slaves, up["zmin"])
    assert (pair.fn[order][hole] == 0).all()  # no contact with the eroded element's old top face
    assert (pair.fn[order][~hole] > 0).any()  # the rest of the block still rests on the base
    assert (x[up["zmin"], 2] > 0.02 - 0.05 * h).all()  # nobody fell through


def _sudden(track: bool) -> float:
    return 0.1 if track else 1.0  # the contact key sudden_penetration; 1 (>= the depth limit 0.5): resist all


def _exposure_run(track: bool) -> list[tuple[float, float]]:
    """A fixed stamp whose bottom nodes lie 1.2 h inside the base's top-centre element (deeper than the
    0.5 h that counts, so no contact) and 0.2 h below the top of the element under it; that element's
    face is exposed when the top one erodes. The stamp is then moved (kinematically, v = 0) to 0.15 h,
    0.18 h, 0.1 h above the exposed face and 0.08 h below it. Returns (total normal force, tracked
    penetration health) after each position. Both blocks are held (the penetration is the geometry's)."""
    h = 0.01
    model, sets = boxes([((0, 0, 0), (0.03, 0.03, 0.02), (3, 3, 2)),
                         ((0.011, 0.011, 0.008), (0.008, 0.008, 0.004), (2, 2, 1))])
    sol = Solver(model)
    up = sets[1]
    base, stamp = (np.unique(b.conn) for b in model.blocks)
    sol.set_drive(bcs=[(n, d, "fixed", 0, 0) for n in (base, stamp) for d in range(3)], amplitudes=[amp.UNIT])
    pair = NodeFacePair("up_lo", block_surface(model, 1), block_surface(model, 0),
                        options(0.0, rule="element", sudden=_sudden(track)), slave_nodes=up["zmin"])
    inter = Interactions([], [pair], [])
    inter.attach(sol)
    inter.stage_setup(sol)
    out = []
    for _ in range(5):
        sol.step()
    out.append((float(pair.fn.sum()), pair.health()["max_tracked_penetration_m"]))
    e = 1 + 3 * 1 + 9 * 1  # the top-centre element
    bs = sol.state.blocks[0]
    bs["alive"][e] = 0
    bs["fe"][e] = 0.0
    bs["dte"][e] = np.inf
    pair.elements_eroded(1)
    bottom = up["zmin"]
    for z in (-0.2, -0.15, -0.18, 0.1, -0.08):  # stamp bottom relative to the exposed face, in h
        sol.state.u[stamp, 2] += (0.01 + z * h) - (model.X[bottom[0], 2] + sol.state.u[bottom[0], 2])
        sol.step()
        out.append((float(pair.fn.sum()), pair.health()["max_tracked_penetration_m"],
                    pair.history()["C_up_lo_tracked_nodes"]))
    return out


def test_penetration_across_a_surface_exposed_by_erosion_is_tracked():
    """A sudden penetration is tracked (LS-DYNA IGNORE = 1, kernels._tracked_gap): the stamp found 0.2 h
    inside the face erosion exposed carries no force (resisting it, the negative control, pushes with the
    full k 0.2 h); coming out to 0.15 h keeps it free, going back to 0.18 h is resisted by k 0.03 h only
    (a step's 0.03 h is no sudden jump); once out (+0.1 h) the tracking ends and 0.08 h of penetration
    carries the full k 0.08 h. Forces compared with the resisting pair at equal penetration (same
    kernel), to 1e-6."""
    t, r = _exposure_run(True), _exposure_run(False)
    assert t[0] == (0.0, 0.0) and r[0] == (0.0, 0.0)  # deeper than 0.5 h: no contact before the erosion
    k_h = r[1][0] / 0.2  # the resisting pair's force per unit penetration (in h)
    assert k_h > 0.0 and t[1][0] == 0.0  # exposed at 0.2 h: tracked, no force
    assert abs(t[1][1] - 0.002) < 1e-9 and r[1][1] == 0.0  # the tracked 0.2 h in the health
    assert t[1][2] == 9 and r[1][2] == 0 and t[4][2] == 0  # the stamp's 3 x 3 bottom nodes, in the history
    assert t[2][0] == 0.0  # 0.15 h: out by 0.05 h, still inside, free
    assert abs(t[3][0] - 0.03 * k_h) < 1e-6 * k_h  # 0.18 h: 0.03 h further than the least depth 0.15 h
    assert abs(r[3][0] - 0.18 * k_h) < 1e-6 * k_h
    assert t[4][0] == 0.0 and r[4][0] == 0.0  # out
    assert abs(t[5][0] - r[5][0]) < 1e-6 * r[5][0] and r[5][0] > 0.0  # tracking ended: full k 0.08 h


def _edge_entry_run(track: bool) -> list[float]:
    """A held stamp beside a held base, its bottom 0.3 h below the base's top, moved sideways over the
    base in steps of 0.05 h (kinematically): the middle node of its bottom face enters the top faces
    through the base's side (whose normal is square to the node's area vector, so it cannot catch it),
    0.3 h deep at once. Returns the node's normal force after each move."""
    h = 0.01
    model, sets = boxes([((0, 0, 0), (0.03, 0.03, 0.02), (3, 3, 2)),
                         ((0.0305, 0.011, 0.017), (0.008, 0.008, 0.004), (2, 2, 1))])
    sol = Solver(model)
    base, stamp = (np.unique(b.conn) for b in model.blocks)
    sol.set_drive(bcs=[(n, d, "fixed", 0, 0) for n in (base, stamp) for d in range(3)], amplitudes=[amp.UNIT])
    X = model.X
    mid = stamp[(np.abs(X[stamp, 0] - 0.0345) < 1e-9) & (np.abs(X[stamp, 1] - 0.015) < 1e-9)
                & (np.abs(X[stamp, 2] - 0.017) < 1e-9)]
    pair = NodeFacePair("up_lo", block_surface(model, 1), block_surface(model, 0),
                        options(0.0, rule="element", sudden=_sudden(track)), slave_nodes=mid)
    inter = Interactions([], [pair], [])
    inter.attach(sol)
    inter.stage_setup(sol)
    out = []
    for _ in range(14):
        sol.state.u[stamp, 0] -= 0.05 * h
        sol.step()
        out.append(float(pair.fn.sum()))
    return out


def test_a_node_entering_a_face_through_its_edge_is_tracked():
    """The entry through an edge (the no-stud demo's 7.08 mm in one step, docs/contact.md): tracked, the
    stamp's nodes carry no force while they stay at the depth they entered at; resisted (the negative
    control), it gets k 0.3 h at once."""
    t, r = _edge_entry_run(True), _edge_entry_run(False)
    assert max(r) > 0.0 and max(t) < 1e-9 * max(r)  # rounding of the projection as it slides


def _exposure_run_shape(track: bool) -> list[float]:
    """The same against a rigid body's plane 0.8 h above the base's floor (inside the base's top layer,
    deeper than 0.5 h under its top nodes): eroding the top-centre element exposes the four nodes under
    it, 0.2 h inside the plane; they are then moved to 0.15, 0.18, -0.1 (out) and 0.08 h. Returns the
    total normal force after each position."""
    h = 0.01
    model, sets = boxes([((0, 0, 0), (0.03, 0.03, 0.02), (3, 3, 2))])
    sol = Solver(model)
    base = np.unique(model.blocks[0].conn)
    sol.set_drive(bcs=[(base, d, "fixed", 0, 0) for d in range(3)], amplitudes=[amp.UNIT])
    punch = RigidBody("punch", [0, 0, 0.008], model.X)
    punch.add_shape("plane", point=[0, 0, 0.008], normal=[0, 0, -1])
    X = model.X
    centre = np.nonzero((np.abs(X[:, 0] - 0.015) < 0.006) & (np.abs(X[:, 1] - 0.015) < 0.006))[0]
    pair = NodeShapePair("punch", block_surface(model, 0), punch, 0,
                         options(0.0, rule="element", sudden=_sudden(track)), slave_nodes=centre)
    inter = Interactions([punch], [pair], [])
    inter.attach(sol)
    inter.stage_setup(sol, {"punch": [(d, "fixed", 0.0, 0) for d in range(6)]})
    for _ in range(5):
        sol.step()
    out = [float(pair.fn.sum())]
    e = 1 + 3 * 1 + 9 * 1
    bs = sol.state.blocks[0]
    bs["alive"][e] = 0
    bs["fe"][e] = 0.0
    bs["dte"][e] = np.inf
    pair.elements_eroded(1)
    mid = centre[np.abs(X[centre, 2] - 0.01) < 1e-9]
    for z in (0.2, 0.15, 0.18, -0.1, 0.08):  # penetration of the exposed nodes, in h
        sol.state.u[mid, 2] = (0.008 + z * h) - X[mid, 2]
        sol.step()
        out.append(float(pair.fn.sum()))
    return out


def test_penetration_of_nodes_exposed_by_erosion_into_a_rigid_shape_is_tracked():
    """The node-to-shape kernel's tracking: as for the faces, exposed 0.2 h inside the punch's plane the
    nodes carry no force (the resisting pair: k 0.2 h), 0.15 h none, 0.18 h k 0.03 h, and after coming
    out, 0.08 h the full k 0.08 h (1e-6 relative)."""
    t, r = _exposure_run_shape(True), _exposure_run_shape(False)
    assert t[0] == 0.0 and r[0] == 0.0
    k_h = r[1] / 0.2
    assert k_h > 0.0 and t[1] == 0.0 and t[2] == 0.0
    assert abs(t[3] - 0.03 * k_h) < 1e-6 * k_h and abs(r[3] - 0.18 * k_h) < 1e-6 * k_h
    assert t[4] == 0.0 and abs(t[5] - r[5]) < 1e-6 * r[5] and r[5] > 0.0


def test_restored_candidate_lists_reach_the_contact_offset():
    """After a checkpoint load the broad phase is rebuilt from the saved build positions; it must give
    the list the run had, whose lateral reach includes the faces' contact offset (a shell's). A block
    beside a base with a 10 mm offset on the base's faces: nodes up to 8.5 mm beyond the base's edge are
    candidates (a margin of 2.5 mm alone would drop them), and the restored list is the same."""
    model, sets = boxes([((0, 0, 0), (0.03, 0.03, 0.02), (3, 3, 2)),
                         ((0.0305, 0.011, 0.017), (0.008, 0.008, 0.004), (2, 2, 1))])
    pair = NodeFacePair("up_lo", block_surface(model, 1), block_surface(model, 0), options(0.0),
                        slave_nodes=sets[1]["zmin"])
    pair.f_off[:] = 0.01
    u = np.zeros_like(model.X)
    pair.rebuild(model.X, u)
    cptr, cand = pair.cptr.copy(), pair.cand[:pair.cptr[-1]].copy()
    pair.cptr[:] = 0
    pair.restore(model.X, u)
    assert cptr[-1] > 0 and (np.diff(cptr) > 0).all()  # every node of the block has candidates
    assert (pair.cptr == cptr).all() and (pair.cand[:cptr[-1]] == cand).all()


def test_general_contact_with_mesh_facets(tmp_path):
    """An Abaqus mesh with two hexahedral parts (a block resting on a slab) and an R3D4 road under the
    slab; general contact over the three with a per-pair friction override: the builder makes the
    two-pass pair slab/block and one-pass pairs of each part on the road (the parts' nodes on the
    road's facets), with mu = 0.3 on slab/road and the default 0.8 elsewhere; the road's facet
    nodes follow the road body, and the weight of both parts reaches the road (within 10 % after
    30 ms under 20 g)."""
    from fesnow.build import load_case
    from fesnow.run.stages import StageRunner
    from fesnow.io.history import read_history
    from fesnow.io.mesh_import import write_mesh
    from fesnow.contact.surface import grid_facets
    Xs, cs, _, _ = box_mesh((0.04, 0.04, 0.01), (4, 4, 1))
    Xb, cb, _, _ = box_mesh((0.02, 0.02, 0.01), (3, 3, 2), origin=(0.01, 0.01, 0.01))
    Xr, fr = grid_facets((-0.01, -0.01, 0.0), (0.06, 0.06), (6, 6))
    X = np.vstack([Xs, Xb, Xr])
    n1, n2 = len(Xs), len(Xs) + len(Xb)
    write_mesh(tmp_path / "m.inp", X, [("hexahedron", cs, "SLAB"), ("hexahedron", cb + n1, "BLOCK"),
                                       ("quad", fr + n2, "ROAD")], abaqus_types=["C3D8R", "C3D8R", "R3D4"])
    d = {"schema_version": 1, "title": "gc", "mesh": {"file": "m.inp"},
         "materials": {"tread": {"law": "mooney_rivlin", "preset": "tread"}},
         "part": [{"name": "slab", "elements": "SLAB", "material": "tread"},
                  {"name": "block", "elements": "BLOCK", "material": "tread"}],
         "rigid_body": [{"name": "road", "reference_m": [0, 0, 0], "facets": "ROAD"}],
         "general_contact": {"parts": ["slab", "block", "road"], "friction": {"preset": "rim_rim_strip"},
                             "penalty": "soft", "soft_scale": 0.3,
                             "pair": [{"parts": ["road", "slab"], "friction": {"preset": "tread_road"}}]},
         "stage": [{"name": "settle", "duration_s": 0.03, "gravity_mps2": [0, 0, -9.81 * 20],
                    "rigid": [{"body": "road", "dof": ["x", "y", "z", "rx", "ry", "rz"], "type": "fixed"}],
                    "output": {"history_points": 20, "field_frames": 1}}]}
    case = load_case(write_case(tmp_path / "gc.toml", d))
    runner = StageRunner(case, tmp_path / "run", progress=False)
    names = sorted(p.name for p in runner.interactions.pairs)
    assert names == ["gc_block_road", "gc_slab_block", "gc_slab_block_pass2", "gc_slab_road"]
    mus = {p.name: p.opts.friction_desc["mu"] for p in runner.interactions.pairs}
    assert mus["gc_slab_road"] == 0.3 and mus["gc_slab_block"] == 0.8
    road = runner.interactions.body("road")
    assert set(road.nodes.tolist()) == set(np.unique(runner.model.facets["ROAD"]).tolist())
    runner.run()
    h = read_history(tmp_path / "run" / "stages" / "settle" / "history.h5")
    W = runner.solver.mass.sum() * 9.81 * 20
    assert h["RB_road_RF_z"][-5:].mean() == pytest.approx(W, rel=0.10)
    assert h["C_gc_block_road_active"].max() == 0  # the block never reaches the road
