"""The effect registry (fesnow.effects, docs/effects.md): the table ``fesnow effects list`` prints, the
case transform (strength 0 or no table: the case is unchanged; ranges and targets checked with the key
named) and the friction effects against the closed form of a block sliding down an incline,
a = g (sin theta - mu cos theta), with mu from the effect's law at the block's speed and pressure; the
negative control is the same block with the effect off (Coulomb's rate)."""
from __future__ import annotations

import copy
import json

import numpy as np
import pytest

from _contact_models import options
from conftest import block_case
from test_contact import _incline

from fesnow.cli import main
from fesnow.contact.friction import resolve_friction
from fesnow.effects import apply_effects, effects
from fesnow.effects.friction_temperature import factor
from fesnow.errors import CaseError

G = 9.81
MU0 = 0.3
FRICTION_EFFECTS = ("friction_velocity", "friction_pressure", "friction_temperature")


def test_registry_lists_every_effect_with_its_strength_and_channels(capsys):
    reg = effects()
    assert set(FRICTION_EFFECTS) <= set(reg)
    for e in reg.values():
        assert e.strength.lo <= e.strength.default <= e.strength.hi and e.strength.unit and e.sets and e.channels
    assert main(["effects", "list", "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)
    assert [r["name"] for r in rows] == list(reg)


def _raw(effects_table=None, temperature=None):
    raw = {"contact": [{"name": "blk", "slave": "a", "master": "b", "friction": {"preset": "tire_snow"}},
                       {"name": "road", "slave": "a", "master": "c", "friction": {"law": "coulomb", "mu": 0.5}}]}
    if effects_table is not None:
        raw["effects"] = effects_table
    if temperature is not None:
        raw["environment"] = {"temperature_c": temperature}
    return raw


def test_strength_zero_or_no_table_leaves_the_case_unchanged():
    base = _raw()
    for t in (None, {"friction_pressure": {"n": 0.0}}, {"friction_velocity": {"drop": 0.0, "v_c_mps": 2.0}}):
        raw = _raw(t)
        out, active = apply_effects(copy.deepcopy(raw))
        assert out == base and active == {}


def test_effect_tables_are_checked_with_the_key_named():
    with pytest.raises(CaseError, match=r"effects\.friction_pressur: unknown effect.*did you mean 'friction_pressure'"):
        apply_effects(_raw({"friction_pressur": {"n": 0.3}}))
    with pytest.raises(CaseError, match=r"effects\.friction_pressure\.n = 1\.5: outside the documented range"):
        apply_effects(_raw({"friction_pressure": {"n": 1.5}}))
    with pytest.raises(CaseError, match=r"effects\.friction_velocity\.pairs: 'tread' is not a \[\[contact\]\] pair"):
        apply_effects(_raw({"friction_velocity": {"pairs": ["tread"]}}))
    with pytest.raises(CaseError, match=r"effects\.friction_temperature: needs \[environment\] temperature_c"):
        apply_effects(_raw({"friction_temperature": {"per_10K": 0.1}}))
    with pytest.raises(CaseError, match=r"effects\.friction_velocity\.speed: unknown key"):
        apply_effects(_raw({"friction_velocity": {"speed": 1.0}}))
    for name in FRICTION_EFFECTS:  # nothing to act on: refused (a diagnosis would test a signature of zeros)
        raw = _raw({name: {}})
        raw.pop("contact")
        raw.setdefault("environment", {"temperature_c": -5.0})
        with pytest.raises(CaseError, match=rf"effects\.{name}: the case has no \[\[contact\]\] pair"):
            apply_effects(raw)


def test_effects_compose_on_one_pair_and_leave_the_others():
    raw, active = apply_effects(_raw({"friction_velocity": {"drop": 0.5, "pairs": ["blk"]},
                                      "friction_pressure": {"n": 0.2, "pairs": ["blk"]},
                                      "friction_temperature": {"per_10K": 0.2, "pairs": ["blk"]}}, temperature=0.0))
    assert set(active) == set(FRICTION_EFFECTS)
    f = raw["contact"][0]["friction"]
    assert f == {"law": "general", "preset": "tire_snow", "mu_k_ratio": 0.5, "v_c_mps": 0.5,
                 "pressure_exponent": 0.2, "p_ref_pa": 1e5, "mu_min": 0.05, "temperature_factor": pytest.approx(0.8)}
    assert raw["contact"][1]["friction"] == {"law": "coulomb", "mu": 0.5}
    lid, fp, desc = resolve_friction(f, "f")
    assert desc["mu_s"] == MU0 and fp[1] == pytest.approx(0.5 * MU0)


def test_general_law_with_neutral_parameters_is_coulomb_exactly():
    from fesnow.contact.friction import friction_mu
    lid_c, fp_c, _ = resolve_friction({"preset": "tire_snow"}, "f")
    lid_g, fp_g, _ = resolve_friction({"law": "general", "preset": "tire_snow"}, "f")
    for v, p in ((0.0, 0.0), (3.0, 2e5), (0.01, 1e7)):
        assert friction_mu(lid_g, fp_g, v, p) == friction_mu(lid_c, fp_c, v, p) == MU0


def test_temperature_factor_against_the_linear_law():
    p = {"per_10K": 0.1, "reference_temperature_c": -10.0, "min_factor": 0.2}
    assert factor(-10.0, p) == 1.0 and factor(0.0, p) == pytest.approx(0.9) and factor(-30.0, p) == pytest.approx(1.2)
    assert factor(60.0, {**p, "per_10K": 0.5}) == 0.2  # the floor


def _slide(friction: dict, ratio=2.0, t_end=0.2):
    """The incline block of tests/test_contact.py (0.1 x 0.1 x 0.05 m, 1000 kg/m^3) with ``friction``,
    gravity tilted by theta = atan(ratio mu0), ramped in 0.02 s; returns (time, mean velocity along the
    slope, theta)."""
    law = friction.pop("law")
    opts = options(friction["mu"]) if law == "coulomb" else options(law=law, friction=friction)
    t, v, _, _, th = _incline(ratio, MU0, t_end, opts=opts, ramp_s=0.02)
    return t, v, th


def _friction(effects_table, temperature=None):
    raw, _ = apply_effects(_raw(effects_table, temperature))
    return resolve_friction(raw["contact"][0]["friction"], "f")[2]


def _mu_from_acceleration(t, v, th, t0=0.05):
    sel = t > t0
    a = np.gradient(v[sel], t[sel])
    return (np.sin(th) - a / G) / np.cos(th), v[sel]


def test_coulomb_block_is_the_negative_control():
    t, v, th = _slide({"law": "coulomb", "mu": MU0})
    mu, _ = _mu_from_acceleration(t, v, th)
    assert np.median(mu) == pytest.approx(MU0, rel=0.02)


def test_friction_velocity_block_follows_the_decay_law():
    """drop 0.5, v_c 0.2 m/s: the friction coefficient read from the block's acceleration follows
    mu_k + (mu_s - mu_k) exp(-v/v_c) within 0.01 over the slide (Coulomb would stay at 0.3)."""
    fr = _friction({"friction_velocity": {"drop": 0.5, "v_c_mps": 0.2, "pairs": ["blk"]}})
    t, v, th = _slide(dict(fr))
    mu, vv = _mu_from_acceleration(t, v, th)
    expect = 0.15 + 0.15 * np.exp(-vv / 0.2)
    k = len(mu) // 10  # the acceleration from a finite difference: compare the smoothed trend
    mu_s = np.convolve(mu, np.ones(k) / k, mode="valid")
    ex_s = np.convolve(expect, np.ones(k) / k, mode="valid")
    assert np.abs(mu_s - ex_s).max() < 0.01
    assert vv[-1] > 0.2 and mu_s[-1] < 0.2  # it did slide far enough for the decay to show


def test_friction_pressure_block_slides_at_the_reduced_coefficient():
    """n = 0.5 with p_ref a quarter of the block's base pressure: mu = mu0 4^-0.5 = 0.15 within 2 %."""
    p = 1000.0 * G * np.cos(np.arctan(2.0 * MU0)) * 0.05  # the block's base pressure
    fr = _friction({"friction_pressure": {"n": 0.5, "p_ref_pa": p / 4.0, "mu_min": 0.01, "pairs": ["blk"]}})
    t, v, th = _slide(dict(fr))
    mu, _ = _mu_from_acceleration(t, v, th)
    assert np.median(mu) == pytest.approx(MU0 * 0.5, rel=0.02)


def test_friction_temperature_block_at_zero_celsius():
    """per_10K 0.2, reference -10 °C, ambient 0 °C: mu = 0.8 mu0 within 2 %."""
    fr = _friction({"friction_temperature": {"per_10K": 0.2, "pairs": ["blk"]}}, temperature=0.0)
    t, v, th = _slide(dict(fr))
    mu, _ = _mu_from_acceleration(t, v, th)
    assert np.median(mu) == pytest.approx(0.8 * MU0, rel=0.02)


def test_effects_off_give_bit_identical_runs(tmp_path):
    """A case run with [effects] tables at strength 0 equals the case without them, to the bit."""
    from fesnow.build import validate_case
    from fesnow.run.stages import StageRunner
    raw = block_case()
    off = copy.deepcopy(raw)
    off["effects"] = {"friction_pressure": {"n": 0.0}}
    outs = []
    for i, r in enumerate((raw, off)):
        c = validate_case(r, tmp_path / f"c{i}.toml")
        runner = StageRunner(c, tmp_path / f"run{i}", progress=False)
        runner.run()
        outs.append(runner.solver.state.u.copy())
    np.testing.assert_array_equal(outs[0], outs[1])
