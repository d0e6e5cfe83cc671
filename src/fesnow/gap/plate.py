"""The plate-compaction model of a diagnosis (docs/gap.md, "Plate models"): a rigid plate pressed into
the snow (cases/gap_plate.toml) predicts the final rut density and the sinkage against the plate's mean
contact pressure, read from its press stage's history (run/columns.py):

    p = -RF_z / A,    rho = rho_<set>_kgpm3 (the column's mass over its current volume),    z = -U_z.

The curve is the loading path: the samples that reach a new largest pressure (x increasing). The case
names the plate in ``[gap.plate]`` (``set``, ``stage``); that stage's output lists the set in
``reaction_sets``, ``displacement_sets`` and ``column_sets``.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from fesnow.errors import CaseError

#: channels a plate model predicts, against X_NAME
CHANNELS = ("rut_density_kgpm3", "sinkage_m")
X_NAME = "contact_pressure_pa"
OUTPUTS = ("reaction_sets", "displacement_sets", "column_sets")


def plate_table(raw: dict) -> dict | None:
    return (raw.get("gap") or {}).get("plate")


def is_plate_model(raw: dict) -> bool:
    return bool(plate_table(raw))


def check_rows(raw: dict, meas, model) -> None:
    """Before any run: the plate's stage records what the curves need, and every measured row is a plate
    channel against the contact pressure. Raises CaseError naming the key or the line."""
    t = plate_table(raw)
    st = next((s for s in raw.get("stage", []) if s.get("name") == t["stage"]), None)
    if st is None:
        raise CaseError(f"--model {model}: gap.plate.stage = {t['stage']!r} is not a stage of the case "
                        f"(stages: {[s.get('name') for s in raw.get('stage', [])]})")
    out = st.get("output") or {}
    for key in OUTPUTS:
        if t["set"] not in (out.get(key) or []):
            raise CaseError(f"--model {model}: stage {t['stage']!r}: output.{key} must list gap.plate.set = "
                            f"{t['set']!r} (the plate's pressure, sinkage and column density); it lists "
                            f"{out.get(key) or []}")
    for i, (c, xn) in enumerate(zip(meas.channel, meas.x_name)):
        if c not in CHANNELS or xn != X_NAME:
            raise CaseError(f"{meas.path}:{meas.lines[i][0]}: channel {c!r} against {xn!r} is not an output of "
                            f"this plate model ({list(CHANNELS)} against {X_NAME}); nothing was run")


def _history(run_dir, raw: dict) -> dict:
    from fesnow.io.history import read_history
    t = plate_table(raw)
    p = Path(run_dir) / "stages" / t["stage"] / "history.h5"
    if not p.is_file():
        raise CaseError(f"{run_dir}: no history of stage {t['stage']!r} ({p}): the plate run did not finish")
    return read_history(p)


def check_same_plate(dirs, base_dirs, raw: dict) -> None:
    """A variant's plate has the base run's area (a refinement whose nodes fall otherwise in the set's box
    would compare another plate). Raises CaseError naming both areas."""
    name = plate_table(raw)["set"]
    for d, b in zip(dirs, base_dirs):
        a, a0 = float(_history(d, raw)[f"A_{name}_m2"][0]), float(_history(b, raw)[f"A_{name}_m2"][0])
        if abs(a - a0) > 1e-9 * a0:
            raise CaseError(f"{d}: the plate's area is {a:.6g} m^2, the base run's {a0:.6g} m^2: this variant's "
                            f"mesh puts other nodes in the box of set {name!r}; keep the plate's edge on a node "
                            "line")


def plate_curves(run_dir, raw: dict) -> dict:
    """channel -> (contact pressure (Pa), values) along the loading path of the plate's stage."""
    h = _history(run_dir, raw)
    s = plate_table(raw)["set"]
    pres = -h[f"RF_{s}_z"] / h[f"A_{s}_m2"]
    ok = np.isfinite(pres) & np.isfinite(h[f"rho_{s}_kgpm3"])
    pres, rho, z = pres[ok], h[f"rho_{s}_kgpm3"][ok], -h[f"U_{s}_z"][ok]
    # the loading path: the samples that set a new largest pressure (a dynamic press oscillates about it)
    new = pres > np.concatenate([[-np.inf], np.maximum.accumulate(pres)[:-1]])
    return {"rut_density_kgpm3": (pres[new], rho[new]), "sinkage_m": (pres[new], z[new])}
