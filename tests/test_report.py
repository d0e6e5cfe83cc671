"""fesnow report on small synthetic run directories built here (marked "synthetic": true; their numbers
exercise the report's computations and are not results)."""
from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from fesnow.io.history import HistoryWriter
from fesnow.report import build_report, fit_smooth, is_studded, load_run
from fesnow.report.summary import SLIP_BANDS, loading_summary
from fesnow.traction import TRACTION_COLUMNS, FootprintAccumulator, slip_ratio

R_E = 0.35
FZ = 4500.0


def non_studded(s):
    """A smooth traction curve (magic-formula shape): odd, peak about 0.30 near s = +-0.2."""
    return 0.30 * np.sin(1.6 * np.arctan(6.0 * s))


def studded(s):
    """Studded: the non-studded curve times a smooth gain (1.15 at -1 up to 1.45 at +1)."""
    return non_studded(s) * (1.30 + 0.15 * s)


def _sweep(curve, n=600, noise=0.0, seed=0, T=0.09):
    """A thesis-style sweep: V 13.3 -> 0 while omega 0 -> 42 rad/s over T."""
    t = np.linspace(0.0, T, n)
    V = 13.3 * (1.0 - t / T)
    w = 42.0 * t / T
    s = slip_ratio(V, w, R_E)
    mu = curve(s) + noise * np.random.default_rng(seed).standard_normal(n)
    rr = 0.04 + 0.0 * s
    Fx = mu * FZ
    DP = Fx - rr * FZ
    rows = []
    for i in range(n):
        rows.append({"time_s": t[i], "slip": s[i], "V_mps": V[i], "omega_radps": w[i], "r_e_m": R_E,
                     "Fx_N": Fx[i], "Fz_N": FZ, "DP_N": DP[i], "RR_N": Fx[i] - DP[i],
                     "My_Nm": Fx[i] * R_E, "sinkage_m": 0.03, "contact_area_m2": 0.02, "Fx_Fz": mu[i],
                     "DP_Fz": DP[i] / FZ, "RR_Fz": (Fx[i] - DP[i]) / FZ, "axle_check_N": DP[i]})
    return rows


def _write_csv(path, rows):
    w = HistoryWriter(path.with_suffix(".h5"), path, time_key=list(rows[0])[0], flush_every=None)
    for r in rows:
        w.append(r)
    w.close()


def make_run(root, name, *, studded_flag, curve, stage, noise=0.0, seed=0, loading=False, footprint=False,
             top_level=True):
    d = root / name
    (d / "stages" / stage).mkdir(parents=True)
    _write_csv(d / "stages" / stage / "traction.csv", _sweep(curve, noise=noise, seed=seed))
    stages = [{"name": stage, "status": "completed", "steps": 1000, "wall_s": 12.0,
               "health": {"energy_error": 0.004, "hourglass_share": 0.02, "added_mass_kg": {"bead": 0.1,
                          "rim_strip": 0.05}, "eroded_mass_kg": 0.003, "max_penetration_m": 4e-4}}]
    if loading:
        (d / "stages" / "load").mkdir(parents=True)
        dd = np.linspace(0.0, 0.030, 31)
        F = 200e3 * dd + 1.0e6 * dd ** 2  # 200 N/mm tangent at 0
        _write_csv(d / "stages" / "load" / "loading.csv",
                   [{"time_s": i * 1e-3, "deflection_m": a, "Fz_N": b, "contact_area_m2": 5e-6 * b}
                    for i, (a, b) in enumerate(zip(dd, F))])
        stages.insert(0, {"name": "load", "status": "completed", "steps": 500, "wall_s": 3.0,
                          "criterion": {"ke_ratio": 1e-4, "residual": 1e-3, "converged": True,
                                        "ke_ratio_limit": 1e-3},
                          "health": {"energy_error": 0.08, "E_kin": 0.01, "E_int": 100.0}})
    if footprint:
        acc = FootprintAccumulator(nx=20, ny=12)
        xx, yy = np.meshgrid(np.linspace(-0.06, 0.06, 13), np.linspace(-0.08, 0.08, 17), indexing="ij")
        pos = np.column_stack([xx.ravel(), yy.ravel(), np.full(xx.size, -0.33)])
        fn = np.zeros_like(pos)
        fn[:, 2] = 20.0
        acc.add(1e-3, pos, np.zeros(3), fn, 0.1 * fn[:, [2, 0, 0]])
        acc.save(d / "stages" / stage / "footprint.npz")
    info = {"status": "completed", "synthetic": True, "tire_preset": "coarse", "stages": stages}
    if top_level:
        info["studded"] = studded_flag
    (d / "run.json").write_text(json.dumps(info))
    return d


def _band_mean_ratio(fs, fn, lo, hi):
    g = np.linspace(lo, hi, 20001)
    return np.mean(np.abs(fs(g))) / np.mean(np.abs(fn(g)))


def test_studded_classification():
    assert is_studded("roll", None, {"studded": True})
    assert not is_studded("roll", None, {"studded": False})
    assert is_studded("roll_extended", None, {})
    assert not is_studded("roll_retracted", None, {"studded": True})  # flush studs: the non-studded side
    assert not is_studded("roll_non_studded", None, {})
    assert not is_studded("rolling_unstudded", None, {})
    assert is_studded("roll_studded", None, {})
    assert not is_studded("roll", None, {})
    assert is_studded("roll", {"studded": True}, {"studded": False})
    assert not is_studded("roll_extended", {"studs": "retracted"}, {})


def test_report_computations(tmp_path):
    """Peak, slip at peak and band ratios against values computed by hand from the noise-free synthetic
    data; HTML, PNGs and JSON written."""
    a = make_run(tmp_path, "studded", studded_flag=True, curve=studded, stage="roll", loading=True,
                 footprint=True)
    b = make_run(tmp_path, "plain", studded_flag=False, curve=non_studded, stage="roll")
    meas = tmp_path / "measured.csv"
    meas.write_text("# synthetic overlay\nslip,mu,label\n0.1,0.25,rig A\n0.3,0.28,rig A\n-0.5,-0.3,rig B\n")
    out = tmp_path / "report"
    summ = build_report([a, b], out, measured=meas)

    # files
    assert (out / "index.html").exists() and (out / "summary.json").exists()
    js = json.loads((out / "summary.json").read_text())
    assert js["synthetic"] is True
    for f in js["figures"]:
        assert (out / f).stat().st_size > 1000
    assert {"traction_time.png", "Fx_Fz_vs_slip.png", "DP_Fz_vs_slip.png", "My_norm_vs_slip.png",
            "RR_Fz_vs_slip.png", "ratio_bands.png", "loading.png"} <= set(js["figures"])
    assert any(f.startswith("footprint_") for f in js["figures"])
    page = (out / "index.html").read_text()
    assert "SYNTHETIC DATA" in page and "studs are not resolved" in page and "Numerical health" in page

    # peaks: by hand from the samples (noise-free, so fit and raw agree)
    rows = load_run(a).series[0].data
    s, mu = rows["slip"], rows["Fx_Fz"]
    pos, neg = s >= 0, s <= 0
    hand_peak, hand_slip = mu[pos].max(), s[pos][np.argmax(mu[pos])]
    hand_brake = (-mu[neg]).max()
    r = js["runs"]["studded"]
    assert r["peak_traction_coeff"] == pytest.approx(hand_peak, abs=0.01)
    assert r["slip_at_peak"] == pytest.approx(hand_slip, abs=0.03)
    assert r["peak_braking_coeff"] == pytest.approx(hand_brake, abs=0.01)
    ser = js["series"]["studded/roll"]
    assert ser["peak_traction_coeff_raw"] == pytest.approx(hand_peak, rel=1e-12)
    lo, hi = ser["peak_traction_coeff_ci95"]
    assert lo <= ser["peak_traction_coeff"] <= hi
    assert ser["r_e_m"] == pytest.approx(R_E)

    # band ratios: studded/non-studded of the mean |Fx/Fz| per band, by hand from the true curves
    (pair,) = js["pairs"]
    assert pair["studded"] == "studded/roll" and pair["non_studded"] == "plain/roll"
    for label, lo_, hi_, _ in SLIP_BANDS:
        want = _band_mean_ratio(studded, non_studded, lo_, hi_)
        assert pair["ratio_studded_nonstudded"][label] == pytest.approx(want, rel=0.01), label
        c = pair["ratio_ci95"][label]
        assert c[0] <= pair["ratio_studded_nonstudded"][label] <= c[1]

    # loading: 200 N/mm + 1 N/mm^2 * d: secant at 4.5 kN by hand
    ld = js["loading"]["studded/load"]
    d45 = (-200e3 + math.sqrt(200e3 ** 2 + 4 * 1.0e6 * 4500.0)) / (2 * 1.0e6)
    assert ld["deflection_at_load_mm"] == pytest.approx(d45 * 1e3, rel=2e-3)
    assert ld["secant_stiffness_N_per_mm"] == pytest.approx(4.5 / d45, rel=2e-3)
    assert ld["in_reference_range"] is True

    # measured overlay compared where the fits cover it
    assert {m["measured"] for m in js["measured"]} == {"rig A", "rig B"}

    # health table: per stage, from run.json (added mass summed over parts), flags
    h = {row["stage"]: row for row in js["health"]["studded"]}
    assert h["roll"]["added_mass_kg"] == pytest.approx(0.15)
    assert h["roll"]["eroded_mass_kg"] == pytest.approx(0.003)
    assert h["load"]["kind"] == "quasi-static" and h["load"]["ke_ie_end"] == pytest.approx(1e-4)
    assert "energy balance" in h["load"]["flags"]
    assert summ["runs"]["plain"]["studded"] is False


def test_report_tolerates_missing(tmp_path):
    """A run without run.json, history or traction data, and one studded by stage name only."""
    (tmp_path / "empty").mkdir()
    c = make_run(tmp_path, "named", studded_flag=True, curve=studded, stage="roll_extended", top_level=False)
    js = build_report([tmp_path / "empty", c], tmp_path / "rep", plots_on=False)
    assert js["series"]["named/roll_extended"]["studded"] is True
    assert js["pairs"] == []
    assert js["health"]["empty"] == []


def test_partial_slip_range_bands(tmp_path):
    """A series covering only part of the slip range: bands outside it give no ratio."""
    a = make_run(tmp_path, "s", studded_flag=True, curve=studded, stage="roll")
    b = make_run(tmp_path, "n", studded_flag=False, curve=non_studded, stage="roll")
    tr = b / "stages" / "roll" / "traction.csv"
    lines = tr.read_text().splitlines()
    head, body = lines[0], lines[1:]
    slip_col = head.split(",").index("slip")
    keep = [ln for ln in body if float(ln.split(",")[slip_col]) >= -0.1]
    tr.write_text("\n".join([head] + keep) + "\n")
    (b / "stages" / "roll" / "traction.h5").unlink()
    js = build_report([a, b], tmp_path / "rep", plots_on=False)
    r = js["pairs"][0]["ratio_studded_nonstudded"]
    assert r["[-1,-0.5)"] is None
    assert r["[0.5,1]"] == pytest.approx(_band_mean_ratio(studded, non_studded, 0.5, 1.0), rel=0.01)


def test_fit_band_contains_truth_and_no_wiggles():
    """A noisy known curve: the simultaneous 95 % band contains the whole truth, the pointwise band
    covers it at about 95 % of the points on average, and the fit has the truth's two extrema only (no
    invented wiggles)."""
    x = np.linspace(-1.0, 1.0, 500)
    truth = non_studded
    g = np.linspace(-1.0, 1.0, 401)
    cover = []
    for seed in range(8):
        y = truth(x) + 0.03 * np.random.default_rng(seed).standard_normal(x.size)
        f = fit_smooth(x, y)
        lo, hi = f.band(g)
        cover.append(np.mean((lo <= truth(g)) & (truth(g) <= hi)))
        if seed == 7:
            lo, hi = f.band(g, simultaneous=True)
            assert np.all((lo <= truth(g)) & (truth(g) <= hi))
            assert np.max(np.abs(f(g) - truth(g))) < 0.03
            d = np.diff(f(np.linspace(-1, 1, 4001)))
            assert np.sum(np.sign(d[1:]) != np.sign(d[:-1])) == 2
    assert np.mean(cover) >= 0.9
    # serially correlated noise: still no invented wiggles, and the band knows the noise is correlated
    e = np.zeros(x.size)
    rng = np.random.default_rng(3)
    for i in range(1, x.size):
        e[i] = 0.8 * e[i - 1] + 0.02 * rng.standard_normal()
    f2 = fit_smooth(x, truth(x) + e)
    d2 = np.diff(f2(np.linspace(-1, 1, 4001)))
    assert np.sum(np.sign(d2[1:]) != np.sign(d2[:-1])) == 2
    assert f2.tau > 2.0


def test_loading_summary_short_curve():
    t = {"deflection_m": np.array([0.0, 0.01]), "Fz_N": np.array([0.0, 2000.0])}
    s = loading_summary(t)
    assert s["secant_stiffness_N_per_mm"] is None and s["max_load_N"] == 2000.0


def test_traction_csv_columns_are_the_contract(tmp_path):
    d = make_run(tmp_path, "x", studded_flag=False, curve=non_studded, stage="roll")
    head = (d / "stages" / "roll" / "traction.csv").read_text().splitlines()[0].split(",")
    assert tuple(head[:len(TRACTION_COLUMNS)]) == TRACTION_COLUMNS


def test_cli_report(tmp_path, capsys):
    from fesnow.cli import main
    a = make_run(tmp_path, "s", studded_flag=True, curve=studded, stage="roll")
    b = make_run(tmp_path, "n", studded_flag=False, curve=non_studded, stage="roll")
    assert main(["report", str(a), str(b), "--out", str(tmp_path / "rep"), "--no-plots"]) == 0
    assert (tmp_path / "rep" / "index.html").exists()
    assert "summary.json" in capsys.readouterr().out


@pytest.mark.parametrize("damage", ["cut", "header", "garbage", "run_json", "not_a_run"])
def test_report_never_drops_data_silently(tmp_path, capsys, damage):
    """A traction table cut mid-line, header-only or garbage, a truncated run.json and a directory that is
    not a run: each is listed as a problem in the report and summary.json, and the command exits 3 unless
    --allow-partial (negative control: the undamaged pair exits 0 with no problem)."""
    from fesnow.cli import main
    a = make_run(tmp_path, "s", studded_flag=True, curve=studded, stage="roll")
    b = make_run(tmp_path, "n", studded_flag=False, curve=non_studded, stage="roll")
    assert main(["report", str(a), str(b), "--out", str(tmp_path / "ok"), "--no-plots"]) == 0
    assert json.loads((tmp_path / "ok" / "summary.json").read_text())["problems"] == []
    f = b / "stages" / "roll" / "traction.csv"
    dirs = [a, b]
    if damage == "cut":
        text = f.read_text()
        f.write_text(text[: len(text) // 2 + 7])
    elif damage == "header":
        f.write_text(f.read_text().splitlines()[0] + "\n")
    elif damage == "garbage":
        f.write_bytes(b"\x00\x13garbage,,\n\xff\xfe")
    elif damage == "run_json":
        rj = a / "run.json"
        rj.write_text(rj.read_text()[:40])
    else:
        (tmp_path / "junk").mkdir()
        dirs.append(tmp_path / "junk")
    capsys.readouterr()
    assert main(["report", *map(str, dirs), "--out", str(tmp_path / "rep"), "--no-plots"]) == 3
    err = capsys.readouterr().err
    assert "data not read" in err
    js = json.loads((tmp_path / "rep" / "summary.json").read_text())
    assert len(js["problems"]) >= 1
    assert "DATA NOT READ" in (tmp_path / "rep" / "index.html").read_text()
    assert main(["report", *map(str, dirs), "--out", str(tmp_path / "rep2"), "--no-plots",
                 "--allow-partial"]) == 0


def test_road_agreement_flags_a_difference_beyond_the_scatter():
    """Free-rolling windows of two tires agree when their means differ by less than the combined window
    scatter; a shifted RR/Fz (the negative control) and a 3 % stiffer tire do not."""
    from fesnow.report.summary import agreement, free_rolling_summary
    w = {"mode": "free_rolling", "r_e_m": 0.3695, "r_e_spread": 0.02, "load_error": 0.001, "V_omega_drift": 0.01}
    for c, (m, s) in {"Fz_N": (4500.0, 25.0), "Fx_Fz": (-0.002, 0.008), "DP_Fz": (-0.002, 0.008),
                      "RR_Fz": (-0.0002, 0.0006), "My_Nm": (-3.0, 12.0)}.items():
        w[f"mean_{c}"], w[f"std_{c}"] = m, s
    a = free_rolling_summary(w)
    b = free_rolling_summary({**w, "mean_RR_Fz": -0.0002 + 0.0005, "r_e_m": 0.3700})
    ok = agreement(a, b, 183.8, 183.3)
    assert ok["agree"] and ok["channels"]["vertical_stiffness"]["agree"]
    far = agreement(a, free_rolling_summary({**w, "mean_RR_Fz": 0.002}), 183.8, 183.3)
    assert not far["agree"] and not far["channels"]["RR_Fz"]["agree"] and far["channels"]["Fz_N"]["agree"]
    assert not agreement(a, b, 183.8 * 1.03, 183.8)["agree"]


# --------------------------------------------------------------------------- steady points of a sweep
def _ar1(n, rho, sd, rng):
    e = rng.standard_normal(n) * sd * math.sqrt(1.0 - rho * rho)
    y = np.empty(n)
    y[0] = rng.standard_normal() * sd
    for i in range(1, n):
        y[i] = rho * y[i - 1] + e[i]
    return y


def _sweep_point(root, h, studs, slip, gain, seed):
    """One synthetic point of a steady-slip sweep, ``root/runs/<h>``: a 'slip' stage whose window (the
    last 60 of 100 samples) has H/Fz = gain * non_studded(slip) plus AR(1) noise (rho 0.6)."""
    d = root / "runs" / h
    (d / "stages" / "slip").mkdir(parents=True)
    rng = np.random.default_rng(seed)
    t = np.linspace(0.0, 0.28, 100)
    mu = gain * non_studded(slip) + _ar1(100, 0.6, 0.01, rng)
    dp = mu - 0.2 + _ar1(100, 0.6, 0.01, rng)
    rows = [{"time_s": t[i], "slip": slip, "V_mps": 2.5, "omega_radps": 7.0, "r_e_m": R_E, "Fx_N": mu[i] * FZ,
             "Fz_N": FZ, "DP_N": dp[i] * FZ, "RR_N": (mu[i] - dp[i]) * FZ, "My_Nm": mu[i] * FZ * R_E,
             "sinkage_m": 0.07, "contact_area_m2": 0.03, "Fx_Fz": mu[i], "DP_Fz": dp[i], "RR_Fz": mu[i] - dp[i],
             "axle_check_N": dp[i] * FZ} for i in range(100)]
    _write_csv(d / "stages" / "slip" / "traction.csv", rows)
    st = {"name": "slip", "status": "completed", "steps": 28000, "wall_s": 900.0,
          "wheel": {"mode": "steady_slip", "measure_window_s": [float(t[40]), float(t[-1])], "studs": studs}}
    built = "none" if studs == "none" else "retracted"  # as the steady study builds them (extended later)
    (d / "run.json").write_text(json.dumps({"status": "completed", "synthetic": True, "tire_preset": "coarse",
                                            "studs": built, "stages": [st]}))
    return d


@pytest.mark.parametrize("gain", [1.3, 1.0])
def test_sweep_points_merge_and_compare_point_by_point(tmp_path, gain):
    """The points of one steady-slip sweep merge into one series per tire, and the report compares the
    two tires point by point: the studded/non-studded ratio interval covers the true gain and the
    difference interval excludes 0 for a 30 % gain; with no gain (the negative control) the difference
    interval holds 0 at every point."""
    root = tmp_path / "steady"
    root.mkdir()
    (root / "sweep.json").write_text("{}")
    slips = [-0.2, -0.1, 0.1, 0.2, 0.5]
    dirs = [_sweep_point(root, f"n{i}", "none", s, 1.0, 10 + i) for i, s in enumerate(slips)]
    dirs += [_sweep_point(root, f"e{i}", "extended", s, gain, 20 + i) for i, s in enumerate(slips)]
    summ = build_report(dirs, tmp_path / "rep", plots_on=False)
    assert {"steady/steady_none", "steady/steady_extended"} <= set(summ["series"])
    assert not any(k.startswith(("n0/", "e0/")) for k in summ["series"])  # merged, not one per run
    pair = next(p for p in summ["pairs"] if p["studded"] == "steady/steady_extended")
    pts = pair["points"]
    assert [round(p["slip"], 3) for p in pts] == slips
    for p in pts:
        h = p["Fx_Fz"]
        lo, hi = h["difference_ci95"]
        if gain == 1.0:
            assert lo < 0.0 < hi
        else:
            assert h["ratio_ci95"][0] < gain < h["ratio_ci95"][1]
            assert lo > 0.0 if h["non_studded"] > 0 else hi < 0.0
    assert summ["runs"]["e0"]["series"] == ["steady/steady_extended"]
    assert all(p["Fx_Fz"]["steady"] for p in pts)  # stationary noise: no window drifts


def test_a_drifting_window_is_not_steady_and_its_interval_widens():
    """A window whose H/Fz rises by 0.05 over it is reported as a trend (not steady), and its interval
    is wider than the same noise's without the trend, which is steady."""
    from fesnow.report.points import window_stats
    rng = np.random.default_rng(3)
    t = np.linspace(0.2, 0.28, 41)
    noise = _ar1(41, 0.5, 0.005, rng)
    flat = window_stats({"slip": np.full(41, 0.2), "time_s": t, "Fx_Fz": 0.25 + noise}, "s", "r")["Fx_Fz"]
    drift = window_stats({"slip": np.full(41, 0.2), "time_s": t,
                          "Fx_Fz": 0.25 + 0.05 * (t - 0.2) / 0.08 + noise}, "s", "r")["Fx_Fz"]
    assert flat["steady"] and abs(flat["trend"]) < 0.01
    assert not drift["steady"] and drift["trend"] == pytest.approx(0.05, abs=0.01)
    assert drift["se"] > 2.0 * flat["se"]


def test_window_mean_interval_covers_with_serial_correlation():
    """The window mean's 95 % interval (report.points) covers the true mean of AR(1) noise (rho 0.7) in
    about 95 % of windows, and Fieller's ratio interval covers the true ratio; the plain sd/sqrt(n)
    interval, which ignores the correlation (the negative control), covers far less often."""
    from fesnow.report.points import _fieller, _tq, window_stats
    rng = np.random.default_rng(5)
    hit = naive = ratio_hit = 0
    N = 400
    for _ in range(N):
        a = window_stats({"slip": np.zeros(80), "Fx_Fz": 0.3 + _ar1(80, 0.7, 0.02, rng)}, "s", "r")["Fx_Fz"]
        b = window_stats({"slip": np.zeros(80), "Fx_Fz": 0.2 + _ar1(80, 0.7, 0.02, rng)}, "s", "r")["Fx_Fz"]
        q = _tq(a, b)
        hit += abs(a["mean"] - 0.3) <= q * a["se"]
        naive += abs(a["mean"] - 0.3) <= 1.96 * a["se"] * math.sqrt(a["n_eff"] / 80)
        ci = _fieller(a, b, q)
        ratio_hit += ci is not None and ci[0] <= 1.5 <= ci[1]
    assert 0.90 <= hit / N <= 0.99
    assert 0.90 <= ratio_hit / N <= 0.995
    assert naive / N < 0.80


def test_health_flags_an_unsettled_window():
    """A steady window whose load is 3 % off the set load, a torque-free window whose V/omega drifts
    1.5 %, or a window whose H/Fz changes by 0.05 is flagged in the health table; 1 %, 0.6 % and 0.01
    (the tolerances are 2 %, 1 % and 0.02) are not. A stage whose deepest penetration is 0.7 of the
    element depth (limit 0.1), that tracked a sudden penetration or that eroded snow is flagged; 0.04,
    none tracked and no erosion are not."""
    from fesnow.report.data import RunData, health_rows
    st = [{"name": "slip", "status": "completed", "wheel": {"mode": "steady_slip", "load_error": 0.03}},
          {"name": "run_in", "status": "completed", "wheel": {"mode": "free_rolling", "load_error": 0.01,
                                                              "V_omega_drift": 0.015}},
          {"name": "ok", "status": "completed", "wheel": {"mode": "free_rolling", "load_error": 0.01,
                                                          "V_omega_drift": 0.006, "H_Fz_drift": 0.01}},
          {"name": "brake", "status": "completed", "wheel": {"mode": "steady_slip", "load_error": 0.01,
                                                             "H_Fz_drift": -0.05}},
          {"name": "sweep", "status": "completed", "health": {"max_penetration_ratio": 0.7, "eroded_mass_kg": 0.0064,
                                                               "contact": {"a": {"max_tracked_penetration_m": 0.0},
                                                                           "b": {"max_tracked_penetration_m": 0.0071}}}},
          {"name": "roll", "status": "completed", "health": {"max_penetration_ratio": 0.04, "eroded_mass_kg": 0.0,
                                                              "contact": {"a": {"max_tracked_penetration_m": 0.0}}}}]
    rows = {r["stage"]: r["flags"] for r in health_rows(RunData(Path("x"), "x", {"stages": st}))}
    assert rows == {"slip": "load off", "run_in": "V/omega drifting", "ok": "", "brake": "H drifting",
                    "sweep": "deep penetration, sudden penetration tracked, snow eroded", "roll": ""}
