"""The Hencky (logarithmic-strain) elastic law ``hencky_elastic``: small-strain limit, uniaxial stress
(point driver and one element through the explicit solver), stress = dW/dF, objectivity, exact
hydrostatic response, and the registry/dispatch/CLI wiring.

Each test states its tolerance next to the assert; each fails if the kernel is wrong in the way named
(a missing 1/J, ln b instead of ln V, a non-objective strain, a wrong bulk term)."""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).parent))

from conftest import box_model  # noqa: E402

from fesnow.explicit import amplitudes as amp  # noqa: E402
from fesnow.explicit.solver import Solver  # noqa: E402
from fesnow.materials import hencky  # noqa: E402
from fesnow.materials.base import WORK_SIZE  # noqa: E402
from fesnow.materials.dispatch import material_update  # noqa: E402
from fesnow.materials.point_driver import drive_path  # noqa: E402
from fesnow.materials.registry import LAWS, get_law  # noqa: E402

E, NU, RHO = 1e6, 0.3, 1000.0
PARAMS = {"density": RHO, "E": E, "nu": NU}
K = E / (3 * (1 - 2 * NU))
MU = E / (2 * (1 + NU))
LAW = get_law("hencky_elastic")
PROPS = LAW.pack(LAW.resolve(PARAMS))


def stress(F, props=PROPS):
    """Cauchy stress as a full tensor and the wave speed, through the dispatch (law id 5)."""
    s = np.zeros(6)
    h = np.zeros(1)
    c = material_update(LAW.law_id, props, np.eye(3), np.ascontiguousarray(F, dtype=np.float64), 1e-3,
                        h, h.copy(), s, np.full(WORK_SIZE, np.nan))  # scratch starts as garbage
    return np.array([[s[0], s[3], s[5]], [s[3], s[1], s[4]], [s[5], s[4], s[2]]]), c


def rotation(axis, angle):
    a = np.asarray(axis, float) / np.linalg.norm(axis)
    W = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    return np.eye(3) + np.sin(angle) * W + (1 - np.cos(angle)) * W @ W


F_GENERAL = rotation([1, 2, 3], 0.7) @ np.array([[1.15, 0.12, -0.05], [0.04, 0.82, 0.09],
                                                 [-0.06, 0.03, 0.93]])


def test_registry_dispatch_and_parameters():
    assert LAWS["hencky_elastic"] is LAW and LAW.law_id == hencky.LAW_ID == 5
    assert len({lw.law_id for lw in LAWS.values()}) == len(LAWS)  # ids unique
    np.testing.assert_allclose(PROPS, [RHO, K, MU], rtol=1e-15)
    assert LAW.moduli(LAW.resolve(PARAMS)) == pytest.approx((K, MU), rel=1e-15)
    # the dispatch reaches the law's own kernel (to round-off: compiled into the dispatch the
    # trigonometric calls may round differently, 1e-15 relative)
    a, b = np.zeros(6), np.zeros(6)
    h = np.zeros(1)
    ca = material_update(5, PROPS, np.eye(3), F_GENERAL, 1e-3, h, h, a, np.zeros(WORK_SIZE))
    cb = hencky.update(PROPS, np.eye(3), F_GENERAL, 1e-3, h, h, b, np.zeros(WORK_SIZE))
    np.testing.assert_allclose(a, b, rtol=0, atol=1e-13 * np.abs(b).max())
    assert ca == pytest.approx(cb, rel=1e-13)
    # undeformed: stress-free, wave speed sqrt((K + 4 mu/3)/rho0) to round-off
    s0, c0 = stress(np.eye(3))
    assert np.abs(s0).max() == 0.0
    assert c0 == pytest.approx(np.sqrt((K + 4 * MU / 3) / RHO), rel=1e-14)
    for name in ("steel", "bead", "hertz_block"):
        LAW.resolve({"preset": name})
    with pytest.raises(ValueError, match="nu"):
        LAW.resolve({"density": RHO, "E": E, "nu": 0.5})


def test_small_strain_limit_is_hooke():
    """At a strain of amplitude a the stress is Hooke's sigma = 2 mu dev(eps) + K tr(eps) I up to the
    law's own second-order term, which is about 2a relative (1.9e-6 at a = 1e-6): within 3a of |sigma|
    for a = 1e-6, 1e-7, 1e-8 (so within 1e-6 at a = 3e-7 and below), and the difference is second
    order: a ten times smaller strain gives a ten times smaller difference (ratio 0.09..0.11). A kernel
    with ln b instead of ln V is off by 100 %; one that loses the digits of b - I fails at 1e-8."""
    rng = np.random.default_rng(3)
    A = rng.uniform(-1.0, 1.0, (5, 3, 3))
    sym = 0.5 * (A + A.transpose(0, 2, 1))  # pure stretch: Hooke is not objective, so no rotation here
    sym /= np.abs(sym).max(axis=(1, 2))[:, None, None]
    rels = {}
    for a in (1e-6, 1e-7, 1e-8):
        rels[a] = []
        for unit in sym:
            eps = a * unit
            s, _ = stress(np.eye(3) + eps)
            tr = np.trace(eps)
            hooke = 2 * MU * (eps - tr / 3 * np.eye(3)) + K * tr * np.eye(3)
            rel = np.abs(s - hooke).max() / np.abs(hooke).max()
            assert rel < 3 * a, f"strain {a:g}: stress differs from Hooke by {rel:.2e} (tol {3 * a:.0e})"
            rels[a].append(rel)
    ratio = np.array(rels[1e-7]) / np.array(rels[1e-6])
    assert np.all((ratio > 0.09) & (ratio < 0.11)), f"difference not second order: ratios {ratio}"


@pytest.mark.parametrize("lam", [0.8, 0.95, 1.3])
def test_uniaxial_stress_point_driver(lam):
    """Uniaxial stress: the lateral log strain is exactly -nu times the axial one (Hooke in log
    strain), so the solved lateral stretch is lam^-nu (rtol 1e-9), the lateral stress vanishes
    (1e-9 E) and sigma11 = E ln(lam) / J with J = lam^(1 - 2 nu) (rtol 1e-9)."""
    res = drive_path("hencky_elastic", PARAMS, "uniaxial", lam, 8)
    F, s = res.F[-1], res.sigma[-1]
    np.testing.assert_allclose([F[1, 1], F[2, 2]], [lam ** -NU] * 2, rtol=1e-9)
    assert np.abs(s[1:]).max() < 1e-9 * E
    J = lam ** (1 - 2 * NU)
    np.testing.assert_allclose(s[0], E * np.log(lam) / J, rtol=1e-9)


def test_uniaxial_stress_single_element_explicit():
    """One C3D8R element, symmetry supports on xmin/ymin/zmin, xmax pushed to a stretch of 0.8 with a
    smooth ramp and relaxed with kinetic damping; the lateral faces are free. The element must find the
    stress-free lateral state: lateral stretch lam^-nu within 1e-4, lateral stress below 1e-4 of
    |sigma11|, and sigma11 = E ln(lam)/J within 1e-4 (St Venant-Kirchhoff with the same E, nu is off by
    tens of percent here)."""
    lam = 0.8
    model, sets = box_model(size=(1.0, 1.0, 1.0), divisions=(1, 1, 1), law="hencky_elastic", params=PARAMS)
    sol = Solver(model)
    T = 40 * np.sqrt(RHO / E)  # 40 times the element's transit time
    sol.set_drive(bcs=[(sets["xmin"], 0, "fixed", 0, 0), (sets["ymin"], 1, "fixed", 0, 0),
                       (sets["zmin"], 2, "fixed", 0, 0), (sets["xmax"], 0, "displacement", lam - 1.0, 1)],
                  amplitudes=[amp.UNIT, amp.Amplitude("smooth_step", t0=0, t1=T)], kinetic_damping=True)
    while sol.state.t < 3 * T:
        sol.step()
    x = model.X + sol.state.u
    lat_y = x[sets["ymax"], 1].mean()
    lat_z = x[sets["zmax"], 2].mean()
    np.testing.assert_allclose([lat_y, lat_z], [lam ** -NU] * 2, rtol=1e-4)
    s = sol.state.blocks[0]["sig"].reshape(-1, 6)[0]
    J = lam * lam ** (-2 * NU)
    s11 = E * np.log(lam) / J
    assert abs(s[0] / s11 - 1) < 1e-4, f"sigma11 {s[0]:.6e} vs {s11:.6e}"
    assert np.abs(s[1:]).max() < 1e-4 * abs(s11), f"lateral/shear stress {s[1:]}"


def _pk1_fd(F, h=1e-6):
    P = np.zeros((3, 3))
    for i in range(3):
        for j in range(3):
            Fp, Fm = F.copy(), F.copy()
            Fp[i, j] += h
            Fm[i, j] -= h
            P[i, j] = (hencky.energy(PROPS, Fp) - hencky.energy(PROPS, Fm)) / (2 * h)
    return P


@pytest.mark.parametrize("F", [F_GENERAL, np.diag([0.7, 1.2, 1.0]), np.diag([0.9, 0.9, 1.25]),
                               rotation([0, 0, 1], 2.5) @ np.diag([1.4, 0.75, 0.75])],
                         ids=["general", "distinct", "two_equal", "rotated_two_equal"])
def test_stress_is_the_derivative_of_the_energy(F):
    """sigma = (1/J) dW/dF F^T with dW/dF by central differences (h = 1e-6): within 1e-7 of |sigma|,
    also where two principal stretches are equal. The energy is checked against its closed form
    mu |dev e|^2 + K/2 (ln J)^2 from numpy's eigenvalues (1e-12)."""
    J = np.linalg.det(F)
    s, _ = stress(F)
    P = _pk1_fd(F)
    s_fd = P @ F.T / J
    rel = np.abs(s - s_fd).max() / np.abs(s).max()
    assert rel < 1e-7, f"stress differs from dW/dF by {rel:.2e} (tol 1e-7)"
    e = 0.5 * np.log(np.linalg.eigvalsh(F @ F.T))
    W = MU * np.sum((e - e.mean()) ** 2) + 0.5 * K * e.sum() ** 2
    assert hencky.energy(PROPS, F) == pytest.approx(W, rel=1e-12)
    # and the Cauchy stress is the closed form (2 mu dev ln V + K ln J I)/J
    lam2, n = np.linalg.eigh(F @ F.T)
    lnV = n @ np.diag(0.5 * np.log(lam2)) @ n.T
    ref = (2 * MU * (lnV - np.trace(lnV) / 3 * np.eye(3)) + K * np.log(J) * np.eye(3)) / J
    assert np.abs(s - ref).max() / np.abs(ref).max() < 1e-12


def test_objectivity_under_rotation():
    """sigma(Q F) = Q sigma(F) Q^T within 1e-12 of |sigma| for rotations up to 3 rad; the wave speed
    and the energy do not change (1e-14)."""
    s, c = stress(F_GENERAL)
    W = hencky.energy(PROPS, F_GENERAL)
    rng = np.random.default_rng(11)
    for angle in (1e-3, 0.5, 1.7, 3.0):
        Q = rotation(rng.normal(size=3), angle)
        sq, cq = stress(Q @ F_GENERAL)
        rel = np.abs(sq - Q @ s @ Q.T).max() / np.abs(s).max()
        assert rel < 1e-12, f"not objective: {rel:.2e} at {angle} rad (tol 1e-12)"
        assert cq == pytest.approx(c, rel=1e-14)
        assert hencky.energy(PROPS, Q @ F_GENERAL) == pytest.approx(W, rel=1e-13)


@pytest.mark.parametrize("s", [0.5, 0.8, 0.97, 1.0 + 1e-7, 1.1, 1.6])
def test_hydrostatic_response_is_exact_in_ln_J(s):
    """F = s I (also rotated): sigma = K ln(J)/J I with J = s^3 to 1e-13 relative, no deviatoric part
    (1e-13 of the pressure; rotated and at s = 1 + 1e-7, 1e-8, the rounding of F's entries); the pressure is linear in ln J (Kirchhoff), unlike St Venant-Kirchhoff."""
    J = s ** 3
    ref = K * 3 * np.log1p(s - 1.0) / J  # ln J without the rounding of s^3 (matters at s = 1 + 1e-7)
    for F, tol in ((s * np.eye(3), 1e-13), (s * rotation([1, -1, 2], 1.1), max(1e-13, 1e-15 / abs(s - 1)))):
        # rotated, the entries of F are O(1) and carry 1e-16 of the strain: 1e-8 relative at s = 1 + 1e-7
        sig, _ = stress(F)
        np.testing.assert_allclose(np.diag(sig), [ref] * 3, rtol=tol)
        off = np.abs(sig - np.diag(np.diag(sig))).max()
        assert off < tol * abs(ref)


def test_kirchhoff_stress_is_linear_in_log_strain_unlike_svk():
    """In uniaxial stress at 10 % compression the Kirchhoff stress over the axial log strain is E
    exactly (1e-9); the St Venant-Kirchhoff law with the same E, nu gives a secant Kirchhoff modulus
    more than 10 % lower (its softening in compression, the reason the Hertz test uses this law)."""
    lam = 0.9
    r = drive_path("hencky_elastic", PARAMS, "uniaxial", lam, 4)
    J = np.prod(np.diag(r.F[-1]))
    assert J * r.sigma[-1][0] / np.log(lam) == pytest.approx(E, rel=1e-9)
    q = drive_path("linear_elastic", PARAMS, "uniaxial", lam, 4)
    Jq = np.prod(np.diag(q.F[-1]))
    assert Jq * q.sigma[-1][0] / np.log(lam) < 0.9 * E


def test_cli_material_path(tmp_path, capsys):
    from fesnow.cli import main
    out = tmp_path / "h.csv"
    rc = main(["material", "hencky_elastic", "--preset", "hertz_block", "--path", "uniaxial", "--max", "0.8",
               "--steps", "4", "--csv", str(out)])
    assert rc in (0, None)
    rows = np.loadtxt(out, delimiter=",", skiprows=1)
    assert rows.shape == (5, 5)
    np.testing.assert_allclose(rows[-1, 1], E * np.log(0.8) / 0.8 ** (1 - 2 * NU), rtol=1e-9)
    assert np.abs(rows[:, 2:]).max() < 1e-9 * E
