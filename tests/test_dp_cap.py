"""Verification of the modified Drucker-Prager/cap law (``drucker_prager_cap``), point level.

Each test states its tolerance in its assert messages. The yield functions used to check the kernel are
written out again here from docs/snow_cap.md section 1 (Fs, Fc, pa, table interpolation by numpy), independent of
the kernel's own graph form of the surface.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from fesnow.linalg3 import eig_sym3
from fesnow.materials import dp_cap
from fesnow.materials.base import WORK_SIZE, MaterialError
from fesnow.materials.cap_paths import COLUMNS, CapPoint, drive_cap_path, p_q, run_cap_path
from fesnow.materials.dp_cap_layout import CAP, CORNER, ELASTIC, SHEAR, TENSION
from fesnow.materials.dp_cap_params import THESIS_HARDENING

THESIS = {"preset": "thesis_fresh_snow"}
LAW = dp_cap.LAW
VALS = LAW.resolve(THESIS)
PROPS = LAW.pack(VALS)
NOCUT = {**THESIS, "tension_cutoff_pa": math.inf}  # the law without the tension cutoff
PROPS_NOCUT = LAW.pack(LAW.resolve(NOCUT))
D = 30000.0
TANB = math.tan(math.radians(22.53))
R = 0.022
TAB = np.array(THESIS_HARDENING)  # columns pb, eps_vol_pl
H = {name: i for i, name in enumerate(dp_cap.HISTORY)}


# --- independent reference formulas (docs/snow_cap.md section 1, alpha = 0, K = 1 so t = q) --------------
def pb_ref(evp):
    return float(np.interp(evp, TAB[:, 1], TAB[:, 0]))


def surfaces(p, q, evp):
    """(Fs, Fc, pa, ds) at eps_vol_pl = evp."""
    pb = pb_ref(evp)
    pa = (pb - R * D) / (1.0 + R * TANB)
    ds = D + pa * TANB
    fs = q - p * TANB - D
    fc = math.sqrt((p - pa) ** 2 + (R * q) ** 2) - R * (D + pa * TANB)
    return fs, fc, pa, ds


def check_state(p, q, evp, surf, where):
    """Stress on the active surface (relative tol 1e-7 of ds for Fs, of the cap width R ds for Fc),
    or inside (same tolerances) when elastic."""
    fs, fc, pa, ds = surfaces(p, q, evp)
    w = R * ds
    if surf == SHEAR:
        assert abs(fs) <= 1e-7 * ds, f"{where}: shear state off Fs = 0: Fs = {fs:.3e} (tol 1e-7 ds)"
        assert p <= pa + 1e-9 * w, f"{where}: shear state at p = {p} > pa = {pa}"
    elif surf == CAP:
        assert abs(fc) <= 1e-7 * w, f"{where}: cap state off Fc = 0: Fc = {fc:.3e} (tol 1e-7 R ds)"
        assert p >= pa - 1e-9 * w, f"{where}: cap state at p = {p} < pa = {pa}"
    elif surf == TENSION:  # on the cutoff p = -tension_cutoff_pa (default 0), q under the graph
        assert abs(p) <= 1e-12 * ds, f"{where}: tension-cutoff state at p = {p!r} != 0 (1e-12 ds)"
        assert fs <= 1e-7 * ds and (p < pa or fc <= 1e-7 * w), f"{where}: cutoff state above the surface"
    elif surf == CORNER:
        assert abs(fc) <= 1e-7 * w and abs(fs) <= 1e-6 * ds, \
            f"{where}: corner state off the corner: Fs = {fs:.3e}, Fc = {fc:.3e} (tol 1e-7 R ds)"
        assert abs(p - pa) <= 2e-6 * w, f"{where}: corner state |p - pa| = {abs(p - pa):.3e} > 2e-6 R ds"
    else:
        assert fs <= 1e-7 * ds, f"{where}: elastic state outside Fs: {fs:.3e}"
        if p >= pa:
            assert fc <= 1e-7 * w, f"{where}: elastic state outside the cap: Fc = {fc:.3e}"


def run_F(Fs, props=PROPS, h0=None):
    """Drive a point through the deformation gradients Fs; return (sig, hist) per step (after)."""
    pt = CapPoint(props, h0)
    sig, hist = [], []
    for F in Fs:
        s, h = pt.step(F)
        sig.append(s.copy())
        hist.append(h.copy())
    return np.array(sig), np.array(hist)


def rot(axis, angle):
    a = np.asarray(axis, float) / np.linalg.norm(axis)
    K = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    return np.eye(3) + math.sin(angle) * K + (1 - math.cos(angle)) * K @ K


def pure_shear(g, n):
    """Isochoric plane pure shear F = diag(e^x, e^-x, 1), x up to g in n steps."""
    return [np.diag([math.exp(g * k / n), math.exp(-g * k / n), 1.0]) for k in range(1, n + 1)]


def random_path(n=240, seed=3):
    """Non-proportional path: random velocity gradients with a compressive bias and spin."""
    rng = np.random.default_rng(seed)
    F = np.eye(3)
    out = []
    for k in range(n):
        L = rng.normal(scale=4e-3, size=(3, 3))
        bias = -6e-3 if (k // 40) % 2 == 0 else 3e-3  # compaction, then partial release / extension
        L += np.diag([bias, 0.3 * bias, 0.0])
        F = (np.eye(3) + L) @ F
        out.append(F.copy())
    return out


# --------------------------------------------------------------------------------------------------
def test_contract_registry_dispatch_and_wave_speed():
    from fesnow.materials.dispatch import material_update
    from fesnow.materials.registry import get_law
    assert dp_cap.LAW_ID == 4 and get_law("drucker_prager_cap") is LAW
    for name in ("eps_vol_pl", "pb", "eps_shear_pl", "density", "active_surface", "return_failed",
                 "be11", "be22", "be33", "be12", "be23", "be13"):
        assert name in LAW.history
    h0 = LAW.history_init(PROPS)
    assert h0.shape == (len(LAW.history),) and h0[H["eps_vol_pl"]] == 0.001 and h0[H["density"]] == 200
    assert abs(h0[H["pb"]] - pb_ref(0.001)) <= 1e-9 * pb_ref(0.001), "initial pb from the table (1e-9)"
    F1 = np.diag([math.exp(-0.3), 1.0, 1.0])
    out = []
    for fun in (dp_cap.update, lambda *a: material_update(4, *a)):
        hn, sig, work = np.zeros_like(h0), np.zeros(6), np.zeros(WORK_SIZE)
        c = fun(PROPS, np.eye(3), F1, 1e-6, h0, hn, sig, work)
        out.append((c, sig.copy(), hn.copy()))
    assert out[0][0] == out[1][0] and np.array_equal(out[0][1], out[1][1]), "dispatch law 4 = dp_cap.update"
    assert LAW.history_from_stress is dp_cap.initial_history_from_stress
    J = math.exp(-0.3)
    Kb, G = LAW.moduli(VALS)
    assert abs(out[0][0] - math.sqrt((Kb + 4 * G / 3) / (200 / J))) <= 1e-12 * out[0][0], \
        "wave speed sqrt((K + 4G/3)/rho), rho = rho0/J (1e-12)"
    assert abs(out[0][2][H["density"]] - 200 / J) <= 1e-10, "density history rho0/J (1e-10)"
    # density-dependent E: E = E0 (rho/rho0)^n
    props_n = LAW.pack(LAW.resolve({**THESIS, "E_density_exponent": 2.0}))
    hn, sig = np.zeros_like(h0), np.zeros(6)
    c = dp_cap.update(props_n, np.eye(3), F1, 0.0, h0, hn, sig, np.zeros(WORK_SIZE))
    E = 13.79e6 * J ** -2.0
    cref = math.sqrt((E / (3 * 0.4) + 4 / 3 * E / 2.6) / (200 / J))
    assert abs(c - cref) <= 1e-12 * cref, "wave speed with E = E0 (rho/rho0)^2 (1e-12)"


def test_hydrostatic_reproduces_hardening_table():
    res = drive_cap_path(THESIS, "hydrostatic", 1.75, 175)
    p = res.rows[:, COLUMNS.index("p")]
    evp = res.rows[:, COLUMNS.index("eps_vol_pl")]
    sel = (evp > 0.001) & (evp <= 1.45)
    assert sel.sum() >= 150
    ref = np.array([pb_ref(e) for e in evp[sel]])
    err = np.max(np.abs(p[sel] - ref) / ref)
    assert err <= 0.01, f"hydrostatic p vs table pb(eps_vol_pl): max rel. error {err:.2e} > 1 %"
    assert np.all(res.history[1:, H["active_surface"]] == CAP), "hydrostatic loading stays on the cap"
    assert np.all(res.rows[:, COLUMNS.index("q")] <= 1e-6 * np.maximum(p, 1.0)), "q = 0 (1e-6 p)"


@pytest.mark.parametrize("P", [20e3, 50e3, 100e3])
def test_triaxial_fails_on_shear_line(P):
    res = drive_cap_path(THESIS, "triaxial", 0.2, 40, confining_pa=P)
    r = res.rows
    p, q = r[:, COLUMNS.index("p")], r[:, COLUMNS.index("q")]
    lat = r[:, COLUMNS.index("sigma22")]
    assert np.max(np.abs(lat + P)) <= 1e-6 * P, "lateral stress held at -P (1e-6 P)"
    assert abs(r[0, COLUMNS.index("p")] - P) <= 1e-6 * P, "consolidated to p = P (1e-6 P)"
    line = D + p * TANB
    assert np.all(q <= line * (1 + 1e-8)), "q never above the shear line t = p tan(beta) + d (1e-8)"
    err = abs(q[-1] - line[-1]) / line[-1]
    assert err <= 0.01, f"P = {P}: failure off the shear line by {err:.2e} (tol 1 %)"
    for k in range(1, len(r)):
        check_state(p[k], q[k], res.history[k, H["eps_vol_pl"]], res.history[k, H["active_surface"]],
                    f"triaxial P={P} row {k}")


def _consistency(sig, hist, where, h0):
    prev = h0
    for k in range(len(sig)):
        p, q = p_q(sig[k])
        h = hist[k]
        surf = int(h[H["active_surface"]])
        check_state(p, q, h[H["eps_vol_pl"]], surf, f"{where} step {k}")
        dv = h[H["eps_vol_pl"]] - prev[H["eps_vol_pl"]]
        dsh = h[H["eps_shear_pl"]] - prev[H["eps_shear_pl"]]
        assert dsh >= 0.0, f"{where} step {k}: equivalent plastic shear strain decreased"
        if surf == CAP:
            assert dv >= -1e-15, f"{where} step {k}: eps_vol_pl decreased on the cap ({dv:.3e})"
        if surf == ELASTIC:
            assert dv == 0.0 and dsh == 0.0, f"{where} step {k}: plastic change in an elastic step"
        if surf == SHEAR and dsh > 1e-9:
            _, _, pa, _ = surfaces(p, q, h[H["eps_vol_pl"]])
            assert dv < 0.0, f"{where} step {k}: no dilation on the shear surface"
            # non-associated Gs: d eps_v / d eps_s = dGs/dp / dGs/dq = -(pa - p) tan^2(beta) / q at the end
            ratio = -(pa - p) * TANB ** 2 / q
            assert abs(dv / dsh - ratio) <= 1e-6 * abs(ratio) + 1e-12, \
                f"{where} step {k}: flow off the Gs potential: {dv / dsh:.6e} vs {ratio:.6e} (1e-6)"
        assert h[H["return_failed"]] == 0.0, f"{where} step {k}: return failed"
        assert np.all(np.isfinite(sig[k])) and np.all(np.isfinite(h)), f"{where} step {k}: NaN"
        prev = h
    return [int(s) for s in hist[:, H["active_surface"]]]


def test_consistency_on_surfaces_and_flow_directions():
    h0 = LAW.history_init(PROPS)
    seen = set()
    paths = {
        "confined": [np.diag([math.exp(-0.9 * k / 90), 1, 1]) for k in range(1, 91)],
        "tension": [np.diag([math.exp(0.02 * k / 20), 1, 1]) for k in range(1, 21)],
        "pure_shear": pure_shear(0.05, 20),
        "random": random_path(),
    }
    for name, Fs in paths.items():  # the shear/cap geometry needs the tension side: cutoff off
        sig, hist = run_F(Fs, PROPS_NOCUT)
        seen.update(_consistency(sig, hist, name, h0))
    assert {ELASTIC, SHEAR, CAP, CORNER} <= seen, \
        f"paths must visit elastic, shear, cap and corner states; saw {sorted(seen)}"
    seen = set()
    for name, Fs in paths.items():  # the same paths with the default cutoff
        sig, hist = run_F(Fs)
        seen.update(_consistency(sig, hist, name + " (cutoff)", h0))
    assert {TENSION, CAP, SHEAR} <= seen, f"cutoff paths saw {sorted(seen)}"
    # the cap's flow is associated (Gc): d eps_v / d eps_s = (p - pa) / (R^2 q) at the end state
    sig, hist = run_F(paths["confined"])
    for k in range(20, 90, 10):
        p, q = p_q(sig[k])
        _, _, pa, _ = surfaces(p, q, hist[k, H["eps_vol_pl"]])
        dv = hist[k, H["eps_vol_pl"]] - hist[k - 1, H["eps_vol_pl"]]
        dsh = hist[k, H["eps_shear_pl"]] - hist[k - 1, H["eps_shear_pl"]]
        ratio = (p - pa) / (R * R * q)
        assert abs(dv / dsh - ratio) <= 1e-6 * ratio, f"cap flow off Gc at step {k} (1e-6)"


def test_unloading_is_elastic():
    """From states on every surface, a reversed increment changes no plastic variable (exactly)."""
    cases = {
        "hydrostatic": ([np.eye(3) * math.exp(-0.8 * k / 40 / 3) for k in range(1, 41)],
                        lambda F: F * math.exp(1e-4 / 3)),
        "confined": ([np.diag([math.exp(-0.7 * k / 35), 1, 1]) for k in range(1, 36)],
                     lambda F: F @ np.diag([math.exp(1e-4), 1, 1])),
        "tension": ([np.diag([math.exp(0.015 * k / 15), 1, 1]) for k in range(1, 16)],
                    lambda F: F @ np.diag([math.exp(-1e-5), 1, 1])),
        "pure_shear": (pure_shear(0.04, 20),
                       lambda F: F @ np.diag([math.exp(-1e-5), math.exp(1e-5), 1])),
    }
    plastic = [H["eps_vol_pl"], H["eps_shear_pl"], H["pb"]]
    for name, (Fs, back) in cases.items():  # shear-surface states need the tension side: cutoff off
        pt = CapPoint(PROPS_NOCUT if name in ("tension", "pure_shear") else PROPS)
        n_plastic = 0
        for k, F in enumerate(Fs):
            pt.step(F)
            if pt.h[H["active_surface"]] == ELASTIC:
                continue
            n_plastic += 1
            sig, hn, _ = pt.trial(back(F))
            assert hn[H["active_surface"]] == ELASTIC, f"{name} step {k}: unloading not elastic"
            assert np.array_equal(hn[plastic], pt.h[plastic]), f"{name} step {k}: plastic variables moved"
        assert n_plastic >= 10, f"{name}: too few plastic states tested"
    # unload/reload rows of the path driver: eps_vol_pl constant while unloading
    # (cutoff off: with it, the tensile lateral stress left near sigma11 = 0 is cut and dilates)
    res = drive_cap_path(NOCUT, "confined", 0.8, 80, unload_at=[0.3, 0.6])
    evp = res.history[:, H["eps_vol_pl"]]
    from fesnow.materials.cap_paths import LOAD, UNLOAD
    starts = np.nonzero((res.phase[:-1] == LOAD) & (res.phase[1:] == UNLOAD))[0]
    assert len(starts) == 2
    for start in starts:
        seg = slice(start, start + 1 + 8)  # n_ul = 8 unload rows after the last loading row
        assert np.all(evp[seg] == evp[start]), "eps_vol_pl changed during unloading"
        assert abs(res.sigma[start + 8, 0]) <= 1e-6, "unloaded to sigma11 = 0 (1e-6 Pa)"


def test_step_size_robustness_confined():
    out = {}
    for n in (1, 10, 100):
        r = run_cap_path(THESIS, "confined", 1.2, n)  # to 664 kg/m^3
        out[n] = r[-1]
    for n in (1, 10):
        for col in ("sigma11", "p", "q", "eps_vol_pl"):
            i = COLUMNS.index(col)
            err = abs(out[n][i] - out[100][i]) / abs(out[100][i])
            assert err <= 0.01, f"{n} vs 100 increments: {col} differs by {err:.2e} (tol 1 %)"


def test_objectivity_superposed_rotation():
    base = [np.diag([math.exp(-0.6 * k / 60), 1, 1]) for k in range(1, 61)] + random_path(120, seed=5)
    Qs = [rot((1.0, 2.0, 3.0), 0.1 * (k + 1)) for k in range(len(base))]  # 0.1 rad per step
    sig0, h0 = run_F(base)
    sig1, h1 = run_F([Q @ F for Q, F in zip(Qs, base)])
    for k in range(len(base)):
        p0, q0 = p_q(sig0[k])
        p1, q1 = p_q(sig1[k])
        scale = abs(p0) + q0
        assert abs(p1 - p0) <= 1e-8 * scale and abs(q1 - q0) <= 1e-8 * scale, \
            f"step {k}: p, q not invariant under rotation (1e-8 rel.)"
        e0, e1 = h0[k, H["eps_vol_pl"]], h1[k, H["eps_vol_pl"]]
        assert abs(e1 - e0) <= 1e-8 * abs(e0), f"step {k}: eps_vol_pl not invariant (1e-8 rel.)"
        S0 = np.array([[sig0[k][0], sig0[k][3], sig0[k][5]], [sig0[k][3], sig0[k][1], sig0[k][4]],
                       [sig0[k][5], sig0[k][4], sig0[k][2]]])
        S1 = np.array([[sig1[k][0], sig1[k][3], sig1[k][5]], [sig1[k][3], sig1[k][1], sig1[k][4]],
                       [sig1[k][5], sig1[k][4], sig1[k][2]]])
        assert np.max(np.abs(S1 - Qs[k] @ S0 @ Qs[k].T)) <= 1e-8 * scale, f"step {k}: sigma != Q sigma Q^T"


def test_thesis_set_negative_pa_runs_without_nan():
    pb0 = pb_ref(0.001)
    assert (pb0 - R * D) / (1 + R * TANB) < 0.0, "thesis set starts with pa < 0"
    for path, X, kw in (("hydrostatic", 0.5, {}), ("confined", 1.2, {}), ("confined", -0.03, {}),
                        ("triaxial", 0.1, {"confining_pa": 0.0}), ("triaxial", 0.1, {"confining_pa": 5e3})):
        res = drive_cap_path(THESIS, path, X, 30, **kw)
        assert np.all(np.isfinite(res.rows)) and np.all(np.isfinite(res.history)), f"{path} {X}: NaN"
        assert np.all(res.history[:, H["return_failed"]] == 0), f"{path} {X}: return failed"
    # a point right at the initial corner, zero increment and tiny increments
    sig, hist = run_F([np.eye(3), np.diag([1 - 1e-12, 1, 1]), np.diag([1 + 1e-12, 1, 1])])
    assert np.all(np.isfinite(sig)) and np.all(np.isfinite(hist))


@pytest.mark.parametrize("change, key", [
    ({"hardening": [[113.76, 0.0], [0.05e6, 0.593], [0.04e6, 0.669]]}, "hardening"),  # pb not monotone
    ({"hardening": [[113.76, 0.0], [0.05e6, 0.593], [0.1e6, 0.5]]}, "hardening"),  # eps not monotone
    ({"hardening": [[-1.0, 0.0], [0.05e6, 0.593]]}, "hardening"),
    ({"hardening": "soft"}, "hardening"),
    ({"E": -13.79e6}, "E"),
    ({"nu": 0.5}, "nu"),
    ({"R": 0.0}, "R"),
    ({"beta": 95.0}, "beta"),
    ({"d": -1.0}, "d"),
    ({"K": 0.8}, "K"),
    ({"alpha": 0.95}, "alpha"),
    ({"eps_vol_pl0": 2.0}, "eps_vol_pl0"),
    ({"E_density_exponent": -1.0}, "E_density_exponent"),
    ({"density": 0.0}, "density"),
    ({"cohesion": 1.0}, "cohesion"),
])
def test_bad_parameters_raise_with_key(change, key):
    with pytest.raises(MaterialError, match=key):
        LAW.resolve({**THESIS, **change})
    if key in LAW.params:  # pack repeats the checks for an unresolved dict
        with pytest.raises(MaterialError, match=key):
            LAW.pack({**VALS, **change})
    with pytest.raises(MaterialError, match="hardening"):  # required key missing
        LAW.resolve({k: v for k, v in VALS.items() if k != "hardening"})


def test_non_convergence_is_flagged_and_stress_admissible():
    props = LAW.pack(LAW.resolve({**THESIS, "return_max_iterations": 1}))
    pt = CapPoint(props)
    sig, h = pt.step(np.diag([math.exp(-0.5), 1, 1]))
    assert h[H["return_failed"]] == 1.0, "an unconverged return must set return_failed"
    p, q = p_q(sig)
    fs, fc, pa, ds = surfaces(p, q, h[H["eps_vol_pl"]])
    assert fs <= 1e-7 * ds and (p < pa or fc <= 1e-7 * R * ds), "stress kept on/inside the surface (1e-7)"
    sig, h = pt.step(np.diag([math.exp(-0.5), 1, 1]))  # a later (elastic) step keeps the flag
    assert h[H["return_failed"]] == 1.0
    # bad kinematics: inverted element
    hn, s = np.zeros_like(h), np.zeros(6)
    c = dp_cap.update(PROPS, np.eye(3), -np.eye(3), 0.0, LAW.history_init(PROPS), hn, s, np.zeros(WORK_SIZE))
    assert c == -1.0 and hn[H["return_failed"]] == 1.0 and np.all(s == 0.0)


def test_geostatic_initial_history():
    sv = np.array([-60.0, -60.0, -120.0, 0.0, 0.0, 0.0])  # inside the initial cap (p = 80 Pa)
    h = dp_cap.initial_history_from_stress(PROPS, sv)
    assert h[H["eps_vol_pl"]] == 0.001
    pt = CapPoint(PROPS, h)
    assert np.max(np.abs(pt.sig - sv)) <= 1e-9 * 120, "F = I returns the initial stress (1e-9 rel.)"
    assert pt.trial(np.eye(3))[1][H["active_surface"]] == ELASTIC
    # self-weight at 0.15 m (about 300 Pa vertical) lies outside the initial cap: the cap is moved out
    sv = np.array([-150.0, -150.0, -300.0, 0.0, 0.0, 0.0])
    with pytest.raises(ValueError):
        dp_cap.initial_history_from_stress(PROPS, sv, adjust_cap=False)
    h = dp_cap.initial_history_from_stress(PROPS, sv)
    assert h[H["eps_vol_pl"]] > 0.001
    pt = CapPoint(PROPS, h)
    assert np.max(np.abs(pt.sig - sv)) <= 1e-9 * 300, "geostatic stress carried (1e-9 rel.)"
    p, q = p_q(pt.sig)
    fs, fc, pa, ds = surfaces(p, q, h[H["eps_vol_pl"]])
    assert abs(fc) <= 1e-6 * R * ds, "moved cap passes through the geostatic stress (1e-6 R ds)"
    sig, hn, _ = pt.trial(np.diag([1 + 1e-5, 1, 1]))  # a small unloading stays elastic
    assert hn[H["active_surface"]] == ELASTIC
    with pytest.raises(ValueError, match="shear"):
        dp_cap.initial_history_from_stress(PROPS, [0.0, 0.0, -200e3, 0.0, 0.0, 0.0])


def test_cap_path_csv_and_rows(tmp_path):
    f = tmp_path / "c.csv"
    rows = run_cap_path(THESIS, "confined", 0.5, 20, unload_at=[0.25], csv_path=f)
    n_ul = max(5, 20 // 10)
    assert rows.shape == (21 + 2 * n_ul, 9)
    lines = f.read_text().splitlines()
    assert lines[0] == "eps_axial,eps_vol,p,q,sigma11,sigma22,sigma33,eps_vol_pl,density"
    assert len(lines) == rows.shape[0] + 1
    data = np.loadtxt(f, delimiter=",", skiprows=1)
    assert np.allclose(data, rows, rtol=1e-9, atol=1e-9)
    dens = rows[:, COLUMNS.index("density")]
    assert np.allclose(dens, 200.0 * np.exp(rows[:, COLUMNS.index("eps_vol")]), rtol=1e-12), "rho0/J"
    assert rows[-1, 0] == pytest.approx(0.5, rel=1e-12)
    assert len(run_cap_path(THESIS, "hydrostatic", 0.3, 10)) == 11
    with pytest.raises(ValueError, match="path"):
        run_cap_path(THESIS, "biaxial", 0.3, 10)
    with pytest.raises(ValueError, match="confining_pa"):
        run_cap_path(THESIS, "confined", 0.3, 10, confining_pa=1e3)


def test_transition_surface_alpha_positive():
    """alpha > 0: states on Fs, Ft or Fc (written out from docs/snow_cap.md section 1) within 1e-9 of the surface size;
    triaxial failure then lies on the transition, at most alpha (1/cos(beta) - 1) ds below the line."""
    al = 0.05
    props = LAW.pack(LAW.resolve({**NOCUT, "alpha": al}))  # the transition lies on the tension side
    cb = math.cos(math.radians(22.53))
    c = 1 + al - al / cb
    seen = set()
    paths = (random_path(), pure_shear(0.05, 20),
             [np.diag([math.exp(0.02 * k / 20), 1, 1]) for k in range(1, 21)])
    for Fs in paths:
        sig, hist = run_F(Fs, props)
        for s, h in zip(sig, hist):
            p, q = p_q(s)
            pa = (pb_ref(h[H["eps_vol_pl"]]) - R * D) / (1 + R * TANB)
            ds = D + pa * TANB
            surf = int(h[H["active_surface"]])
            seen.add(surf)
            f = {SHEAR: (q - p * TANB - D) / ds,
                 CAP: (math.sqrt((p - pa) ** 2 + (R * q / c) ** 2) - R * ds) / (R * ds),
                 CORNER: (math.hypot(p - pa, q - (1 - al / cb) * ds) - al * ds) / (al * ds),
                 }.get(surf, 0.0)
            assert abs(f) <= 1e-9, f"alpha = {al}: state off its surface {surf} by {f:.2e} (tol 1e-9)"
            assert h[H["return_failed"]] == 0.0
    assert {SHEAR, CAP, CORNER} <= seen, f"saw only {sorted(seen)}"
    res = drive_cap_path({**THESIS, "alpha": al}, "triaxial", 0.2, 40, confining_pa=50e3)
    p, q = res.rows[-1, COLUMNS.index("p")], res.rows[-1, COLUMNS.index("q")]
    pa = (pb_ref(res.history[-1, H["eps_vol_pl"]]) - R * D) / (1 + R * TANB)
    gap = al * (1 / cb - 1) * (D + pa * TANB)
    assert D + p * TANB - gap * (1 + 1e-6) <= q <= D + p * TANB, "triaxial failure on the rounded corner"


def test_eigen_solver_accuracy():
    """eig_sym3 against numpy on random, near-double and triple eigenvalues: reconstruction and
    orthogonality within 1e-14 relative to |A| (closed form, no iteration)."""
    rng = np.random.default_rng(7)
    worst_rec, worst_orth = 0.0, 0.0
    for k in range(3000):
        kind = k % 5
        if kind == 0:
            d = 1 + rng.normal(size=3) * rng.choice([1e-1, 1e-4, 1e-8, 1e-12])
        elif kind == 1:
            e = rng.normal() * 1e-3
            d = np.array([1 + e, 1 + e, 1 + e + rng.normal() * rng.choice([1e-1, 1e-6, 1e-13, 0.0])])
        elif kind == 2:
            d = np.exp(rng.normal(size=3) * 2)
        elif kind == 3:
            d = np.full(3, rng.uniform(0.1, 3.0))
        else:
            d = 1 + np.array([1e-9, -1e-9, 0.0]) * rng.normal()
        Q, _ = np.linalg.qr(rng.normal(size=(3, 3))) if k % 2 else (np.eye(3), None)
        A = Q @ np.diag(d) @ Q.T
        A = 0.5 * (A + A.T)
        r = eig_sym3(A[0, 0], A[1, 1], A[2, 2], A[0, 1], A[1, 2], A[0, 2])
        lam = r[0] + np.array(r[1:4])
        V = np.array(r[4:]).reshape(3, 3)
        sc = np.abs(A).max()
        worst_rec = max(worst_rec, np.abs(V @ np.diag(lam) @ V.T - A).max() / sc)
        worst_orth = max(worst_orth, np.abs(V.T @ V - np.eye(3)).max())
        assert np.abs(np.sort(lam) - np.linalg.eigvalsh(A)).max() <= 1e-14 * sc, "eigenvalues (1e-14)"
    assert worst_rec <= 1e-14 and worst_orth <= 1e-14, (worst_rec, worst_orth)


# --- tension cutoff --------------------------------------------------------------------------------
def _dissipation_increments(sig, hist, h0):
    """Plastic work increments p d(eps_vol_pl) + q d(eps_shear_pl) (compression + for p, eps_vol_pl)."""
    out, prev = [], h0
    for s, h in zip(sig, hist):
        p, q = p_q(s)
        out.append(p * (h[H["eps_vol_pl"]] - prev[H["eps_vol_pl"]]) + q * (h[H["eps_shear_pl"]] - prev[H["eps_shear_pl"]]))
        prev = h
    return np.array(out)


def test_tension_cutoff_closed_form_and_negative_control():
    """Hydrostatic tension and confined extension with p >= -t (t = 0 default, and t = 5 kPa): the mean
    stress never goes below -t; once on the cutoff p = -t exactly (1e-9 t + 1e-9 Pa) and the plastic
    volumetric strain is the imposed volumetric strain beyond the elastic limit, eps_vol_pl = eps_vol_pl0
    + (eps_v - t/K) (eps_v = -ln J, closed form, 1e-10); dissipation >= 0. Negative control: with the
    cutoff off (inf) the same paths carry more than 50 kPa of mean tension."""
    Kb, G = LAW.moduli(VALS)
    for t in (0.0, 5000.0):
        par = {**THESIS, "tension_cutoff_pa": t}
        props = LAW.pack(LAW.resolve(par))
        h0 = LAW.history_init(props)
        # hydrostatic tension: F = exp(X/3) I, eps_v = -X (compression +)
        Fs = [np.eye(3) * math.exp(0.02 * k / 40 / 3) for k in range(1, 41)]
        sig, hist = run_F(Fs, props)
        for k, (s, h) in enumerate(zip(sig, hist)):
            p, q = p_q(s)
            assert p >= -t - 1e-9 * t - 1e-9, f"t = {t}: hydrostatic step {k}: p = {p} below the cutoff"
            ev = -0.02 * (k + 1) / 40  # imposed volumetric log strain, compression +
            if ev * Kb < -t:  # beyond the elastic limit p = -t
                assert abs(p + t) <= 1e-9 * t + 1e-9, f"t = {t}: step {k}: p = {p} not on the cutoff"
                assert h[H["active_surface"]] == TENSION
                want = 0.001 + (ev + t / Kb)
                assert abs(h[H["eps_vol_pl"]] - want) <= 1e-10, \
                    f"t = {t}: step {k}: eps_vol_pl {h[H['eps_vol_pl']]:.12g} vs closed form {want:.12g}"
            assert q <= 1e-9 * max(t, 1.0), "hydrostatic: q = 0"
        assert np.all(_dissipation_increments(sig, hist, h0) >= -1e-12), "dissipation >= 0"
        # confined extension (the review's path): the old law carried 57 kPa of mean tension
        res = drive_cap_path(par, "confined", -0.03, 30)
        p = res.rows[:, COLUMNS.index("p")]
        assert p.min() >= -t - 1e-9 * t - 1e-9, f"t = {t}: confined extension p min {p.min()} < -t"
        assert np.any(res.history[:, H["active_surface"]] == TENSION)
        assert abs(p[-1] + t) <= 1e-9 * t + 1e-9, "confined extension ends on the cutoff"
        for k in range(1, len(res.rows)):
            s, h = res.sigma[k], res.history[k]
            pk, qk = p_q(s)
            fs, fc, pa, ds = surfaces(pk, qk, h[H["eps_vol_pl"]])
            assert fs <= 1e-7 * ds and (pk < pa or fc <= 1e-7 * R * ds), f"row {k}: state outside the surface"
        assert np.all(_dissipation_increments(res.sigma[1:], res.history[1:], res.history[0]) >= -1e-9)
        assert np.all(np.diff(res.history[:, H["eps_vol_pl"]]) <= 1e-15), "extension dilates (eps_vol_pl down)"
    # negative control: cutoff off
    for path, X in (("confined", -0.03), ("hydrostatic", -0.01)):
        res = drive_cap_path(NOCUT, path, X, 30)
        assert res.rows[:, COLUMNS.index("p")].min() < -50e3, f"{path}: without the cutoff tension exceeds it"


def test_tension_cutoff_leaves_compressive_paths_bitwise():
    """Hydrostatic, confined and triaxial compression never reach p < 0: the default cutoff (0) and the
    law with the cutoff off give bit-identical rows and histories. Unconfined compression (triaxial at
    P = 0) starts at p = 0, where the driver's lateral-stress root solve probes trial states with
    p ~ -1e-11 Pa: there the rows agree to 1e-13 of max |sigma| (seen 3e-15), not bitwise."""
    for path, X, n, kw in (("hydrostatic", 1.2, 60, {}), ("confined", 1.2, 60, {}),
                           ("triaxial", 0.2, 20, {"confining_pa": 50e3})):
        a = drive_cap_path(THESIS, path, X, n, **kw)
        b = drive_cap_path(NOCUT, path, X, n, **kw)
        assert np.array_equal(a.rows, b.rows) and np.array_equal(a.history, b.history), path
    a = drive_cap_path(THESIS, "triaxial", 0.1, 20, confining_pa=0.0)
    b = drive_cap_path(NOCUT, "triaxial", 0.1, 20, confining_pa=0.0)
    sc = np.abs(b.sigma).max()
    assert np.abs(a.sigma - b.sigma).max() <= 1e-13 * sc, "unconfined compression (1e-13)"
    assert np.abs(a.history[:, H["eps_vol_pl"]] - b.history[:, H["eps_vol_pl"]]).max() <= 1e-13


# --- porous elasticity -----------------------------------------------------------------------------
POROUS = {"preset": "thesis_fresh_snow_porous"}
A_POR = (917.0 / 200.0) / 0.005  # (1 + e0)/kappa with e0 = 917/rho0 - 1
PT = 11.376


def test_porous_pressure_volume_closed_form():
    """Elastic hydrostatic loading and unloading with porous elasticity: Abaqus's
    kappa/(1 + e0) ln((p0 + pt)/(p + pt)) = J^el - 1 (p0 = 0) within 1e-6 relative, J^el from b_e;
    on the first (elastic) range J^el = J. The wave speed uses the current tangent
    K_t = (1 + e0)/kappa (p + pt) J^el (1e-9)."""
    props = LAW.pack(LAW.resolve(POROUS))
    # elastic range below pb(0.001) = 198 Pa: J^el = J
    pt_ = CapPoint(props)
    for k in range(1, 21):
        J = 1.0 - 0.0028 * k / 20
        sig, h = pt_.step(np.eye(3) * J ** (1 / 3))
        p, q = p_q(sig)
        assert h[H["active_surface"]] == ELASTIC
        lhs = 0.005 / (917 / 200) * math.log(PT / (p + PT))
        assert abs(lhs - (J - 1)) <= 1e-6 * abs(J - 1), f"porous p-J: {lhs} vs {J - 1}"
        Kt = A_POR * (p + PT) * J
        G = 3 * (1 - 0.6) / (2 * 1.3) * Kt
        c = math.sqrt((Kt + 4 * G / 3) / (200 / J))
        assert abs(pt_.c - c) <= 1e-9 * c, "wave speed from the current tangent (1e-9)"
    # compact to ~0.3 MPa, then unload elastically: the unloading curve follows the closed form in J^el
    res = drive_cap_path(POROUS, "hydrostatic", 0.9, 90, unload_at=[0.9])
    n = 0
    for k in range(len(res.rows)):
        if res.phase[k] != 2:  # UNLOAD rows
            continue
        be = res.history[k, H["be11"]:H["be11"] + 6]
        B = np.array([[be[0], be[3], be[5]], [be[3], be[1], be[4]], [be[5], be[4], be[2]]])
        Jel = math.sqrt(np.linalg.det(B))
        p = res.rows[k, COLUMNS.index("p")]
        lhs = 0.005 / (917 / 200) * math.log(PT / (p + PT))
        assert abs(lhs - (Jel - 1)) <= 1e-6 * abs(Jel - 1) + 1e-15, f"unloading row {k}: {lhs} vs {Jel - 1}"
        n += 1
    assert n >= 8
    # the cap still holds: hydrostatic p follows the hardening table (1 %)
    p = res.rows[res.phase == 1, COLUMNS.index("p")]
    evp = res.history[res.phase == 1, H["eps_vol_pl"]]
    sel = evp > 0.01
    ref = np.array([pb_ref(e) for e in evp[sel]])
    assert np.max(np.abs(p[sel] - ref) / ref) <= 0.01, "porous hydrostatic on the cap (1 %)"
    # negative control: the log-strain law misses the porous relation by far
    res0 = drive_cap_path(THESIS, "hydrostatic", 0.0028, 10)
    p0 = res0.rows[-1, COLUMNS.index("p")]
    lhs = 0.005 / (917 / 200) * math.log(PT / (p0 + PT))
    assert abs(lhs - (math.exp(-0.0028) - 1)) > 0.1 * 0.0028


def test_porous_option_off_is_bitwise_and_porous_objective():
    """elasticity = 'log_strain' with the porous keys set is bit-identical to the old law; the porous
    law is objective (superposed rotation, 1e-8) and stays on its surfaces, dissipation >= 0."""
    base = [np.diag([math.exp(-0.4 * k / 40), 1, 1]) for k in range(1, 41)] + random_path(80, seed=5)
    s0, h0 = run_F(base, PROPS)
    props_keys = LAW.pack(LAW.resolve({**THESIS, "porous_kappa": 0.01, "porous_tensile_limit_pa": 50.0,
                                       "porous_shear_modulus": 1e5}))
    s1, h1 = run_F(base, props_keys)
    assert np.array_equal(s0, s1) and np.array_equal(h0, h1), "log_strain with porous keys != old law"
    props = LAW.pack(LAW.resolve(POROUS))
    Qs = [rot((1.0, 2.0, 3.0), 0.1 * (k + 1)) for k in range(len(base))]
    sa, ha = run_F(base, props)
    sb, hb = run_F([Q @ F for Q, F in zip(Qs, base)], props)
    for k in range(len(base)):
        pa_, qa = p_q(sa[k])
        pb_, qb = p_q(sb[k])
        sc = abs(pa_) + qa + 1.0
        assert abs(pa_ - pb_) <= 1e-8 * sc and abs(qa - qb) <= 1e-8 * sc, f"porous step {k}: not objective"
        Sa = np.array([[sa[k][0], sa[k][3], sa[k][5]], [sa[k][3], sa[k][1], sa[k][4]], [sa[k][5], sa[k][4], sa[k][2]]])
        Sb = np.array([[sb[k][0], sb[k][3], sb[k][5]], [sb[k][3], sb[k][1], sb[k][4]], [sb[k][5], sb[k][4], sb[k][2]]])
        assert np.max(np.abs(Sb - Qs[k] @ Sa @ Qs[k].T)) <= 1e-8 * sc
        surf = int(ha[k, H["active_surface"]])
        check_state(pa_, qa, ha[k, H["eps_vol_pl"]], surf, f"porous step {k}")
        assert ha[k, H["return_failed"]] == 0.0 and np.all(np.isfinite(sa[k]))
    assert np.all(_dissipation_increments(sa, ha, LAW.history_init(props)) >= -1e-9)


@pytest.mark.parametrize("change, key", [
    ({"tension_cutoff_pa": -1.0}, "tension_cutoff_pa"),
    ({"tension_cutoff_pa": "none"}, "tension_cutoff_pa"),
    ({"elasticity": "hencky"}, "elasticity"),
    ({"elasticity": "porous", "porous_kappa": 0.0}, "porous_kappa"),
    ({"elasticity": "porous", "porous_tensile_limit_pa": 0.0}, "porous_tensile_limit_pa"),
    ({"elasticity": "porous", "porous_void_ratio": -0.5}, "porous_void_ratio"),
    ({"elasticity": "porous", "porous_void_ratio": "auto"}, "porous_void_ratio"),
    ({"porous_shear_modulus": -3.0}, "porous_shear_modulus"),
])
def test_new_parameters_raise_with_key(change, key):
    with pytest.raises(MaterialError, match=key):
        LAW.resolve({**THESIS, **change})
