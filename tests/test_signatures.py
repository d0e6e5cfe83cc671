"""Effect signatures on the tread-block drag (fesnow.gap.signatures, docs/effects.md "Signatures")."""
from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from fesnow.gap import signatures as sg

CASES = Path(__file__).resolve().parents[1] / "cases"


def _w(cells: dict) -> dict:
    return {(c, r): v for (c, r), v in cells.items()}


def test_rows_z_and_moves():
    base = _w({("Fx_N", "steady"): (-10.0, 0.3), ("sinkage_m", "steady"): (1e-3, 0.0)})
    runs = {("a", 1.0, 1.0): _w({("Fx_N", "steady"): (-8.0, 0.4), ("sinkage_m", "steady"): (1e-3, 0.0)})}
    rows = {(r["channel"], r["region"]): r for r in sg.signature_rows(base, runs)}
    r = rows[("Fx_N", "steady")]
    assert r["delta"] == pytest.approx(2.0) and r["se_delta"] == pytest.approx(0.5) and r["z"] == pytest.approx(4.0)
    assert r["moves"] and r["delta_rel"] == pytest.approx(0.2)
    assert rows[("sinkage_m", "steady")]["z"] == 0.0 and not rows[("sinkage_m", "steady")]["moves"]


def _rows(z: dict) -> list[dict]:
    return [{"effect": e, "strength": 1.0, "factor": 1.0, "channel": c, "region": reg, "z": v, "delta": v, "moves": abs(v) > 2}
            for e, cells in z.items() for (c, reg), v in cells.items()]


def test_alike_pairs_need_parallel_moves():
    z = {"a": {("Fx_N", "steady"): -6.0, ("mu_apparent", "steady"): -7.0},
         "b": {("Fx_N", "steady"): -3.0, ("mu_apparent", "steady"): -3.4},   # parallel to a: alike
         "c": {("Fx_N", "steady"): -6.0, ("mu_apparent", "steady"): 7.0},    # crosses a: not alike
         "d": {("Fx_N", "steady"): -1.0, ("mu_apparent", "steady"): -1.1}}   # parallel but moves nothing
    pairs = {(p["group"], p["a"], p["b"]) for p in sg.alike_pairs(_rows(z), 1.0)}
    assert ("forces", "a", "b") in pairs and ("all", "a", "b") in pairs
    assert not any("c" in p[1:] or "d" in p[1:] for p in pairs)
    assert not any(p[0] == "snow" for p in pairs)  # no snow channel in the vectors


def test_window_means_split_onset_and_steady():
    x = np.linspace(0.0, 0.01, 101)
    y = np.where(x <= 0.0035, 1.0, 3.0) + 0.0 * x
    w = sg.window_means({"Fx_N": (x, y)}, 0.0035)
    assert w[("Fx_N", "onset")][0] == pytest.approx(1.0) and w[("Fx_N", "steady")][0] == pytest.approx(3.0)
    assert ("mu_apparent", "onset") not in w


def test_tire_case_refused(tmp_path):
    from fesnow.errors import CaseError
    with pytest.raises(CaseError, match="tread-block drag"):
        sg.signature_study(CASES / "tire_on_snow.toml", tmp_path)


def test_friction_velocity_signature_against_closed_form(tmp_path):
    """friction_velocity (drop d, v_c = 0.5 m/s) on the coarse block dragged at 1 m/s: the steady apparent
    coefficient falls by about mu0 d (1 - exp(-v/v_c)), the friction law's own drop at the drag speed
    (the block's nodes slide at about the drag speed) [25 %]; the load, held by the backing's force, does
    not move; half the drop gives half the signature [25 %]. The other channels' moves are recorded."""
    res = sg.signature_study(CASES / "gap_tread_block.toml", tmp_path, effects=["friction_velocity"], progress=False)
    rows = {(r["strength"], r["channel"], r["region"]): r for r in res["rows"]}
    d = res["reference_strength"]["friction_velocity"]
    assert d == pytest.approx(0.3)
    mu = rows[(d, "mu_apparent", "steady")]
    expect = -0.3 * d * (1.0 - math.exp(-1.0 / 0.5))
    assert mu["moves"] and mu["z"] < -2.0
    assert 0.75 < mu["delta"] / expect < 1.25, (mu["delta"], expect)
    assert not rows[(d, "Fz_N", "steady")]["moves"]
    lin = res["linearity"]["friction_velocity"]["mu_apparent/steady"]
    assert 0.75 < lin < 1.25
    table = pd.read_csv(tmp_path / "signatures.csv")
    assert set(table["effect"]) == {"friction_velocity"} and len(table) == len(res["rows"])
    assert json.loads((tmp_path / "signatures.json").read_text())["runs_used"] == 3
    assert (tmp_path / "signatures.png").stat().st_size > 10_000
