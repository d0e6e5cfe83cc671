"""The snow column under a node set (stage output ``column_sets``, run/columns.py) and the plate model of
`fesnow gap` (cases/gap_plate_tiny.toml, gap/plate.py): the column's density is the mass over the volume
of the snow under the set (exact in a confined column; above the initial density under a plate and below
its one-dimensional bound; the initial density far from it, the negative control); a diagnosis of plate
data made with other numerics names the hidden effect, and says ``none`` where there is none."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from fesnow.build import validate_case
from fesnow.errors import CaseError
from fesnow.io.history import read_history
from fesnow.run.stages import StageRunner

ROOT = Path(__file__).parent.parent
TINY = ROOT / "cases" / "gap_plate_tiny.toml"
RHO0 = 200.0  # the thesis snow (cases/gap_plate.toml)


def _column(h0: float, press: float, lateral: str) -> dict:
    """A 0.1 x 0.1 x h0 column of the thesis snow (2 x 2 x 4 C3D8R) on a rigid base, its whole top pressed
    ``press`` down; ``lateral`` 'fixed' confines the sides (rollers)."""
    bcs = [{"set": "zmin", "dof": "z", "type": "fixed"},
           {"set": "top", "dof": ["x", "y"], "type": "fixed"},
           {"set": "top", "dof": "z", "type": "displacement", "value": -press, "amplitude": "press"}]
    if lateral == "fixed":
        bcs += [{"set": s, "dof": s[0], "type": "fixed"} for s in ("xmin", "xmax", "ymin", "ymax")]
    return {"schema_version": 1,
            "mesh": {"generator": "box", "size_m": [0.1, 0.1, h0], "divisions": [2, 2, 4], "origin_m": [0, 0, -h0]},
            "materials": {"snow": {"law": "drucker_prager_cap", "preset": "thesis_fresh_snow"}},
            "part": [{"name": "snow", "material": "snow"}],
            "sets": {"top": {"box_m": [[-1e-3, -1e-3, -1e-3], [0.1001, 0.1001, 1e-3]]}},
            "amplitudes": {"press": {"type": "smooth_step", "t1_s": 0.05}},
            "stage": [{"name": "press", "duration_s": 0.06, "bc": bcs,
                       "output": {"field_frames": 1, "history_points": 20, "column_sets": ["top"]}}]}


def test_a_confined_column_has_the_density_of_its_mass_over_its_volume(tmp_path):
    """Confined, every element compacts alike: rho = rho0 h0 / (h0 - z) (mass conservation) within 0.5 %
    at a 40 % compaction (measured 0.0 %); A is the column's area."""
    h0, z = 0.2, 0.08
    StageRunner(validate_case(_column(h0, z, "fixed")), tmp_path / "c", progress=False).run()
    h = read_history(tmp_path / "c" / "stages" / "press" / "history.h5")
    assert h["A_top_m2"][-1] == pytest.approx(0.01, rel=1e-12)
    assert h["rho_top_kgpm3"][0] == pytest.approx(RHO0, rel=1e-3)
    assert h["rho_top_kgpm3"][-1] == pytest.approx(RHO0 * h0 / (h0 - z), rel=5e-3)


def test_fesnow_check_describes_the_column():
    """The tiny model's quarter plate covers 2 x 2 of its 50 mm columns of 4 elements: 16 elements, the
    snow of 0.1 x 0.1 x 0.15 m at 200 kg/m^3."""
    from fesnow.build import load_case
    from fesnow.run.estimate import estimate
    line = next(q for q in estimate(load_case(TINY), measure=False).splitlines() if "column" in q)
    assert "column 'plate': 16 solid elements under its 0.01 m^2 box, 0.3 kg" in line


def test_the_column_is_the_snow_under_the_plate(tmp_path):
    """Under the tiny model's quarter plate pressed 90 mm into 150 mm: the column is denser than the
    initial snow and than the bed's mean, and less dense than its one-dimensional bound (snow flows out
    sideways); a column set at the far corner (the negative control) stays at the initial density."""
    from fesnow.sweep.resolve import read_base_case
    raw, _ = read_base_case(TINY)
    raw["sets"]["corner"] = {"box_m": [[0.249, 0.249, -1e-3], [0.301, 0.301, 1e-3]]}
    raw["stage"][0]["output"]["column_sets"] = ["plate", "corner"]
    StageRunner(validate_case(raw, TINY), tmp_path / "p", progress=False).run()
    h = read_history(tmp_path / "p" / "stages" / "press" / "history.h5")
    z = -h["U_plate_z"][-1]
    rho = h["rho_plate_kgpm3"][-1]
    bed = RHO0 * 0.3 * 0.3 * 0.15 / (0.3 * 0.3 * 0.15 - 0.1 * 0.1 * z)  # every bit of snow, at most
    print(f"z {z:.4f} m, column {rho:.1f}, bed <= {bed:.1f}, 1D {RHO0 * 0.15 / (0.15 - z):.1f}, "
          f"corner {h['rho_corner_kgpm3'][-1]:.1f} kg/m^3")
    assert z == pytest.approx(0.09, rel=1e-3)
    assert bed * 1.2 < rho < 0.95 * RHO0 * 0.15 / (0.15 - z)
    assert h["rho_corner_kgpm3"][-1] == pytest.approx(RHO0, rel=0.02)


def test_column_sets_are_checked_before_any_run(tmp_path):
    raw = _column(0.2, 0.05, "fixed")
    raw["stage"][0]["output"]["column_sets"] = ["tops"]
    with pytest.raises(CaseError, match=r"output.column_sets: 'tops' is not a node set.*top"):
        StageRunner(validate_case(raw), tmp_path / "x", progress=False)
    raw["sets"]["edge"] = {"box_m": [[-1e-3, -1e-3, -1e-3], [1e-3, 0.1001, 1e-3]]}
    raw["stage"][0]["output"]["column_sets"] = ["edge"]
    with pytest.raises(CaseError, match="spans no area"):
        StageRunner(validate_case(raw), tmp_path / "y", progress=False)


def _measured(work: Path, name: str, keys: dict, noise: float = 0.02, x_max: float = 2.2e5) -> Path:
    """Plate 'measurements': the tiny model on another mesh (12 x 12 x 6: 25 mm, the plate's edge on a node
    line) with the dotted case ``keys``, run
    through the sweep runner and exported with noise, up to ``x_max`` of pressure (inside the reach of
    every run of the diagnosis)."""
    import csv

    from fesnow.gap.export import export_runs
    from fesnow.sweep import run_sweep
    from fesnow.sweep.resolve import read_base_case
    raw, _ = read_base_case(TINY)
    res = run_sweep(raw, [{"mesh.divisions": [12, 12, 6], **keys}], work / f"gen_{name}", workers=1, threads=1,
                    progress=False)
    run = work / f"gen_{name}" / res.table["run_dir"][0]
    full = work / f"{name}_all.csv"
    export_runs([run], full, noise_frac=noise, seed=3, bins=10)
    with open(full) as f:
        rows = list(csv.DictReader(f))
    out = work / f"{name}.csv"
    with open(out, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(r for r in rows if float(r["x"]) <= x_max)
    return out


@pytest.fixture(scope="module")
def work(tmp_path_factory):
    return tmp_path_factory.mktemp("gap_plate")


def test_plate_rows_the_model_cannot_predict_are_refused_before_any_run(work, tmp_path):
    from fesnow.gap.diagnose import diagnose
    bad = tmp_path / "bad.csv"
    bad.write_text("channel,x_name,x,value,sigma\nrut_density_kgpm3,contact_pressure_pa,1e5,300,5\n"
                   "Fx_Fz,slip,0.1,0.2,0.01\n")
    with pytest.raises(CaseError, match=r"bad.csv:3: channel 'Fx_Fz' against 'slip' is not an output of this plate"):
        diagnose(bad, TINY, tmp_path / "d", cache_root=tmp_path / "cache", progress=False)
    case = tmp_path / "no_column.toml"
    case.write_text(f'extends = "{TINY}"\n[[stage]]\nname = "press"\n[stage.output]\n'
                    'column_sets = []\n')
    good = tmp_path / "good.csv"
    good.write_text("channel,x_name,x,value,sigma\nrut_density_kgpm3,contact_pressure_pa,1e5,300,5\n")
    with pytest.raises(CaseError, match=r"output.column_sets must list gap.plate.set = 'plate'"):
        diagnose(good, case, tmp_path / "d", cache_root=tmp_path / "cache", progress=False)


def test_plate_data_without_an_effect_is_diagnosed_none(work):
    from fesnow.gap.diagnose import diagnose
    csv = _measured(work, "none", {})
    res = diagnose(csv, TINY, work / "d_none", effects=["snow_sintering", "snow_density_modulus"],
                   cache_root=work / "cache", progress=False)
    print(res["verdict"], res["ranking"][:3], res["numerical"])
    assert res["verdict"] == "none", res["ranking"][:3]
    assert {q["region"] for q in res["regions"]} == {"compaction"}


def test_hidden_snow_sintering_is_found_on_plate_data_and_the_gap_closes(work):
    """snow_sintering b = 2 (cohesion and cap hardening tripled) in the measured plate: named, its strength
    fitted within a factor 3 (measured 0.82: the linear signature at b = 0.5 under-predicts a strong snow
    effect, docs/effects.md "Signatures"), most of the held-out gap closed by the re-run (measured 76 %).
    (At b = 1 the tiny model's own numerics — its 50 mm mesh refined, half its hourglass stiffness, 40 %
    and 37 % RMS — hide the gap: `none`.)"""
    from fesnow.gap.diagnose import diagnose
    csv = _measured(work, "sint", {"effects.snow_sintering.b": 2.0})
    res = diagnose(csv, TINY, work / "d_sint", effects=["snow_sintering", "snow_density_modulus"],
                   cache_root=work / "cache", progress=False)
    s = res["shrinkage"]
    print(res["verdict"], res["ranking"][:3], res["fitted"].get("snow_sintering"), s)
    assert res["verdict"] == "snow_sintering", res["ranking"][:3]
    assert 0.67 < res["fitted"]["snow_sintering"]["snow_sintering.strength"] < 6.0
    assert s["fraction_closed"] > 0.5


def test_a_refinement_that_moves_the_plate_edge_is_refused(work):
    """37.5 mm elements put the last node line inside the set's 0.1 m box at 0.075 m: that variant's plate
    is 56 % of the base's, and comparing it would read a plate-size effect as numerics."""
    from fesnow.gap.plate import check_same_plate
    from fesnow.sweep import run_sweep
    from fesnow.sweep.resolve import read_base_case
    raw, _ = read_base_case(TINY)
    res = run_sweep(raw, [{}, {"mesh.divisions": [8, 8, 5]}, {"mesh.divisions": [12, 12, 6]}], work / "edge",
                    workers=1, threads=1, progress=False)
    base, moved, fine = (work / "edge" / d for d in res.table["run_dir"])
    check_same_plate([fine], [base], raw)  # 25 mm: the edge stays on a node line
    with pytest.raises(CaseError, match=r"the plate's area is 0.005625 m\^2, the base run's 0.01 m\^2"):
        check_same_plate([moved], [base], raw)


def test_a_refinement_that_falls_short_screens_the_points_it_reaches(work, tmp_path):
    """A refinement pressed only 60 % as deep ends at a lower pressure: it screens the points it reaches,
    the others are listed as unscreened (not dropped, not read as zero uncertainty without a word)."""
    from fesnow.gap.diagnose import diagnose
    csv = work / "none.csv" if (work / "none.csv").is_file() else _measured(work, "none", {})
    case = tmp_path / "shallow.toml"
    case.write_text(f'extends = "{TINY}"\n[gap.numerics.shallow]\n"amplitudes.press.to" = 0.6\n')
    res = diagnose(csv, case, tmp_path / "d", effects=[], cache_root=work / "cache_shallow", progress=False)
    n = len(res["points"]["x"])
    assert "num:shallow" not in res["failed_runs"]
    assert 0 < res["unscreened"]["shallow"] < n
    assert all(q["unscreened"] == ["shallow"] for q in res["regions"])
    assert res["numerical"]["shallow"] > 0.0


def test_two_points_of_their_own_conditions_are_underdetermined(work, tmp_path):
    """The model's density + 100 kg/m^3 at two pressures, each its own condition (a `site` column): one
    calibration point fits every candidate with a parameter exactly, so the verdict is `unexplained` with
    `underdetermined`; the same offset on every point of one condition (the control) is determined."""
    import csv as _csv

    from fesnow.gap.diagnose import diagnose
    src = work / "none.csv" if (work / "none.csv").is_file() else _measured(work, "none", {})
    with open(src) as f:
        rows = [r for r in _csv.DictReader(f) if r["channel"] == "rut_density_kgpm3"]
    for r in rows:
        r["value"] = str(float(r["value"]) + 100.0)
        r["sigma"] = "10"

    def write(name, sel, site):
        p = tmp_path / name
        with open(p, "w", newline="") as f:
            w = _csv.DictWriter(f, fieldnames=list(rows[0]) + ["site"])
            w.writeheader()
            for k, r in enumerate(sel):
                w.writerow({**r, "site": site(k)})
        return p

    two = diagnose(write("two.csv", [rows[2], rows[-2]], lambda k: "ab"[k]), TINY, tmp_path / "d2",
                   effects=["snow_sintering"], cache_root=work / "cache", progress=False)
    assert two["significant_gap"] and two["calibration_points"] == 1
    assert two["underdetermined"] and two["verdict"] == "unexplained"
    assert not two["ranking"][0]["determined"]
    many = diagnose(write("many.csv", rows, lambda k: "a"), TINY, tmp_path / "dm", effects=["snow_sintering"],
                    cache_root=work / "cache", progress=False)
    assert many["significant_gap"] and many["calibration_points"] >= 3
    assert not many["underdetermined"]
