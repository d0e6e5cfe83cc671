"""Verification of the elastic and hyperelastic point kernels and of the single-point path driver.

Laws: linear_elastic (Saint Venant-Kirchhoff form), neo_hookean, mooney_rivlin, yeoh (C10, C20, C30 and
D1..D3 all nonzero). Every check states its tolerance next to the assertion.

Closed forms used (diagonal F = diag(l1, l2, l3), J = l1 l2 l3, bb_i = J^(-2/3) l_i^2, W1 = dW/dI1b,
W2 = dW/dI2b, p = dW/dJ). From sigma = (2/J) dev[(W1 + I1b W2) bbar - W2 bbar^2] + p I one gets, for any
pair (i, j) with k the third index (Ogden, Non-linear Elastic Deformations, sec. 4.3; the Abaqus Theory
Manual 4.6.1 form of the compressible laws):

    sigma_i - sigma_j = (2/J) (bb_i - bb_j) (W1 + W2 bb_k),   (sigma_1 + sigma_2 + sigma_3)/3 = p.

* uniaxial     (l2 = l3 solved): sigma11 = (2/J)(bb1 - bb2)(W1 + W2 bb2) and sigma11 = 3 p
* equibiaxial  (l1 = l2):        sigma11 = sigma22 = (2/J)(bb1 - bb3)(W1 + W2 bb1) and 2 sigma11 = 3 p
* planar       (l2 = 1):         sigma11 = (2/J)(bb1-bb3)(W1 + W2 bb2), sigma22 = (2/J)(bb2-bb3)(W1 + W2 bb1),
                                 sigma11 + sigma22 = 3 p
* simple shear (F = I + g e1 x e2, J = 1, I1b = I2b = 3 + g^2):
      sigma12 = 2 g (W1 + W2), sigma11 - sigma22 = 2 g^2 (W1 + W2), sigma22 - sigma33 = -2 g^2 W2,
      sigma11 + sigma22 + sigma33 = 0.

Saint Venant-Kirchhoff (S = lam tr(E) I + 2 mu E, sigma = F S F^T / J), with E_i = (l_i^2 - 1)/2:
* uniaxial:    S22 = 0 gives E2 = -nu E1, so l2^2 = 1 - nu (l1^2 - 1) and sigma11 = Y l1 (l1^2 - 1) / (2 l2^2)
* equibiaxial: E3 = -2 lam E1 / (lam + 2 mu), sigma11 = [lam (2 E1 + E3) + 2 mu E1] / l3
* planar:      E3 = -lam E1 / (lam + 2 mu), sigma11 = l1 [lam (E1 + E3) + 2 mu E1] / l3,
               sigma22 = lam (E1 + E3) / (l1 l3)
* simple shear: E = [[0, g/2, 0], [g/2, g^2/2, 0], [0, 0, 0]], sigma = F S F^T written out below.
"""
from __future__ import annotations

import csv
import math

import numpy as np
import pytest

from fesnow.materials import elastic, hyperelastic
from fesnow.materials.base import WORK_SIZE, MaterialError
from fesnow.materials.dispatch import material_update
from fesnow.materials.point_driver import (COLUMNS, PATHS, check_path, drive_path,
                                           run_hyperelastic_path)
from fesnow.materials.registry import LAWS, get_law

# --------------------------------------------------------------------------------------------------
# parameter sets

YEOH_PARAMS = {"density": 1150.0, "C10": 4.0e5, "C20": -2.0e4, "C30": 1.5e3,
               "D1": 4e-8, "D2": 1e-9, "D3": 1e-10}

#: (law, params) cases verified against the closed forms; ids name them
CASES = {
    "linear_elastic-bead": ("linear_elastic", {"preset": "bead"}),
    "linear_elastic-soft": ("linear_elastic", {"density": 1000.0, "E": 5e6, "nu": 0.45}),
    "neo_hookean-belt": ("neo_hookean", {"preset": "belt"}),
    "neo_hookean-tread": ("neo_hookean", {"preset": "tread"}),
    "mooney_rivlin-belt": ("mooney_rivlin", {"preset": "belt"}),
    "mooney_rivlin-side_wall": ("mooney_rivlin", {"preset": "side_wall"}),
    "mooney_rivlin-rim_strip": ("mooney_rivlin", {"preset": "rim_strip"}),
    "yeoh": ("yeoh", YEOH_PARAMS),
}
HYPER_CASES = [k for k, (law, _) in CASES.items() if law != "linear_elastic"]
ELASTIC_CASES = [k for k, (law, _) in CASES.items() if law == "linear_elastic"]

# strain ranges driven on each path: (max value, steps); compression included for uniaxial
HYPER_PATHS = [("uniaxial", 2.5, 6), ("uniaxial", 0.6, 4), ("equibiaxial", 1.8, 4),
               ("equibiaxial", 0.8, 3), ("planar", 2.2, 4), ("simple_shear", 1.5, 3),
               ("simple_shear", -0.7, 2)]
SVK_PATHS = [("uniaxial", 1.5, 4), ("uniaxial", 0.8, 3), ("equibiaxial", 1.15, 3),
             ("planar", 1.4, 3), ("simple_shear", 0.8, 3)]


def _resolved(case):
    law_name, params = CASES[case]
    law = get_law(law_name)
    p = law.resolve(params)
    return law, p, law.pack(p)


def _stress(law, props, F):
    sig = np.zeros(6)
    h = np.zeros(max(len(law.history), 1))
    c = material_update(law.law_id, props, np.eye(3), np.ascontiguousarray(F, dtype=np.float64),
                        1e-3, h, h.copy(), sig, np.zeros(WORK_SIZE))
    return sig, c


def _full(v):
    return np.array([[v[0], v[3], v[5]], [v[3], v[1], v[4]], [v[5], v[4], v[2]]])


def _hyper_terms(p, l1, l2, l3):
    """J, bb (3,), W1, W2, p = dW/dJ of the Abaqus-form laws at F = diag(l1, l2, l3) (or the
    invariants of simple shear if called through _shear_terms)."""
    J = l1 * l2 * l3
    bb = J ** (-2.0 / 3.0) * np.array([l1 * l1, l2 * l2, l3 * l3])
    x = bb.sum() - 3.0
    C10, C01 = p.get("C10", 0.0), p.get("C01", 0.0)
    C20, C30 = p.get("C20", 0.0), p.get("C30", 0.0)
    W1 = C10 + 2.0 * C20 * x + 3.0 * C30 * x * x
    W2 = C01
    return J, bb, W1, W2, _dwdj(p, J)


def _dwdj(p, J):
    jm = J - 1.0
    out = 2.0 * jm / p["D1"]
    for i, key in ((2, "D2"), (3, "D3")):
        if p.get(key, 0.0):
            out += 2.0 * i * jm ** (2 * i - 1) / p[key]
    return out


def _shear_modulus(law, p):
    return law.moduli(p)[1]


# --------------------------------------------------------------------------------------------------
# closed forms along the four paths


@pytest.mark.parametrize("path,xmax,steps", HYPER_PATHS, ids=lambda v: str(v))
@pytest.mark.parametrize("case", HYPER_CASES)
def test_hyperelastic_closed_form_paths(case, path, xmax, steps):
    """sigma from the driver equals the closed forms of the module docstring at the driver's F;
    tolerance rtol 1e-9 with atol 1e-9 mu0 on every component; the stress-free components vanish to
    1e-9 mu0; the solved lateral stretches satisfy the volumetric closed form (the sum rule) to the
    same tolerance, so a wrongly assumed incompressibility (J = 1) fails."""
    law, p, props = _resolved(case)
    mu0 = _shear_modulus(law, p)
    res = drive_path(law.name, CASES[case][1], path, xmax, steps)
    tol = dict(rtol=1e-9, atol=1e-9 * mu0)
    assert res.F.shape == (steps + 1, 3, 3)
    for n in range(1, steps + 1):
        F, s = res.F[n], res.sigma[n]
        x = res.values[n]
        assert np.all(np.abs(s[4:]) <= 1e-9 * mu0)  # sigma23 = sigma13 = 0 on every path
        if path == "simple_shear":
            assert np.array_equal(F, np.array([[1.0, x, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]))
            g2 = x * x
            W1 = (p["C10"] + 2.0 * p.get("C20", 0.0) * g2 + 3.0 * p.get("C30", 0.0) * g2 * g2)
            W2 = p.get("C01", 0.0)
            s12 = 2.0 * x * (W1 + W2)
            a, b = 2.0 * g2 * (W1 + W2), -2.0 * g2 * W2  # s11 - s22, s22 - s33
            s33 = -(a + 2.0 * b) / 3.0
            np.testing.assert_allclose(s[:4], [s33 + a + b, s33 + b, s33, s12], **tol)
            continue
        l1, l2, l3 = np.diag(F)
        assert np.count_nonzero(F - np.diag(np.diag(F))) == 0
        assert l1 == x
        J, bb, W1, W2, pr = _hyper_terms(p, l1, l2, l3)
        if path == "uniaxial":
            np.testing.assert_allclose(l2, l3, rtol=1e-10)  # isotropy: equal lateral stretches
            s11 = 2.0 / J * (bb[0] - bb[1]) * (W1 + W2 * bb[1])
            np.testing.assert_allclose([s[0], s[0]], [s11, 3.0 * pr], **tol)
            np.testing.assert_allclose([s[1], s[2], s[3]], 0.0, atol=1e-9 * mu0)
        elif path == "equibiaxial":
            assert l2 == x
            s11 = 2.0 / J * (bb[0] - bb[2]) * (W1 + W2 * bb[0])
            np.testing.assert_allclose([s[0], s[1], 2.0 * s[0]], [s11, s11, 3.0 * pr], **tol)
            np.testing.assert_allclose([s[2], s[3]], 0.0, atol=1e-9 * mu0)
        else:  # planar
            assert l2 == 1.0
            s11 = 2.0 / J * (bb[0] - bb[2]) * (W1 + W2 * bb[1])
            s22 = 2.0 / J * (bb[1] - bb[2]) * (W1 + W2 * bb[0])
            np.testing.assert_allclose([s[0], s[1], s[0] + s[1]], [s11, s22, 3.0 * pr], **tol)
            np.testing.assert_allclose([s[2], s[3]], 0.0, atol=1e-9 * mu0)
        if x > 1.0:
            assert s[0] > 0.0  # tension positive
        # compressible: the solved J differs from 1 by the amount the bulk modulus allows
        if abs(s[0]) > 1e-3 * mu0:
            assert abs(J - 1.0) > 0.0


@pytest.mark.parametrize("path,xmax,steps", SVK_PATHS, ids=lambda v: str(v))
@pytest.mark.parametrize("case", ELASTIC_CASES)
def test_linear_elastic_closed_form_paths(case, path, xmax, steps):
    """Saint Venant-Kirchhoff closed forms (module docstring): stress rtol 1e-9 / atol 1e-9 mu, the
    solved lateral stretch rtol 1e-10, the stress-free components 1e-9 mu."""
    law, p, props = _resolved(case)
    Y, nu = p["E"], p["nu"]
    lam = Y * nu / ((1 + nu) * (1 - 2 * nu))
    mu = Y / (2 * (1 + nu))
    tol = dict(rtol=1e-9, atol=1e-9 * mu)
    res = drive_path(law.name, CASES[case][1], path, xmax, steps)
    for n in range(1, steps + 1):
        F, s, x = res.F[n], res.sigma[n], res.values[n]
        if path == "simple_shear":
            g = x
            S11 = S33 = lam * g * g / 2.0
            S22 = lam * g * g / 2.0 + mu * g * g
            S12 = mu * g
            expected = [S11 + 2.0 * g * S12 + g * g * S22, S22, S33, S12 + g * S22]
            np.testing.assert_allclose(s[:4], expected, **tol)
            continue
        l1, l2, l3 = np.diag(F)
        E1 = (l1 * l1 - 1.0) / 2.0
        if path == "uniaxial":
            lat = math.sqrt(1.0 - nu * (l1 * l1 - 1.0))
            np.testing.assert_allclose([l2, l3], lat, rtol=1e-10)
            np.testing.assert_allclose(s[0], Y * l1 * (l1 * l1 - 1.0) / (2.0 * lat * lat), **tol)
            np.testing.assert_allclose(s[1:4], 0.0, atol=1e-9 * mu)
        elif path == "equibiaxial":
            E3 = -2.0 * lam * E1 / (lam + 2.0 * mu)
            np.testing.assert_allclose(l3, math.sqrt(1.0 + 2.0 * E3), rtol=1e-10)
            s11 = (lam * (2.0 * E1 + E3) + 2.0 * mu * E1) / l3
            np.testing.assert_allclose(s[:2], s11, **tol)
            np.testing.assert_allclose(s[2:4], 0.0, atol=1e-9 * mu)
        else:
            E3 = -lam * E1 / (lam + 2.0 * mu)
            np.testing.assert_allclose(l3, math.sqrt(1.0 + 2.0 * E3), rtol=1e-10)
            s11 = l1 * (lam * (E1 + E3) + 2.0 * mu * E1) / l3
            s22 = lam * (E1 + E3) / (l1 * l3)
            np.testing.assert_allclose(s[:2], [s11, s22], **tol)
            np.testing.assert_allclose(s[2:4], 0.0, atol=1e-9 * mu)


def test_linear_elastic_small_strain_is_hooke():
    """At 1e-6 uniaxial stretch the SVK law is Hooke's law: sigma11 = E eps and eps_lat = -nu eps,
    rtol 1e-5 (the finite-strain terms are O(eps))."""
    eps = 1e-6
    res = drive_path("linear_elastic", {"preset": "steel"}, "uniaxial", 1.0 + eps, 1)
    np.testing.assert_allclose(res.sigma[-1, 0], 210e9 * eps, rtol=1e-5)
    np.testing.assert_allclose(res.F[-1, 1, 1] - 1.0, -0.3 * eps, rtol=1e-5)


# incompressible textbook formulas (Treloar; Ogden sec. 7.2), lambda = stretch along axis 1
def _mr_incompressible(path, C10, C01, lam):
    if path == "uniaxial":
        return {0: 2.0 * (C10 + C01 / lam) * (lam ** 2 - 1.0 / lam)}
    if path == "equibiaxial":
        v = 2.0 * (lam ** 2 - lam ** -4) * (C10 + C01 * lam ** 2)
        return {0: v, 1: v}
    if path == "planar":
        return {0: 2.0 * (lam ** 2 - lam ** -2) * (C10 + C01),
                1: 2.0 * (1.0 - lam ** -2) * (C10 + C01 * lam ** 2)}
    raise AssertionError(path)


@pytest.mark.parametrize("law_name", ["mooney_rivlin", "neo_hookean"])
@pytest.mark.parametrize("path,lam", [("uniaxial", 2.5), ("uniaxial", 0.7), ("equibiaxial", 1.8),
                                      ("planar", 2.0)])
def test_nearly_incompressible_matches_treloar(law_name, path, lam):
    """With D1 = 1e-13 1/Pa (K0/mu0 ~ 1e7) the compressible law along the driver's path reproduces the
    incompressible textbook stress (MR uniaxial: sigma = 2 (C10 + C01/lambda)(lambda^2 - 1/lambda)) to
    1e-5 relative, and J = 1 to 1e-5; with the belt's D1 = 4e-8 (K0/mu0 = 23) it differs by more than
    1e-3, which shows the comparison can fail."""
    C10, C01 = 1_010_300.0, (75_320.0 if law_name == "mooney_rivlin" else 0.0)
    base = {"density": 1100.0, "C10": C10}
    if law_name == "mooney_rivlin":
        base["C01"] = C01
    exp = _mr_incompressible(path, C10, C01, lam)
    res = drive_path(law_name, dict(base, D1=1e-13), path, lam, 5)
    assert abs(np.linalg.det(res.F[-1]) - 1.0) < 1e-5
    for i, v in exp.items():
        np.testing.assert_allclose(res.sigma[-1, i], v, rtol=1e-5)
    comp = drive_path(law_name, dict(base, D1=4e-8), path, lam, 5)
    assert abs(comp.sigma[-1, 0] / exp[0] - 1.0) > 1e-3


# --------------------------------------------------------------------------------------------------
# stress = derivative of the strain energy, objectivity, wave speed

def _random_F(rng, amp, isochoric=False):
    while True:
        F = np.eye(3) + amp * rng.uniform(-1.0, 1.0, (3, 3))
        d = np.linalg.det(F)
        if d > 0.5:
            break
    if isochoric:
        F = F / d ** (1.0 / 3.0)
    return np.ascontiguousarray(F)


def _random_rotation(rng):
    q, r = np.linalg.qr(rng.normal(size=(3, 3)))
    q = q @ np.diag(np.sign(np.diag(r)))
    if np.linalg.det(q) < 0:
        q[:, 0] = -q[:, 0]
    return np.ascontiguousarray(q)


ENERGY_CASES = list(CASES)


@pytest.mark.parametrize("isochoric", [False, True], ids=["general", "isochoric"])
@pytest.mark.parametrize("case", ENERGY_CASES)
def test_stress_is_energy_derivative(case, isochoric):
    """sigma = (1/J) dW/dF F^T with dW/dF by central differences of energy(props, F) (step 1e-5):
    ||sigma_kernel - sigma_fd|| <= 1e-6 ||sigma|| (Frobenius) on 6 random F per case (amplitude 0.35;
    isochoric F isolates the deviatoric part from the much larger pressure)."""
    law, p, props = _resolved(case)
    energy = law.energy
    assert energy is not None
    rng = np.random.default_rng(12345)
    h = 1e-5
    amp = 0.12 if law.name == "linear_elastic" else 0.35
    for _ in range(6):
        F = _random_F(rng, amp, isochoric)
        dW = np.zeros((3, 3))
        for i in range(3):
            for k in range(3):
                Fp = F.copy()
                Fp[i, k] += h
                Fm = F.copy()
                Fm[i, k] -= h
                dW[i, k] = (energy(props, Fp) - energy(props, Fm)) / (2.0 * h)
        sig_fd = dW @ F.T / np.linalg.det(F)
        sig, _ = _stress(law, props, F)
        S = _full(sig)
        assert np.linalg.norm(S - sig_fd) <= 1e-6 * np.linalg.norm(S), (F, S, sig_fd)
        assert np.linalg.norm(S - S.T) == 0.0


@pytest.mark.parametrize("case", ENERGY_CASES)
def test_objectivity(case):
    """sigma(Q F) = Q sigma(F) Q^T for 10 random rotations and random F (amplitude 0.4):
    ||sigma(QF) - Q sigma Q^T|| <= 1e-10 ||sigma||; the wave speed is unchanged to 1e-13 relative."""
    law, p, props = _resolved(case)
    rng = np.random.default_rng(7)
    for _ in range(10):
        F = _random_F(rng, 0.4 if law.name != "linear_elastic" else 0.15)
        Q = _random_rotation(rng)
        s1, c1 = _stress(law, props, F)
        s2, c2 = _stress(law, props, Q @ F)
        S1, S2 = _full(s1), _full(s2)
        assert np.linalg.norm(S2 - Q @ S1 @ Q.T) <= 1e-10 * np.linalg.norm(S1)
        assert abs(c2 - c1) <= 1e-13 * c1
        # a pure rotation is stress free (the absolute floor is round-off of the pressure term)
        s0, _ = _stress(law, props, Q)
        assert np.max(np.abs(s0)) <= 1e-8 * law.moduli(p)[1]


@pytest.mark.parametrize("case", ENERGY_CASES)
def test_wave_speed(case):
    """c(F = I) = sqrt((K + 4G/3)/rho0) with (K, G) from the law's moduli(), 1e-12 relative; the stress
    at F = I is exactly zero; at a deformed F the kernels report the initial moduli over the current
    density rho0/J: c = sqrt((K + 4G/3) J / rho0), 1e-12 relative."""
    law, p, props = _resolved(case)
    K, G = law.moduli(p)
    rho0 = p["density"]
    assert props[0] == rho0
    sig, c = _stress(law, props, np.eye(3))
    assert np.all(sig == 0.0)
    assert abs(c / math.sqrt((K + 4.0 * G / 3.0) / rho0) - 1.0) <= 1e-12
    F = np.diag([1.1, 0.97, 0.99])
    J = np.linalg.det(F)
    _, c = _stress(law, props, F)
    assert abs(c / math.sqrt((K + 4.0 * G / 3.0) * J / rho0) - 1.0) <= 1e-12


def test_moduli_match_small_strain_response():
    """moduli() returns (K, G) in that order: a 1e-7 volumetric / shear strain gives p = K eps_v and
    sigma12 = G gamma to 1e-5 relative, for every law."""
    for case in CASES:
        law, p, props = _resolved(case)
        K, G = law.moduli(p)
        e = 1e-7
        s, _ = _stress(law, props, np.eye(3) * (1.0 + e))
        np.testing.assert_allclose(s[:3].mean(), K * 3.0 * e, rtol=1e-5)
        F = np.eye(3)
        F[0, 1] = e
        s, _ = _stress(law, props, F)
        np.testing.assert_allclose(s[3], G * e, rtol=1e-5)


# --------------------------------------------------------------------------------------------------
# parameter validation


def _raises(law_name, params, *fragments):
    with pytest.raises(MaterialError) as ei:
        get_law(law_name).resolve(params)
    msg = str(ei.value)
    for f in fragments:
        assert f in msg, (f, msg)
    return msg


def test_resolve_rejects_unknown_key_with_suggestion():
    _raises("neo_hookean", {"preset": "belt", "C1O": 5.0}, "material.C1O", "did you mean 'C10'")
    _raises("mooney_rivlin", {"preset": "belt", "densty": 1000.0}, "material.densty",
            "did you mean 'density'")
    _raises("linear_elastic", {"preset": "bead", "poisson": 0.3}, "material.poisson")
    # C01 is not a Neo-Hookean parameter
    _raises("neo_hookean", {"preset": "belt", "C01": 1.0}, "material.C01", "neo_hookean")
    _raises("neo_hookean", {"preset": "blet"}, "material.preset", "'blet'", "did you mean 'belt'")
    with pytest.raises(MaterialError, match="did you mean 'neo_hookean'"):
        get_law("neo_hooken")


def test_resolve_rejects_missing_required():
    _raises("neo_hookean", {"density": 1000.0, "C10": 1e5}, "material.D1", "missing")
    _raises("mooney_rivlin", {"density": 1000.0, "C10": 1e5, "D1": 1e-8}, "material.C01", "missing")
    _raises("linear_elastic", {"density": 1000.0, "nu": 0.3}, "material.E", "missing")
    _raises("yeoh", {"C10": 1e5, "D1": 1e-8}, "material.density", "missing")


@pytest.mark.parametrize("nu", [0.5, 0.7, -1.0, "0.3"])
def test_resolve_rejects_bad_poisson(nu):
    _raises("linear_elastic", {"density": 7800.0, "E": 2e11, "nu": nu}, f"material.nu = {nu!r}")


@pytest.mark.parametrize("law_name", ["neo_hookean", "mooney_rivlin", "yeoh"])
@pytest.mark.parametrize("D1", [0.0, -4e-8])
def test_resolve_rejects_nonpositive_D1(law_name, D1):
    _raises(law_name, {"density": 1100.0, "C10": 1e6, "C01": 1e5, "D1": D1}
            if law_name == "mooney_rivlin" else {"density": 1100.0, "C10": 1e6, "D1": D1},
            f"material.D1 = {D1!r}", "> 0")


@pytest.mark.parametrize("law_name", sorted(set(l for l, _ in CASES.values())))
@pytest.mark.parametrize("rho", [0.0, -1100.0, float("nan"), True])
def test_resolve_rejects_bad_density(law_name, rho):
    preset = {"linear_elastic": "bead", "yeoh": None}.get(law_name, "belt")
    params = dict(YEOH_PARAMS) if preset is None else {"preset": preset}
    params["density"] = rho
    _raises(law_name, params, f"material.density = {rho!r}")


def test_resolve_where_prefix_and_yeoh_checks():
    with pytest.raises(MaterialError, match=r"parts\.tread\.material\.D2 = -1e-09"):
        get_law("yeoh").resolve(dict(YEOH_PARAMS, D2=-1e-9), where="parts.tread.material")
    _raises("neo_hookean", {"preset": "belt", "C10": 0.0}, "material.C10 = 0.0")
    p = get_law("yeoh").resolve({"density": 1000.0, "C10": 1e5, "D1": 1e-8})
    assert p["C20"] == p["C30"] == p["D2"] == p["D3"] == 0.0


# --------------------------------------------------------------------------------------------------
# presets (thesis Tables 3.2 and 3.4)

TABLE_3_2 = {  # rho, C10, C01, D1
    "belt": (1100.0, 1_010_300.0, 75_320.0, 4e-8),
    "side_wall": (890.0, 23_720.0, 297_650.0, 1e-7),
    "tread": (850.0, 406_962.0, 34_680.0, 3e-8),
    "rim_strip": (1100.0, 2_637_214.0, 50_053.5, 1.4804e-9),
}


def test_table_3_2_presets():
    """The Mooney-Rivlin presets are Table 3.2 exactly; the Neo-Hookean presets keep mu0 and K0;
    moduli() gives mu0 = 2 (C10 + C01), K0 = 2/D1 (belt 2.17124e6 Pa and 5e7 Pa), rtol 1e-14."""
    mr, nh = get_law("mooney_rivlin"), get_law("neo_hookean")
    assert set(mr.presets) == set(TABLE_3_2) == set(nh.presets)
    for name, (rho, c10, c01, d1) in TABLE_3_2.items():
        p = mr.resolve({"preset": name})
        assert p == {"density": rho, "C10": c10, "C01": c01, "D1": d1}
        K, G = mr.moduli(p)
        np.testing.assert_allclose([G, K], [2.0 * (c10 + c01), 2.0 / d1], rtol=1e-14)
        q = nh.resolve({"preset": name})
        assert q["density"] == rho and q["D1"] == d1
        np.testing.assert_allclose(nh.moduli(q), (K, G), rtol=1e-14)
        assert 20.0 < K / G < 260.0  # K0/mu0 = 2/(D1 mu0) of the tire presets (thesis Table 3.2), about 23-250
    K, G = mr.moduli(mr.resolve({"preset": "belt"}))
    np.testing.assert_allclose([G, K], [2.17124e6, 5e7], rtol=1e-14)
    # a preset value can be overridden
    assert mr.resolve({"preset": "belt", "D1": 1e-9})["D1"] == 1e-9


def test_linear_elastic_presets():
    le = get_law("linear_elastic")
    assert le.resolve({"preset": "bead"}) == {"density": 6000.0, "E": 15000e6, "nu": 0.3}
    steel = le.resolve({"preset": "steel"})
    assert steel["E"] == 210e9 and steel["nu"] == 0.3
    K, G = le.moduli(steel)
    np.testing.assert_allclose([K, G], [210e9 / (3 * 0.4), 210e9 / 2.6], rtol=1e-14)


def test_registry_has_the_laws():
    for name, mod_update in (("linear_elastic", elastic.update), ("neo_hookean", hyperelastic.update),
                             ("mooney_rivlin", hyperelastic.update), ("yeoh", hyperelastic.update)):
        law = LAWS[name]
        assert law.name == name and law.energy is not None
        assert len({l.law_id for l in LAWS.values()}) == len(LAWS)
        # the dispatch reaches the law's own kernel
        p = law.resolve(CASES[next(k for k, v in CASES.items() if v[0] == name)][1])
        props = law.pack(p)
        F = np.diag([1.2, 0.9, 0.95])
        a, b = np.zeros(6), np.zeros(6)
        h = np.zeros(1)
        ca = material_update(law.law_id, props, np.eye(3), F, 1e-3, h, h, a, np.zeros(WORK_SIZE))
        cb = mod_update(props, np.eye(3), F, 1e-3, h, h, b, np.zeros(WORK_SIZE))
        assert np.array_equal(a, b) and ca == cb


# --------------------------------------------------------------------------------------------------
# point driver: table, CSV, validation


def test_driver_csv_columns_and_rows(tmp_path):
    """N increments -> N + 1 rows; header exactly stretch,sigma11,sigma22,sigma33,sigma12; the CSV
    round-trips the returned array to 1e-15 relative; row 0 is the stress-free undeformed state."""
    out = tmp_path / "sub" / "belt_uni.csv"
    table = run_hyperelastic_path("mooney_rivlin", {"preset": "belt"}, "uniaxial", 2.0, 8, csv_path=out)
    assert table.shape == (9, 5)
    assert COLUMNS == ("stretch", "sigma11", "sigma22", "sigma33", "sigma12")
    with open(out, newline="") as fh:
        rows = list(csv.reader(fh))
    assert rows[0] == ["stretch", "sigma11", "sigma22", "sigma33", "sigma12"]
    assert len(rows) == 1 + 9
    data = np.array(rows[1:], dtype=float)
    np.testing.assert_allclose(data, table, rtol=1e-15, atol=0.0)
    np.testing.assert_allclose(table[:, 0], np.linspace(1.0, 2.0, 9), rtol=1e-15)
    assert table[-1, 0] == 2.0
    assert np.all(table[0, 1:] == 0.0)
    assert np.all(np.diff(table[:, 1]) > 0.0)  # monotone in tension


def test_driver_simple_shear_stretch_column_is_gamma(tmp_path):
    out = tmp_path / "shear.csv"
    table = run_hyperelastic_path("neo_hookean", {"preset": "tread"}, "simple_shear", 0.9, 3, out)
    np.testing.assert_allclose(table[:, 0], [0.0, 0.3, 0.6, 0.9], rtol=1e-15)
    C10 = 406_962.0 + 34_680.0
    np.testing.assert_allclose(table[:, 4], 2.0 * C10 * table[:, 0], rtol=1e-12)
    assert out.read_text().splitlines()[0] == "stretch,sigma11,sigma22,sigma33,sigma12"


@pytest.mark.parametrize("law_name,preset", [("linear_elastic", "bead"), ("yeoh", None),
                                             ("neo_hookean", "rim_strip")])
@pytest.mark.parametrize("path", PATHS)
def test_driver_every_path_every_law(law_name, preset, path):
    params = dict(YEOH_PARAMS) if preset is None else {"preset": preset}
    xmax = 0.3 if path == "simple_shear" else 1.2
    table = run_hyperelastic_path(law_name, params, path, xmax, 2)
    assert table.shape == (3, 5) and np.all(np.isfinite(table))
    if path != "simple_shear":
        mu = get_law(law_name).moduli(get_law(law_name).resolve(params))[1]
        free = [1, 2] if path == "uniaxial" else [2]  # stress-free components (table columns 2, 3)
        assert np.all(np.abs(table[:, [c + 1 for c in free]]) <= 1e-9 * mu)


@pytest.mark.parametrize("bad", ["shear", "Uniaxial", "biaxial", "", None])
def test_driver_rejects_unknown_path(bad):
    with pytest.raises(ValueError) as ei:
        run_hyperelastic_path("neo_hookean", {"preset": "belt"}, bad, 1.5, 4)
    msg = str(ei.value)
    assert repr(bad) in msg
    for p in PATHS:
        assert p in msg
    assert check_path("planar") == "planar"


def test_driver_rejects_bad_arguments():
    with pytest.raises(ValueError, match="steps = 0"):
        run_hyperelastic_path("neo_hookean", {"preset": "belt"}, "uniaxial", 1.5, 0)
    with pytest.raises(ValueError, match="steps = 2.5"):
        run_hyperelastic_path("neo_hookean", {"preset": "belt"}, "uniaxial", 1.5, 2.5)
    with pytest.raises(ValueError, match="max = -0.5"):
        run_hyperelastic_path("neo_hookean", {"preset": "belt"}, "uniaxial", -0.5, 4)
    with pytest.raises(ValueError, match="max = nan"):
        run_hyperelastic_path("neo_hookean", {"preset": "belt"}, "planar", float("nan"), 4)
    with pytest.raises(MaterialError, match="unknown material law 'mooney'"):
        run_hyperelastic_path("mooney", {"preset": "belt"}, "uniaxial", 1.5, 4)
    with pytest.raises(MaterialError, match="material.D1 = -1.0"):
        run_hyperelastic_path("neo_hookean", {"preset": "belt", "D1": -1.0}, "uniaxial", 1.5, 4)


def test_driver_reports_missing_stress_free_state():
    """SVK with nu = 0.45 has no stress-free thickness at equibiaxial stretch 1.3 (E3 would be < -1/2):
    the driver must raise instead of returning the spurious root l3 -> 0 (sigma11 ~ 1e19 Pa)."""
    with pytest.raises(RuntimeError, match="no stress-free lateral state"):
        drive_path("linear_elastic", {"density": 1000.0, "E": 5e6, "nu": 0.45}, "equibiaxial", 1.3, 3)
