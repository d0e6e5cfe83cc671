"""``inflation_gas_law``: the tire is filled to its gauge pressure at a fill temperature T_fill and runs
at the ambient temperature T (``[environment] temperature_c``); with the cavity volume held constant the
ideal gas law gives the absolute pressure proportional to the absolute temperature, so

    p(T) = (p_fill + p_atm) (T + 273.15) / (T_fill + 273.15) - p_atm,   T_fill = T + dT,

rewriting the ``value_pa`` of every ``[[stage.pressure]]`` on the named surfaces (default the tire's
``inner_liner``) and the ``seal_pa`` of every ``[[stage.cavity]]`` whose ``[[cavity]]`` has one of them:
a closed cavity, sealed at that pressure, then follows its volume (:mod:`fesnow.explicit.cavity`).
``closed_cavity = true`` makes one: a ``[[cavity]]`` ``inflation_air`` on the surfaces, closed by the rigid
body ``cavity_body`` (default ``wheel``), with gas exponent ``cavity_exponent`` (default 1, isothermal),
and every stage's constant pressure on the surfaces (no amplitude) becomes a seal at that pressure: the
inflation ramp stays prescribed (the valve open), the stages after it keep the air sealed.
dT = 0: filled at the ambient temperature, no change. At a 207 kPa (30 psi) fill near 20 °C it gives
5.8 kPa per 10 °F (5.6 K), the tire-care rule of about 1 psi per 10 °F (docs/effects.md)."""
from __future__ import annotations

from fesnow.errors import CaseError

from .registry import Effect, Param

KELVIN = 273.15


def gauge_pressure(p_fill: float, T_c: float, dT: float, p_atm: float) -> float:
    """Gauge pressure at T (°C) of a constant-volume cavity filled to gauge ``p_fill`` at T + dT."""
    return (p_fill + p_atm) * (T_c + KELVIN) / (T_c + dT + KELVIN) - p_atm


def _apply(raw: dict, p: dict, where: str) -> None:
    env = raw.get("environment") or {}
    T = env.get("temperature_c") if isinstance(env, dict) else None
    if isinstance(T, bool) or not isinstance(T, (int, float)):
        raise CaseError(f"{where}: needs [environment] temperature_c (the ambient temperature, °C)")
    surfaces = p.get("surfaces", ["inner_liner"])
    if not isinstance(surfaces, list) or not surfaces or not all(isinstance(s, str) for s in surfaces):
        raise CaseError(f"{where}.surfaces = {surfaces!r}: expected a list of pressure surface names")
    dT, pa = p["fill_above_ambient_K"], p["p_atm_pa"]
    cavs = raw.get("cavity")
    sealed = {c.get("name") for c in (cavs if isinstance(cavs, list) else []) if isinstance(c, dict)
              and isinstance(c.get("surfaces"), list) and set(c["surfaces"]) & set(surfaces)}
    n = 0
    stages = raw.get("stage")
    for i, st in enumerate(stages if isinstance(stages, list) else []):
        for kind, key, hit in (("pressure", "value_pa", lambda e: e.get("surface") in surfaces),
                               ("cavity", "seal_pa", lambda e: e.get("name") in sealed)):
            items = st.get(kind) if isinstance(st, dict) else None
            for j, e in enumerate(items if isinstance(items, list) else []):
                if not isinstance(e, dict) or not hit(e):
                    continue
                v = e.get(key)
                if isinstance(v, bool) or not isinstance(v, (int, float)) or v == 0:
                    continue  # 0: an uninflated stage stays so; a bad value is left for validation to name
                new = gauge_pressure(float(v), float(T), dT, pa)
                if new <= 0.0:
                    raise CaseError(f"{where}: stage[{i}].{kind}[{j}].{key} = {v!r} filled {dT:g} K above "
                                    f"{T:g} °C would be {new:.4g} Pa gauge, not an inflated tire")
                e[key] = new
                n += 1
    if p.get("closed_cavity", False) is not False:
        _seal(raw, p, surfaces, where)
    if n == 0:
        raise CaseError(f"{where}.surfaces = {surfaces!r}: no [[stage.pressure]] or sealed [[cavity]] on these "
                        "surfaces")


def _seal(raw: dict, p: dict, surfaces: list, where: str) -> None:
    """closed_cavity: the [[cavity]] inflation_air, and each constant pressure on the surfaces a seal."""
    if p["closed_cavity"] is not True:
        raise CaseError(f"{where}.closed_cavity = {p['closed_cavity']!r}: expected true or false")
    body, n = p.get("cavity_body", "wheel"), p.get("cavity_exponent", 1.0)
    if not isinstance(body, str):
        raise CaseError(f"{where}.cavity_body = {body!r}: expected the name of the rigid body that closes the cavity")
    if isinstance(n, bool) or not isinstance(n, (int, float)) or not 1.0 <= n <= 1.67:
        raise CaseError(f"{where}.cavity_exponent = {n!r}: expected a number in [1, 1.67] (1 isothermal, 1.4 "
                        "adiabatic air)")
    cavs = raw.setdefault("cavity", [])
    if not isinstance(cavs, list) or any(isinstance(c, dict) and c.get("name") == "inflation_air" for c in cavs):
        raise CaseError(f"{where}.closed_cavity: the case has its own [[cavity]] 'inflation_air' already")
    cavs.append({"name": "inflation_air", "surfaces": list(surfaces), "body": body, "exponent": float(n),
                 "p_atm_pa": p["p_atm_pa"]})
    for st in raw.get("stage") if isinstance(raw.get("stage"), list) else []:
        prs = st.get("pressure") if isinstance(st, dict) else None
        if not isinstance(prs, list):
            continue
        seal = [e for e in prs if isinstance(e, dict) and e.get("surface") in surfaces and e.get("amplitude") is None
                and isinstance(e.get("value_pa"), (int, float)) and e["value_pa"] != 0]
        if seal:
            st["pressure"] = [e for e in prs if not any(e is x for x in seal)]
            st.setdefault("cavity", []).append({"name": "inflation_air", "seal_pa": float(seal[0]["value_pa"])})


EFFECT = Effect(
    name="inflation_gas_law",
    summary="inflation pressure set at a fill temperature, followed by the gas law to the ambient temperature",
    strength=Param("fill_above_ambient_K", "K", 30.0, -60.0, 100.0,
                   "fill temperature minus the ambient temperature, T_fill - T (filled warm: > 0)"),
    params=(Param("p_atm_pa", "Pa", 101325.0, 30e3, 110e3, "atmospheric pressure (the gauge's zero)"),),
    apply=_apply, applies_to="[[stage.pressure]] on surfaces = [...] (default ['inner_liner']) and the "
                             "[[stage.cavity]] of a [[cavity]] on them; [environment] temperature_c",
    extra_keys=("surfaces", "closed_cavity", "cavity_body", "cavity_exponent"),
    sets=("stage[].pressure[].value_pa", "stage[].cavity[].seal_pa", "[[cavity]] inflation_air (closed_cavity)"),
    channels=("inflated radius", "load-deflection", "contact area", "sinkage", "RR_Fz"),
    source="ideal gas law at constant cavity volume (Gay-Lussac); closed cavity: polytropic ideal gas, (p + p_atm) "
           "V^n constant (a pneumatic fluid cavity, as Abaqus/Explicit)",
)
