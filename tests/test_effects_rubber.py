"""The rubber effect of the registry (docs/effects.md, "Rubber viscoelasticity"): rubber_viscoelasticity,
a finite-strain Prony series on the hyperelastic laws (materials/hyperelastic_prony.py). Off: strength 0
leaves the case unchanged and an empty series is bitwise the elastic law; on: stress relaxation at held
shear against G(t) = G0 (1 - g (1 - exp(-t/tau))), the loss per cycle of a sinusoidal shear against
pi G'' gamma0^2, the energy balance of a sheared block. Tolerances are in the assert messages."""
from __future__ import annotations

import copy
import math

import numpy as np
import pytest

from conftest import block_case

from fesnow.effects import apply_effects
from fesnow.errors import CaseError
from fesnow.materials.base import WORK_SIZE, MaterialError
from fesnow.materials.dispatch import material_update
from fesnow.materials.registry import get_law

TREAD = {"law": "mooney_rivlin", "preset": "tread"}
G_, TAU = 0.3, 0.01


def _raw(effects_table=None, parts=None):
    raw = {"materials": {"tread": dict(TREAD), "side": {"law": "neo_hookean", "preset": "side_wall"},
                         "snow": {"law": "drucker_prager_cap", "preset": "thesis_fresh_snow"}}}
    if parts is not None:
        raw["part"] = parts
    if effects_table is not None:
        raw["effects"] = effects_table
    return raw


class Point:
    """One material point of a law driven by a prescribed F (history double-buffered)."""

    def __init__(self, law_name, params):
        self.law = get_law(law_name)
        self.p = self.law.resolve(params)
        self.props = self.law.pack(self.p)
        self.K, self.G = self.law.moduli(self.p)
        self.ho = self.law.history_init(self.props) if self.law.history else np.zeros(1)
        self.hn = self.ho.copy()
        self.sig, self.w = np.zeros(6), np.zeros(WORK_SIZE)
        self.F = np.eye(3)

    def step(self, F, dt):
        c = material_update(self.law.law_id, self.props, self.F, F, dt, self.ho, self.hn, self.sig, self.w)
        assert c > 0
        self.ho, self.hn = self.hn, self.ho
        self.F = F.copy()
        return self.sig.copy()


def _shear(gam):
    F = np.eye(3)
    F[0, 1] = gam
    return F


# --- off -----------------------------------------------------------------------------------------
def test_strength_zero_or_no_table_leaves_the_case_unchanged():
    base = _raw()
    for t in (None, {"rubber_viscoelasticity": {"g": 0.0}},
              {"rubber_viscoelasticity": {"g": 0.0, "tau_s": 1.0, "materials": ["tread"]}}):
        out, active = apply_effects(copy.deepcopy(_raw(t)))
        assert out == base and active == {}, t


@pytest.mark.parametrize("law,params", [("mooney_rivlin", {"preset": "tread"}),
                                        ("neo_hookean", {"preset": "side_wall"}),
                                        ("yeoh", {"density": 900.0, "C10": 4e5, "C20": -2e4, "C30": 3e3,
                                                  "D1": 3e-8, "D2": 1e-8})])
def test_empty_series_is_bitwise_the_elastic_law(law, params):
    rng = np.random.default_rng(3)
    a, b = Point(law, params), Point(f"{law}_prony", params)
    assert b.p["prony_g"] == b.p["prony_g2"] == b.p["prony_g3"] == 0.0
    for _ in range(20):
        F = np.eye(3) + 0.3 * rng.standard_normal((3, 3))
        if np.linalg.det(F) < 0.2:
            continue
        sa, sb = a.step(F, 1e-3), b.step(F, 1e-3)
        assert np.array_equal(sa, sb), (sa, sb)


# --- the case transform ------------------------------------------------------------------------
def test_effect_sets_the_prony_twin_on_the_rubber_materials():
    out, active = apply_effects(_raw({"rubber_viscoelasticity": {}}))
    assert active == {"rubber_viscoelasticity": {"g": 0.3, "tau_s": 0.01}}
    m = out["materials"]
    assert m["tread"] == {"law": "mooney_rivlin_prony", "preset": "tread", "prony_g": 0.3, "prony_tau_s": 0.01}
    assert m["side"]["law"] == "neo_hookean_prony" and m["snow"] == _raw()["materials"]["snow"]
    out, _ = apply_effects(_raw({"rubber_viscoelasticity": {"g": 0.2, "tau_s": 1.0, "materials": ["side"]}}))
    assert out["materials"]["tread"] == TREAD
    # a material with a series already gets the term in its next slot
    raw = _raw({"rubber_viscoelasticity": {"g": 0.2, "materials": ["tread"]}})
    raw["materials"]["tread"] = {**TREAD, "law": "mooney_rivlin_prony", "prony_g": 0.1, "prony_tau_s": 1.0}
    out, _ = apply_effects(raw)
    assert out["materials"]["tread"]["prony_g2"] == 0.2 and out["materials"]["tread"]["prony_tau2_s"] == 0.01


@pytest.mark.parametrize("table,match", [
    ({"g": 0.95}, r"effects\.rubber_viscoelasticity\.g"),
    ({"g": 0.3, "tau_s": 0.0}, r"effects\.rubber_viscoelasticity\.tau_s"),
    ({"g": 0.3, "materials": ["snow"]}, r"materials: 'snow' has law 'drucker_prager_cap'"),
    ({"g": 0.3, "materials": ["tred"]}, r"'tred' is not a \[materials\] entry"),
    ({"g": 0.3, "tau": 1.0}, r"effects\.rubber_viscoelasticity\.tau: unknown key"),
])
def test_bad_tables_are_refused_with_the_key_named(table, match):
    with pytest.raises(CaseError, match=match):
        apply_effects(_raw({"rubber_viscoelasticity": table}))


def test_shell_parts_take_the_series():
    """A shell part of a targeted material gets the Prony twin like a solid one (its thickness points keep
    the history); materials = [...] still limits the effect to the named ones."""
    parts = [{"name": "carcass", "material": "side", "formulation": "S4R", "section": {"thickness_m": 0.01}}]
    out, _ = apply_effects(_raw({"rubber_viscoelasticity": {"g": 0.3}}, parts=parts))
    assert out["materials"]["side"]["law"] == "neo_hookean_prony" and out["materials"]["side"]["prony_g"] == 0.3
    out, _ = apply_effects(_raw({"rubber_viscoelasticity": {"g": 0.3, "materials": ["tread"]}}, parts=parts))
    assert out["materials"]["side"]["law"] == "neo_hookean"


def _shell_shear(law, params, gam0=0.01, T=2e-3, dt=1e-4, t_end=0.04):
    """N12 (N/m) of one square S4R element (20 mm, 5 mm thick, 3 points) under in-plane simple shear
    u_x = gamma(t) y, gamma ramped linearly to gam0 over T and then held; the kernel driven directly."""
    from shell_support import shell_model

    from fesnow.explicit.solver import Solver
    X = [[0.0, 0.0, 0.0], [0.02, 0.0, 0.0], [0.02, 0.02, 0.0], [0.0, 0.02, 0.0]]
    model, blk = shell_model(X, [[0, 1, 2, 3]], law=law, params=params, thickness=0.005, points=3)
    st = Solver(model).state
    bs = st.blocks[0]
    t, n12, buf = [], [], 0
    for n in range(1, int(round(t_end / dt)) + 1):
        st.u[:, 0] = gam0 * min(n * dt / T, 1.0) * model.X[:, 1]
        blk.compute(bs, model.X, st.u, st.v, buf, dt, 0.0, 0.0)
        buf = 1 - buf
        t.append(n * dt)
        n12.append(bs["res"][0, 2])
    return np.array(t), np.array(n12)


def test_a_sheared_shell_relaxes_as_the_series():
    """In-plane simple shear of a side-wall rubber shell (Mooney-Rivlin, h = 5 mm), a 2 ms ramp to 1 % and
    held: with the series (g 0.3, tau 10 ms) N12(t) follows the ramp response of G(t) = G0 (1 - g (1 -
    exp(-t/tau))), N12 = G0 gam0 h [(1 - g) + g (tau/T)(exp(-(t - T)/tau) - exp(-t/tau))] for t >= T,
    within 0.5 % of G0 gam0 h; negative control: the elastic law holds N12 = G0 gam0 h (0.1 %) and so
    misses the relaxation by far more than that."""
    side = {"preset": "side_wall"}
    h, gam0, T = 0.005, 0.01, 2e-3
    G0 = 2.0 * (23_720.0 + 297_650.0)  # thesis Table 3.2, side wall: 2 (C10 + C01)
    t, n_el = _shell_shear("mooney_rivlin", side)
    t, n_ve = _shell_shear("mooney_rivlin_prony", {**side, "prony_g": G_, "prony_tau_s": TAU})
    held = t >= T - 1e-12
    ref = G0 * gam0 * h * ((1 - G_) + G_ * (TAU / T) * (np.exp(-(t - T) / TAU) - np.exp(-t / TAU)))
    scale = G0 * gam0 * h
    assert np.abs(n_el[held] / scale - 1.0).max() < 1e-3, "elastic shell: N12 = G0 gamma h"
    err = np.abs(n_ve[held] - ref[held]).max() / scale
    assert err < 5e-3, f"viscoelastic shell against the ramp response of G(t): {err:.2e} of G0 gamma h"
    assert n_ve[-1] / scale == pytest.approx(1.0 - G_ * (1.0 - (TAU / T) * (np.exp(-(t[-1] - T) / TAU)
                                                                            - np.exp(-t[-1] / TAU))), abs=5e-3)
    assert np.abs(n_el[held] - ref[held]).max() / scale > 0.2  # the control misses the relaxation


@pytest.mark.parametrize("params,match", [
    ({"prony_g": 0.6, "prony_tau_s": 1.0, "prony_g2": 0.5, "prony_tau2_s": 1.0}, "sum to < 1"),
    ({"prony_g": 0.3}, "prony_tau_s"),
    ({"prony_g": -0.1, "prony_tau_s": 1.0}, "prony_g"),
])
def test_series_parameters_are_checked_with_the_key_named(params, match):
    with pytest.raises(MaterialError, match=match):
        get_law("mooney_rivlin_prony").resolve({"preset": "tread", **params}, where="materials.tread")


# --- on: relaxation ----------------------------------------------------------------------------
def test_stress_relaxes_at_held_shear_as_the_prony_modulus():
    """Shear gamma = 1e-3 applied in 1e-9 s and held 5 tau (dt = tau/100): sigma12/(G0 gamma) follows
    1 - g (1 - exp(-t/tau)) within 1 % (measured 1.5e-8 relative); the elastic law does not relax."""
    gam, dt = 1e-3, TAU / 100
    visco = Point("mooney_rivlin_prony", {"preset": "tread", "prony_g": G_, "prony_tau_s": TAU})
    elastic = Point("mooney_rivlin", {"preset": "tread"})
    F = _shear(gam)
    s0v, s0e = visco.step(F, 1e-9)[3], elastic.step(F, 1e-9)[3]
    assert abs(s0v / (visco.G * gam) - 1.0) < 1e-3
    worst = 0.0
    for n in range(1, 501):
        sv, se = visco.step(F, dt)[3], elastic.step(F, dt)[3]
        t = n * dt
        exact = 1.0 - G_ * (1.0 - math.exp(-t / TAU))
        worst = max(worst, abs(sv / s0v / exact - 1.0))
        assert se == s0e  # negative control: no relaxation
    assert worst < 0.01, f"relaxation error {worst:.2e} (limit 1e-2)"
    assert abs(sv / s0v - (1 - G_)) < 0.01 * (1 - G_)  # near the long-term modulus


def test_two_term_series_relaxes_as_its_sum():
    """Two terms (0.2, 1 ms) and (0.3, 10 ms) at held uniaxial stretch 1.001 (isochoric part): the
    deviatoric stress s11 - s22 follows 1 - sum g_i (1 - exp(-t/tau_i)) within 1 % (measured 1.2e-8)."""
    p = Point("neo_hookean_prony", {"preset": "tread", "prony_g": 0.2, "prony_tau_s": 1e-3,
                                    "prony_g2": 0.3, "prony_tau2_s": 1e-2})
    lam = 1.001
    F = np.diag([lam, lam ** -0.5, lam ** -0.5])
    s = p.step(F, 1e-10)
    d0 = s[0] - s[1]
    worst = 0.0
    for n in range(1, 401):
        s = p.step(F, 1e-4)
        t = n * 1e-4
        exact = 1.0 - 0.2 * (1 - math.exp(-t / 1e-3)) - 0.3 * (1 - math.exp(-t / 1e-2))
        worst = max(worst, abs((s[0] - s[1]) / d0 / exact - 1.0))
    assert worst < 0.01, f"two-term relaxation error {worst:.2e}"


def test_loss_per_cycle_is_pi_G2_gamma0_squared():
    """Sinusoidal shear gamma0 = 1e-3 at omega tau = 1, 4 cycles, 2000 steps per cycle: the loop area of
    the last cycle, the integral of sigma12 dgamma, equals pi G'' gamma0^2 with
    G'' = G0 g omega tau / (1 + (omega tau)^2) within 5 % (measured 2e-6 relative); the elastic law
    dissipates nothing (below 1e-6 of it)."""
    gam0, omega = 1e-3, 1.0 / TAU
    T = 2 * math.pi / omega
    nper = 2000
    dt = T / nper
    out = {}
    for name, law, params in (("visco", "mooney_rivlin_prony", {"preset": "tread", "prony_g": G_, "prony_tau_s": TAU}),
                              ("elastic", "mooney_rivlin", {"preset": "tread"})):
        p = Point(law, params)
        s_prev, g_prev, loop = 0.0, 0.0, 0.0
        for n in range(1, 4 * nper + 1):
            g = gam0 * math.sin(omega * n * dt)
            s = p.step(_shear(g), dt)[3]
            if n > 3 * nper:
                loop += 0.5 * (s + s_prev) * (g - g_prev)
            s_prev, g_prev = s, g
        out[name] = (loop, p.G)
    loop, G0 = out["visco"]
    exact = math.pi * G0 * G_ * 0.5 * gam0 ** 2  # omega tau = 1: G'' = G0 g / 2
    assert abs(loop / exact - 1.0) < 0.05, f"loss per cycle {loop:.6e} against {exact:.6e}"
    assert abs(out["elastic"][0]) < 1e-6 * exact


# --- the block -------------------------------------------------------------------------------------
def _shear_block(effect=None):
    """The test block (3 x 3 x 2 C3D8R, 30 x 30 x 10 mm of tread), bottom fixed, the top sheared in x
    by 0.1 mm sin(omega t) (gamma0 = 1 %) with omega tau = 1 for two periods, the top held in y, z."""
    T = 2 * math.pi * TAU
    ts = np.linspace(0.0, 2 * T, 81)
    stages = [{"name": "shear", "kind": "dynamic", "duration_s": 2 * T,
               "bc": [{"set": "bottom", "dof": d, "type": "fixed"} for d in ("x", "y", "z")]
               + [{"set": "top", "dof": d, "type": "fixed"} for d in ("y", "z")]
               + [{"set": "top", "dof": "x", "type": "displacement", "value": 1e-4, "amplitude": "sine"}],
               "output": {"reaction_sets": ["top"], "displacement_sets": ["top"], "history_points": 40,
                          "field_frames": 1}}]
    raw = block_case(divisions=(3, 3, 2), size=(0.03, 0.03, 0.01), stages=stages)
    raw["amplitudes"] = {"sine": {"type": "table", "time_s": ts.tolist(),
                                  "value": np.sin(2 * np.pi * ts / T).tolist()}}
    if effect:
        raw["effects"] = effect
    return raw


def test_block_energy_balance_closes_with_the_dissipation(tmp_path):
    """Two cycles of sinusoidal shear of the block with and without the series (g = 0.3, omega tau = 1):
    the energy balance residual W_ext + E0 - (E_int + E_hg + E_visc + E_damp + E_contact + E_kin) stays
    below 1e-3 of the peak external work at every output row (measured 3.3e-4 elastic, 1.4e-4 visco); the
    net work of the elastic block over the second cycle is nil, that of the viscoelastic block (its
    dissipation) equals the loop pi k U0^2 g omega tau / (1 + (omega tau)^2) of the block's own elastic
    stiffness k = 2 E_int / U^2 within 5 % (measured -0.4 %)."""
    from fesnow.build import validate_case
    from fesnow.io.history import read_history
    from fesnow.run.stages import StageRunner
    out = {}
    for name, eff in (("elastic", None), ("visco", {"rubber_viscoelasticity": {"g": G_, "tau_s": TAU}})):
        raw = _shear_block(eff)
        raw["solver"] = {"energy_error_limit": 1.0}  # the elastic block's relative error at U = 0 is 0/0
        runner = StageRunner(validate_case(raw, tmp_path / f"{name}.toml"), tmp_path / name, progress=False)
        runner.run()
        h = {k: np.asarray(v) for k, v in read_history(tmp_path / name / "stages" / "shear" / "history.h5").items()}
        resid = h["W_ext"] + h["E0"] - (h["E_int"] + h["E_hg"] + h["E_visc"] + h["E_damp"] + h["E_contact"]
                                        + h["E_kin"])
        err = np.abs(resid).max() / h["W_ext"].max()
        assert err < 1e-3, f"{name}: energy balance residual {err:.2e} of the peak work (limit 1e-3)"
        out[name] = h
    T = 2 * math.pi * TAU
    e, v = out["elastic"], out["visco"]
    iT, i2T = (int(np.argmin(np.abs(e["time"] - t))) for t in (T, 2 * T))
    k = int(np.argmax(np.abs(e["U_top_x"])))
    stiff = 2.0 * e["E_int"][k] / e["U_top_x"][k] ** 2
    loop = math.pi * stiff * 1e-4 ** 2 * G_ * 0.5
    assert abs(e["W_ext"][i2T] - e["W_ext"][iT]) < 0.01 * loop
    diss = v["W_ext"][i2T] - v["W_ext"][iT]
    assert abs(diss / loop - 1.0) < 0.05, f"dissipation per cycle {diss:.4e} J against {loop:.4e} J"
