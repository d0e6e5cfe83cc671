"""Shared by the friction effects: a contact pair's friction table rewritten as the ``general`` law of
:mod:`fesnow.contact.friction` (its neutral parameters give the pair's own law exactly), so several
friction effects compose on one pair."""
from __future__ import annotations

from fesnow.errors import CaseError


def as_general(fr: dict | None) -> dict:
    """``friction`` (coulomb with mu or a preset, exponential_decay, or general) as a ``general`` table."""
    fr = dict(fr or {})
    law = fr.pop("law", "coulomb")
    if law == "general":
        return {"law": "general", **fr}
    if law == "coulomb":
        out = {"law": "general"}
        if "preset" in fr:
            out["preset"] = fr.pop("preset")
        if "mu" in fr:
            out["mu_s"] = fr.pop("mu")
        elif "preset" not in out:
            out["mu_s"] = 0.0
        return out
    if law == "exponential_decay":
        ms, mk = fr.get("mu_s"), fr.get("mu_k")
        ratio = mk / ms if isinstance(ms, (int, float)) and isinstance(mk, (int, float)) and ms > 0 else 1.0
        return {"law": "general", "mu_s": ms, "mu_k_ratio": ratio, "v_c_mps": fr.get("v_c_mps", 1.0)}
    return {"law": law, **fr}  # unknown: left for the friction check to name


def target_pairs(raw: dict, p: dict, where: str) -> list[dict]:
    """The [[contact]] tables named by the effect's ``pairs`` (default: all of them)."""
    pairs = [c for c in raw.get("contact", []) if isinstance(c, dict)]
    names = p.get("pairs")
    if names is None:
        return pairs
    if not isinstance(names, list) or not all(isinstance(n, str) for n in names):
        raise CaseError(f"{where}.pairs = {names!r}: expected a list of [[contact]] names")
    have = {c.get("name"): c for c in pairs}
    for n in names:
        if n not in have:
            raise CaseError(f"{where}.pairs: {n!r} is not a [[contact]] pair; pairs: {sorted(have)}")
    return [have[n] for n in names]


def modify(raw: dict, p: dict, where: str, edit) -> None:
    """``edit(general_table)`` on the friction of every target pair; a case without one is refused (the
    effect would change nothing: not a candidate of a diagnosis, docs/gap.md)."""
    targets = target_pairs(raw, p, where)
    if not targets:
        raise CaseError(f"{where}: the case has no [[contact]] pair whose friction this effect could change")
    for c in targets:
        g = as_general(c.get("friction"))
        if g.get("law") != "general":
            raise CaseError(f"{where}: contact pair {c.get('name')!r} has friction law {g.get('law')!r}, "
                            "which the friction effects cannot modify")
        edit(g)
        c["friction"] = g
