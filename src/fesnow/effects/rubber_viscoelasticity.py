"""``rubber_viscoelasticity``: a one-term finite-strain Prony series on the hyperelastic rubber laws
(Simo 1987, Comput. Methods Appl. Mech. Eng. 60; the Abaqus form): the isochoric stress relaxes,

    S = S0_vol + (1 - g) S0_iso + h,   h^(n+1) = exp(-dt/tau) h^n + g (1 - exp(-dt/tau))/(dt/tau) dS0_iso,

small strain G(t) = G0 (1 - g (1 - exp(-t/tau))) (materials/hyperelastic_prony.py). The effect turns a
material of law neo_hookean, mooney_rivlin or yeoh into its ``<law>_prony`` twin with the keys
``prony_g = g`` and ``prony_tau_s = tau`` (a material already of a ``_prony`` law gets the term in its
first free slot). The dissipation is internal work through the stress power. Solid and shell parts
alike: a shell section's thickness points keep the series' history, and the plane-stress condition holds
for the relaxed stress (elements/shell4_plane_stress.py)."""
from __future__ import annotations

from fesnow.errors import CaseError, did_you_mean
from fesnow.materials.hyperelastic_prony import KEYS, RUBBER_LAWS

from .registry import Effect, Param

_TWINS = tuple(f"{n}_prony" for n in RUBBER_LAWS)


def _targets(raw: dict, p: dict, where: str) -> list[tuple[str, dict]]:
    mats = raw.get("materials")
    mats = mats if isinstance(mats, dict) else {}
    names = p.get("materials")
    ok = RUBBER_LAWS + _TWINS
    if names is None:
        out = [(n, m) for n, m in mats.items() if isinstance(m, dict) and m.get("law") in ok]
        if not out:
            raise CaseError(f"{where}: no material of a rubber law {list(RUBBER_LAWS)} in [materials]; "
                            f"materials: {sorted(mats)}")
        return out
    if not isinstance(names, list) or not names or not all(isinstance(n, str) for n in names):
        raise CaseError(f"{where}.materials = {names!r}: expected a non-empty list of [materials] names")
    out = []
    for n in dict.fromkeys(names):
        if n not in mats:
            raise CaseError(f"{where}.materials: {n!r} is not a [materials] entry{did_you_mean(n, mats)}; "
                            f"materials: {sorted(mats)}")
        law = mats[n].get("law") if isinstance(mats[n], dict) else None
        if law not in ok:
            raise CaseError(f"{where}.materials: {n!r} has law {law!r}; this effect acts on the rubber laws "
                            f"{list(RUBBER_LAWS)} only")
        out.append((n, mats[n]))
    return out


def _apply(raw: dict, p: dict, where: str) -> None:
    for n, m in _targets(raw, p, where):
        if m["law"] in RUBBER_LAWS:
            m["law"] = f"{m['law']}_prony"
        for g, t in KEYS:
            if not m.get(g):
                m[g], m[t] = p["g"], p["tau_s"]
                break
        else:
            raise CaseError(f"{where}: material {n!r} already has {len(KEYS)} Prony terms")


EFFECT = Effect(
    name="rubber_viscoelasticity",
    summary="finite-strain Prony series on the rubber laws: the isochoric stress relaxes by g with time tau",
    strength=Param("g", "-", 0.3, 0.0, 0.9, "relaxation fraction g: G(t) = G0 (1 - g (1 - exp(-t/tau)))"),
    params=(Param("tau_s", "s", 0.01, 1e-6, 10.0, "relaxation time tau of the term"),),
    apply=_apply, applies_to="materials of laws neo_hookean, mooney_rivlin, yeoh, on solid and shell parts "
                             "(materials = [...], default all of them)",
    extra_keys=("materials",),
    sets=("materials.<rubber>.law = <law>_prony", "materials.<rubber>.prony_g", "materials.<rubber>.prony_tau_s"),
    channels=("RR_Fz (up: hysteresis)", "load-deflection (rate-dependent, loop)", "block force against slip speed"),
    source="Simo 1987, Comput. Methods Appl. Mech. Eng. 60, 153-173; Abaqus Theory Manual 4.8.2",
)
