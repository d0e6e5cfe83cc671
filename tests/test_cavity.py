"""Sealed gas cavities (``[[cavity]]``, fesnow.explicit.cavity): the enclosed volume against the exact
volume of a faceted ring and of a block, carried by a rigid body through a rigid motion, the gas law's
force in a run against the statics of a block, the energy balance, a bitwise resume and bad input."""
from __future__ import annotations

import copy
from pathlib import Path

import numpy as np
import pytest

from fesnow.build import load_case
from fesnow.errors import CaseError
from fesnow.explicit import node_kernels as nk
from fesnow.explicit.cavity import Cavity, closure_volume, enclosed_volume_flux
from fesnow.io.history import read_history
from fesnow.rigid.body import rotation
from fesnow.run.stages import StageRunner

from conftest import block_case, write_case
from test_run import assert_same_run

P_ATM = 101325.0


def ring(N=24, ri=0.2, ro=0.35, w=0.2, nr=3, ny=4):
    """A tire-like annular cavity about +y, faceted by N segments: the outer cylinder r = ro and the two
    side annuli, open at the rim r = ri; faces listed with normals into the cavity. Its exact volume is
    the N-gon annulus times w."""
    th = np.linspace(0.0, 2 * np.pi, N, endpoint=False)
    ids: dict = {}
    X: list = []

    def node(r, y, k):
        key = (round(r, 12), round(y, 12), k % N)
        if key not in ids:
            ids[key] = len(X)
            X.append((r * np.sin(th[k % N]), y, r * np.cos(th[k % N])))
        return ids[key]

    ys, rs = np.linspace(-w / 2, w / 2, ny + 1), np.linspace(ri, ro, nr + 1)
    faces = []
    for k in range(N):
        for j in range(ny):  # e_y x e_theta = -e_r: into the cavity
            faces.append([node(ro, ys[j], k), node(ro, ys[j + 1], k), node(ro, ys[j + 1], k + 1),
                          node(ro, ys[j], k + 1)])
        for j in range(nr):
            faces.append([node(rs[j], -w / 2, k), node(rs[j + 1], -w / 2, k), node(rs[j + 1], -w / 2, k + 1),
                          node(rs[j], -w / 2, k + 1)])
            faces.append([node(rs[j], w / 2, k), node(rs[j], w / 2, k + 1), node(rs[j + 1], w / 2, k + 1),
                          node(rs[j + 1], w / 2, k)])
    exact = 0.5 * N * np.sin(2 * np.pi / N) * (ro ** 2 - ri ** 2) * w
    return np.array(X), np.array(faces, np.int64), exact


class _Body:
    """What a cavity reads of its rigid body: reference point, present position and rotation."""

    def __init__(self, ref, nodes):
        self.ref0 = np.asarray(ref, float)
        self.x = self.ref0.copy()
        self.Q = np.eye(3)
        self.nodes = nodes


def test_the_volume_of_an_open_ring_closed_by_its_rim_is_exact():
    """The ring's volume within 1e-12 of the N-gon annulus; the rim's closure is what makes it so (the
    open faces alone give the outer N-gon cylinder's volume); faces listed the other way round give a
    negative volume, and sealing refuses it."""
    X, f, exact = ring()
    c, a = np.zeros(3), np.array([0.0, 1.0, 0.0])
    u, ff = np.zeros_like(X), np.zeros((len(f), 4, 3))
    nk.pressure_forces(f, X, u, np.ones(len(f)), ff)  # the unit pressure's nodal forces
    open_ = enclosed_volume_flux(f, X, u, c, a, ff)  # the open faces' part
    Vc, rim = closure_volume(f, X, c, a)
    assert abs(open_ + Vc - exact) < 1e-12 * exact
    outer = 0.5 * 24 * np.sin(2 * np.pi / 24) * 0.35 ** 2 * 0.2
    assert abs(open_ - outer) < 1e-12 and Vc < -0.4 * exact  # negative control: no closure, 48 % more
    assert np.allclose(np.hypot(X[rim, 0], X[rim, 2]), 0.2)
    body = _Body([0, 0, 0], rim)
    cav = Cavity("air", f[:, ::-1], X, body=body)
    assert cav.volume(X, np.zeros_like(X)) == pytest.approx(-exact, rel=1e-12)


def test_the_volume_follows_the_body_through_a_rigid_motion():
    """Wheel and ring moved as one rigid body (a 0.7 rad roll about the axis, a tilt of 0.3 rad and a
    translation): the volume stays within 1e-12; a cavity whose axis did not follow (the body's rotation
    left at the reference) reads a different volume (negative control)."""
    X, f, exact = ring()
    ref = np.array([0.1, 0.05, -0.2])
    Xs = X + ref
    body = _Body(ref, np.arange(len(X)))
    cav = Cavity("air", f, Xs, body=body)
    Q = rotation(np.array([0.3, 0.0, 0.0])) @ rotation(np.array([0.0, 0.7, 0.0]))
    shift = np.array([0.4, -0.1, 0.25])
    u = (Xs - ref) @ Q.T + ref + shift - Xs
    body.x, body.Q = ref + shift, Q
    assert cav.volume(Xs, u) == pytest.approx(exact, rel=1e-12)
    body.Q = np.eye(3)
    assert abs(cav.volume(Xs, u) / exact - 1.0) > 0.01


def _gas_block(exponent=1.0, seal=True) -> dict:
    """The test block (30 x 30 x 20 mm, 3 x 3 x 2 elements) of a linear elastic material with nu = 0,
    its own six faces the cavity (normals out of it), sealed at atmospheric pressure and pressed 2 mm by
    its top face on rollers, then held by dynamic relaxation."""
    case = block_case(material={"law": "linear_elastic", "density": 1000.0, "E": 1.0e6, "nu": 0.0})
    case["surfaces"] = {k: {"from": k} for k in ("xmin", "xmax", "ymin", "ymax", "zmin", "zmax")}
    case["cavity"] = [{"name": "gas", "surfaces": list(case["surfaces"]), "normals": "out_of_cavity",
                       "exponent": exponent}]
    press, hold = case["stage"]
    hold.update(kind="quasi_static", duration_s=0.03, bc=copy.deepcopy(press["bc"]),
                relaxation={"ke_ratio": 1e-9, "residual": 1e-4})
    del hold["bc"][-1]["amplitude"]  # the unit amplitude: the press held
    if seal:
        for st in (press, hold):
            st["cavity"] = [{"name": "gas", "seal_pa": 0.0}]
    for st in (press, hold):
        st["output"] = {"reaction_sets": ["top"], "history_points": 20, "field_frames": 1}
    return case


@pytest.mark.parametrize("exponent", [1.0, 1.4])
def test_the_sealed_gas_pushes_on_the_block_as_its_volume_says(tmp_path, one_thread, exponent):
    """Pressed 10 %, the block stays a prism: its volume is the top face's present area times 18 mm
    [0.1 %] (widened by the gas by about p/E), and the gas's gauge pressure is p_atm ((V_s / V)^n - 1) of
    that volume [1 %] (9.4 kPa at n = 1, 13 kPa at 1.4); with nu = 0
    the elastic force on the top face does not depend on the lateral stretch, so the top reaction with
    the gas minus that without is the gas's force on the face, p times its present area [1 %]; the
    energy balance closes [1e-3]. The run without the cavity sealed has no gas force (negative control)."""
    out = {}
    for seal in (True, False):
        run = tmp_path / f"seal{int(seal)}"
        r = StageRunner(load_case(write_case(tmp_path / f"b{int(seal)}.toml", _gas_block(exponent, seal))), run,
                        progress=False)
        r.run()
        h = read_history(run / "stages" / "release" / "history.h5")
        x = r.model.X + r.solver.state.u
        top = r.model.surfaces["zmax"]
        d1, d2 = x[top[:, 2]] - x[top[:, 0]], x[top[:, 3]] - x[top[:, 1]]
        area = 0.5 * np.abs(np.cross(d1, d2)[:, 2]).sum()
        out[seal] = (h, area)
    (h, area), (h0, _) = out[True], out[False]
    V, p = h["cavity_gas_V_m3"][-1], h["cavity_gas_p_pa"][-1]
    V0 = 0.03 * 0.03 * 0.02
    assert V == pytest.approx(area * 0.018, rel=1e-3)  # a prism: the faces' volume is the geometry's
    assert p == pytest.approx(P_ATM * ((V0 / (area * 0.018)) ** exponent - 1.0), rel=0.01)  # the gas law
    dR = h["RF_top_z"][-1] - h0["RF_top_z"][-1]
    print(f"n = {exponent}: V/V0 = {V / V0:.4f}, p = {p:.1f} Pa, reaction difference {dR:.4f} N against "
          f"p A = {p * area:.4f} N ({-dR / (p * area) - 1:+.2e})")
    assert dR == pytest.approx(-p * area, rel=0.01)
    assert "cavity_gas_p_pa" not in h0 or abs(h0["cavity_gas_p_pa"]).max() == 0.0
    assert np.abs(h["energy_error"][len(h["energy_error"]) // 2:]).max() < 1e-3


def test_resume_gives_the_same_gas_state_bitwise(tmp_path, one_thread):
    """Interrupted in the press and in the hold and resumed: the same end states and histories."""
    case = load_case(write_case(tmp_path / "b.toml", _gas_block()))
    ref, run = tmp_path / "ref", tmp_path / "run"
    StageRunner(case, ref, progress=False).run()
    from fesnow.run.stages import RunInterrupted
    with pytest.raises(RunInterrupted):
        StageRunner(case, run, progress=False).run(stop_after_steps=100)
    while True:
        try:
            StageRunner(case, run, progress=False).run(resume=True, stop_after_steps=300)
            break
        except RunInterrupted:
            continue
    assert_same_run(ref, run)


@pytest.mark.parametrize("edit,key", [
    (lambda c: c["cavity"][0].update(surfaces=["zmax"]), r"cavity\[0\]\.surfaces = \['zmax'\]: a rim of the open"),
    (lambda c: c["cavity"][0].update(surfaces=["zmax"], axis=[0, 0, 1]), r"cavity\[0\]\.surfaces = \['zmax'\]: the "
                                                                          r"surfaces are open along 1 rims"),
    (lambda c: c["cavity"][0].update(surfaces=["zmax", "zmin"], axis=[0, 0, 1]), r"cavity\[0\]\.surfaces = "
                                                                                  r".*name the rigid body"),
    (lambda c: c["cavity"][0].update(surfaces=["top"]), r"cavity\[0\]\.surfaces: 'top' is not a mesh surface"),
    (lambda c: c["cavity"][0].update(body="rim"), r"cavity\[0\]\.body = 'rim': not a \[\[rigid_body\]\]"),
    (lambda c: c["cavity"][0].update(exponent=2.0), r"cavity\[0\]\.exponent"),
    (lambda c: c["stage"][0]["cavity"][0].update(name="air"), r"stage\[0\]\.cavity\[0\]\.name = 'air': not a"),
    (lambda c: c["stage"][0].update(pressure=[{"surface": "zmax", "value_pa": 1e3}]),
     r"stage\[0\]\.pressure\[0\]\.surface = 'zmax': a surface of cavity 'gas'"),
])
def test_bad_cavity_input_names_the_key(tmp_path, edit, key):
    case = _gas_block()
    edit(case)
    with pytest.raises(CaseError, match=key):
        StageRunner(load_case(write_case(tmp_path / "b.toml", case)), tmp_path / "r", progress=False)


def test_inward_normals_are_refused_when_sealed(tmp_path):
    """The block's faces declared into the cavity (they point out of it): a negative volume, refused."""
    case = _gas_block()
    case["cavity"][0]["normals"] = "into_cavity"
    with pytest.raises(CaseError, match="enclosed volume is -"):
        StageRunner(load_case(write_case(tmp_path / "b.toml", case)), tmp_path / "r", progress=False).run()


def test_the_tire_cavity_is_the_revolved_section_of_its_liner():
    """The coarse tire's air (cases/tire_on_snow_cavity.toml: the inner liner, open at the rim seats and
    where the side walls meet the bead tops, closed by the wheel): its volume as meshed equals the liner's
    cross-section at theta = 0 revolved through the mesh's N segments, (N/2) sin(2 pi/N) x the
    section's integral of 2 r dr dy (Green's theorem on the section polygon) [1e-9]; the closure is the
    three rigid bands (rim well, two bead-top strips) (negative control: the liner alone reads 45 % more)."""
    from fesnow.build.interactions import build_interactions
    from fesnow.build.model import build_model
    case = load_case(Path(__file__).parents[1] / "cases" / "tire_on_snow_cavity.toml")
    model = build_model(case)
    cav = build_interactions(case, model).cavities[0]
    X = model.X
    V = cav.volume(X, np.zeros_like(X))
    nodes = np.unique(model.surfaces["inner_liner"])
    sec = nodes[(np.abs(X[nodes, 0]) < 1e-9) & (X[nodes, 2] > 0)]
    r, y = X[sec, 2], X[sec, 1]
    order = np.argsort(np.arctan2(y, r - 0.29))  # star-shaped about the section's middle
    r, y = r[order], y[order]
    green = abs(float(np.sum((r ** 2 + r * np.roll(r, -1) + np.roll(r, -1) ** 2) / 3.0 * (np.roll(y, -1) - y))))
    N = np.unique(np.round(np.arctan2(X[nodes, 0], X[nodes, 2]), 9)).size  # the mesh's segments
    assert V == pytest.approx(0.5 * N * np.sin(2 * np.pi / N) * green, rel=1e-9)
    assert 0.03 < V < 0.05 and cav.V_closure < -0.3 * V
    print(f"tire cavity {V * 1e3:.3f} L as meshed ({N} segments), closure {cav.V_closure * 1e3:.3f} L")


def test_the_gas_law_effect_seals_the_cavity_at_its_ambient_pressure(tmp_path):
    """inflation_gas_law on the sealed-cavity tire: filled at +20 °C, run at -10 °C, the inflation ramp's
    221 kPa and the seal's become (221 + 101.325) x 263.15/293.15 - 101.325 = 188.0 kPa; without the
    effect both stay 221 kPa (negative control)."""
    base = Path(__file__).parents[1] / "cases" / "tire_on_snow_cavity.toml"
    f = tmp_path / "c.toml"
    f.write_text(f'extends = "{base}"\n[environment]\ntemperature_c = -10.0\n'
                 '[effects.inflation_gas_law]\nfill_above_ambient_K = 30.0\n')
    want = (221e3 + P_ATM) * 263.15 / 293.15 - P_ATM
    for case, p in ((load_case(f), want), (load_case(base), 221e3)):
        st = {s["name"]: s for s in case.stages}
        assert st["inflate"]["pressure"][0]["value_pa"] == pytest.approx(p, rel=1e-12)
        assert st["inflate"]["cavity"] == [] and st["seat"]["cavity"] == []
        for name in ("load", "free_roll", "compaction", "roll_retracted"):
            assert st[name]["cavity"] == [{"name": "air", "seal_pa": pytest.approx(p, rel=1e-12)}]
            assert st[name]["pressure"] == []


def test_the_gas_law_effect_can_close_the_cavity_itself(tmp_path):
    """inflation_gas_law with closed_cavity = true on the plain tire: a [[cavity]] 'inflation_air' on the
    inner liner closed by the wheel; the inflation ramp stays prescribed (it has an amplitude), every later
    stage seals the air at the ambient-temperature pressure instead of prescribing it; the built model
    has the cavity. A bad closed_cavity value is refused with the key."""
    base = Path(__file__).parents[1] / "cases" / "tire_on_snow_plain.toml"
    f = tmp_path / "c.toml"
    text = (f'extends = "{base}"\n[environment]\ntemperature_c = -10.0\n'
            '[effects.inflation_gas_law]\nfill_above_ambient_K = 30.0\nclosed_cavity = true\ncavity_exponent = 1.4\n')
    f.write_text(text)
    case = load_case(f)
    want = (221e3 + P_ATM) * 263.15 / 293.15 - P_ATM
    assert case.data["cavity"] == [{"name": "inflation_air", "surfaces": ["inner_liner"], "body": "wheel",
                                    "exponent": 1.4, "p_atm_pa": P_ATM, "normals": "into_cavity",
                                    "axis": [0.0, 1.0, 0.0]}]
    st = {s["name"]: s for s in case.stages}
    assert st["inflate"]["cavity"] == [] and st["inflate"]["pressure"][0]["value_pa"] == pytest.approx(want)
    for name in ("load", "free_roll", "compaction", "roll_retracted"):
        assert st[name]["pressure"] == []
        assert st[name]["cavity"] == [{"name": "inflation_air", "seal_pa": pytest.approx(want, rel=1e-12)}]
    f.write_text(text.replace("closed_cavity = true", 'closed_cavity = "yes"'))
    with pytest.raises(CaseError, match=r"effects\.inflation_gas_law\.closed_cavity = 'yes'"):
        load_case(f)
