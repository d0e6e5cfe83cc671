"""The thesis-size case (cases/tire_on_snow_fine.toml) and the cost projection of ``fesnow check``
(fesnow.run.estimate): the fine case validates, keeps the coarse case's stages, resolves the stud
bodies under the track; the projection is steps x elements x ns per element-cycle, whole or sampled
per block."""
from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

from conftest import block_case, box_model, write_case
from fesnow.build import load_case
from fesnow.case.load import read_raw_case
from fesnow.run import estimate as est

CASES = Path(__file__).resolve().parents[1] / "cases"
FINE, COARSE = CASES / "tire_on_snow_fine.toml", CASES / "tire_on_snow.toml"


def _strip(d: dict) -> dict:
    """The case without what the fine case may change: title and mesh resolution (and the footprint grid
    of the wheel records)."""
    d = dict(d)
    d.pop("title")
    d["wheel"] = {k: v for k, v in d["wheel"].items() if k != "footprint"}
    mesh = dict(d.pop("mesh"))
    mesh.pop("preset")
    mesh.pop("sidewall_segments", None)  # the coarse demo's side-wall resolution (the fine preset has its own)
    d["mesh"] = {**mesh, "include": [{k: v for k, v in inc.items()
                                      if k not in ("width_m", "band_width_m", "fine_m", "coarse_m", "fine_depth_m",
                                                   "growth")}
                                     for inc in mesh["include"]]}
    return d


def test_fine_case_validates_keeps_the_coarse_stages_and_resolves_the_stud_bodies():
    case = load_case(FINE)  # schema validation (CaseError otherwise)
    fine, coarse = read_raw_case(FINE), read_raw_case(COARSE)  # the fine case extends the coarse one
    assert fine.pop("_extends") == "tire_on_snow.toml" and fine["mesh"]["preset"] == "fine"
    from fesnow.meshing.tire_spec import PRESETS
    res = PRESETS["fine"][1]  # the fine preset's own side-wall resolution (the coarse demo sets its own)
    assert fine["mesh"]["sidewall_segments"] == [res.sidewall_lower, res.sidewall_upper]
    assert _strip(fine) == _strip(coarse), "the fine case differs from cases/tire_on_snow.toml beyond the " \
                                           "mesh resolution"
    assert [s["name"] for s in case.stages] == [s["name"] for s in coarse["stage"]]
    from fesnow.meshing.snow_bed import SnowBed, graded_axis
    from fesnow.meshing.tire_spec import StudSpec
    bed = fine["mesh"]["include"][0]
    st = StudSpec()
    body_side = np.sqrt(np.pi) / 2 * st.body_diameter_m  # the square of the body's area: 7.09 mm
    pin_side = np.sqrt(np.pi) / 2 * st.pin_diameter_m
    assert body_side / bed["fine_m"] >= 2.0, "two snow elements across a stud body"
    assert pin_side / bed["fine_m"] < 1.0  # the pins are not resolved (docs/tire_model.md, Fine preset)
    assert bed["coarse_m"] <= 0.010  # thesis: at most 10 mm elsewhere
    half = bed["band_width_m"] / 2
    assert max(abs(y) for y in st.rows_y_m) + body_side / 2 < half and half >= 0.09  # studs and tread
    assert bed["length_m"] == coarse["mesh"]["include"][0]["length_m"]  # fine along the whole track
    keys = SnowBed.__dataclass_fields__
    b = SnowBed(**{k: v for k, v in bed.items() if k in keys})
    n = [graded_axis(-L / 2, L / 2, -f / 2, f / 2, b.fine_m, b.coarse_m, b.growth).size - 1 for L, f in
         ((b.length_m, b.length_m), (b.width_m, b.band_width_m))]
    nz = graded_axis(-b.depth_m, 0.0, -b.fine_depth_m, 0.0, b.fine_m, b.coarse_m, b.growth).size - 1
    assert n[0] * n[1] * nz == 1_269_600  # docs/tire_model.md, Fine preset


def _stage_lines(out: str):
    return [(m.group(1), int(m.group(2)), float(m.group(3)), float(m.group(4))) for m in re.finditer(
        r"stage '(\w+)': \w+, [\d.eE+-]+ s, about (\d+) steps at ([\d.eE+-]+) s, about ([\d.]+) s", out)]


def test_projection_is_steps_times_elements_times_ns(monkeypatch, one_thread, tmp_path):
    case = block_case()
    dt0 = None
    case["stage"][1]["mass_scaling"] = {"target_dt_s": 4.0e-5}  # the only block, scaled: runs at the target
    path = write_case(tmp_path / "c.toml", case)
    monkeypatch.setattr(est, "measure_full", lambda solver, n=20: 1234.5)
    out = est.estimate(load_case(path))
    ne = int(re.search(r"elements: (\d+)", out).group(1))
    assert ne == 18 and "measured cost: 1234 ns per element-cycle" in out
    dt0 = float(re.search(r"stable time step: ([\d.eE+-]+) s", out).group(1))
    rows = _stage_lines(out)
    assert [r[0] for r in rows] == ["press", "release"], out
    assert rows[0][1] == int(np.ceil(0.002 / dt0)) and abs(rows[0][2] / dt0 - 1) < 3e-3
    assert rows[1][2] == pytest.approx(4.0e-5, rel=1e-3) and rows[1][1] == int(np.ceil(0.001 / 4.0e-5))
    total = 0.0
    for _, steps, _, cost in rows:
        exact = steps * ne * 1234.5e-9
        assert cost == pytest.approx(round(exact, 1), abs=0.051)
        total += exact
    assert float(re.search(r"estimated total: ([\d.]+) s", out).group(1)) == pytest.approx(total, abs=0.051)
    assert out.strip().endswith("case is valid")


def test_sampled_projection_on_a_small_case(monkeypatch, one_thread, tmp_path):
    """Sampling forced on an 18-element block (samples of 2 and 8 elements): the printed figure is the
    per-step time over the elements, and each stage costs steps x that."""
    monkeypatch.setattr(est, "SAMPLE_ABOVE", 0)
    monkeypatch.setattr(est, "SAMPLE_ELEMENTS", 8)
    monkeypatch.setattr(est, "SAMPLE_STEPS", 2)
    path = write_case(tmp_path / "c.toml", block_case())
    out = est.estimate(load_case(path))
    assert re.search(r"measured cost: \d+ ns per element-cycle \(sampled: at most 8 elements", out), out
    assert re.search(r"block 'block': \d+ ns per element-cycle \(8 of 18 elements\)", out), out
    per_step = float(re.search(r"; ([\d.eE+-]+) s per step in all", out).group(1))
    ns = int(re.search(r"measured cost: (\d+) ns", out).group(1))
    assert abs(ns - per_step / 18 * 1e9) <= 0.5 + 5e-3 * ns  # per_step is printed to 3 digits
    for _, steps, _, cost in _stage_lines(out):
        assert cost == pytest.approx(steps * per_step, rel=2e-3, abs=0.051)
    # the arithmetic with fixed figures: 1000 ns per element-cycle of the block and 10 ms per step
    monkeypatch.setattr(est, "measure_sampled", lambda solver, sv: ({"block": 1000.0}, 0.01, {"block": 8}))
    out = est.estimate(load_case(path))
    per_step = 18 * 1000e-9 + 0.01
    assert f"measured cost: {per_step / 18 * 1e9:.0f} ns per element-cycle" in out
    rows = _stage_lines(out)
    assert len(rows) == 2
    for _, steps, _, cost in rows:
        assert cost == pytest.approx(round(steps * per_step, 1), abs=1e-9)
    total = float(re.search(r"estimated total: ([\d.]+) s", out).group(1))
    assert total == pytest.approx(sum(r[1] for r in rows) * per_step, abs=0.051)


def test_sample_block_keeps_the_block_operators():
    model, _ = box_model(divisions=(4, 3, 2), distortion=0.2)
    b = model.blocks[0]
    sub = est.sample_block(model, b, 6)
    s0 = (b.ne - 6) // 2
    sb = sub.blocks[0]
    assert sb.ne == 6 and sb.law is b.law and sb.formulation == b.formulation
    assert np.allclose(sb.V0, b.V0[s0:s0 + 6]) and np.allclose(sb.G, b.G[s0:s0 + 6])
    assert np.allclose(sb.gam, b.gam[s0:s0 + 6]) and np.allclose(sb.hgk, b.hgk[s0:s0 + 6])


def test_reference_operators_match_the_lapack_inverse():
    from fesnow.elements import hex8_geometry as hg
    rng = np.random.default_rng(3)
    X = 0.01 * hg.XI[None] + rng.uniform(-0.002, 0.002, (50, 8, 3))
    dN = hg.shape_derivatives(hg.GAUSS)
    J = np.einsum("gaj,eai->egij", dN, X)
    det = np.linalg.det(J)
    dNdX = np.einsum("gaj,egji->egai", dN, np.linalg.inv(J))
    r = hg.reference_operators(X, full=True)
    assert np.allclose(r["det"], det, rtol=1e-12, atol=0) and np.allclose(r["dNdX"], dNdX, rtol=1e-10, atol=1e-6)
    G, V0 = hg.mean_gradient(X)
    assert np.allclose(V0, det.sum(1), rtol=1e-12)
    assert np.allclose(G, np.einsum("egai,eg->eai", dNdX, det) / V0[:, None, None], rtol=1e-10, atol=1e-6)
    Xb = X.copy()
    Xb[7] = Xb[7][[4, 5, 6, 7, 0, 1, 2, 3]]  # mirrored: negative Jacobians
    assert hg.check_orientation(Xb).tolist() == [7]


@pytest.mark.slow
def test_fine_case_check_no_timing_counts_and_step():
    """The whole fine model (about 1.4 M elements, 20 s to build, 5 GB): counts and the stage step."""
    text = est.estimate(load_case(FINE), measure=False)
    assert re.search(r"nodes: 1489196\s+elements: 1379080\s+blocks: 6", text), text
    for _, steps, dt, _ in re.findall(r"stage '(\w+)': \w+, [\d.eE+-]+ s, about (\d+) steps at ([\d.eE+-]+) s()", text):
        assert float(dt) == pytest.approx(4.0e-6, rel=0.02)
    assert text.strip().endswith("case is valid")
