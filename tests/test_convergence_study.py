"""postproc/convergence_study.py: the band means on a synthetic traction table whose means are known by
construction (the band edges, the closed last band, NaN samples ignored), and its variants mapping onto
the keys of cases/tire_on_snow.toml (each changes the validated case)."""
from __future__ import annotations

import copy
import importlib.util
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).parent.parent
_spec = importlib.util.spec_from_file_location("convergence_study", ROOT / "postproc" / "convergence_study.py")
cs = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(cs)


def _table():
    # slip on the band edges and inside: an edge belongs to the band above it, 1.0 to the last band
    slip = np.array([-1.0, -0.75, -0.5, -0.25, -0.6, 0.0, 0.25, 0.5, 0.75, 1.0, np.nan])
    band = np.array([0, 0, 1, 1, 0, 2, 2, 3, 3, 3, 0])
    t = {"slip": slip}
    for j, k in enumerate(cs.CHANNELS):
        v = (10.0 * (band + 1) + j).astype(float)
        v[4] = np.nan                  # a NaN sample in the first band: ignored
        v[10] = -1e3                   # a sample without slip: in no band
        t[k] = v
    t["sinkage_m"] = np.array([0.0] * 9 + [0.07, np.nan])
    return t


def test_band_means_known_by_construction():
    out = cs.band_means(_table())
    for i, (lo, hi) in enumerate(cs.BANDS):
        for j, k in enumerate(cs.CHANNELS):
            assert out[f"{k}[{lo:+.1f},{hi:+.1f})"] == pytest.approx(10.0 * (i + 1) + j, abs=1e-12)
    assert out["sinkage_end_m"] == pytest.approx(0.07)


def test_empty_band_is_nan():
    t = _table()
    keep = t["slip"] < 0.0
    out = cs.band_means({k: v[keep] for k, v in t.items()})
    assert np.isnan(out["Fx_Fz[+0.5,+1.0)"]) and out["Fx_Fz[-1.0,-0.5)"] == pytest.approx(10.0)


def test_variants_change_the_case():
    from fesnow.build import validate_case
    raw, path = cs.study_case(str(ROOT / "cases" / "tire_on_snow.toml"), 0.3567)
    assert [s["name"] for s in raw["stage"]] == list(cs.KEEP)
    base = validate_case(copy.deepcopy(raw), path).data
    assert base["wheel"]["r_e_m"] == 0.3567
    for name, f in cs._variants().items():
        if f is None:
            continue
        d = copy.deepcopy(raw)
        f(d)
        assert validate_case(d, path).data != base, name
