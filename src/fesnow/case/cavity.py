"""Case-file tables ``[[cavity]]`` and ``[[stage.cavity]]``: a sealed gas cavity whose pressure follows the
volume its surfaces enclose (:mod:`fesnow.explicit.cavity`; docs/case_format.md, "Cavities")::

    [[cavity]]
    name = "air"                       # history columns cavity_air_p_pa, _V_m3, _W_J
    surfaces = ["inner_liner"]         # faces around the cavity (their union)
    normals = "into_cavity"            # the pressure convention (the tire generator's inner_liner)
    body = "wheel"                     # the rigid body that closes an open cavity (its rims follow it)
    axis = [0.0, 1.0, 0.0]             # its axis through axis_point_m (default: the body's reference)
    exponent = 1.0                     # (p + p_atm) V^n constant: 1 isothermal, 1.4 adiabatic air

    [[stage.cavity]]                   # this stage keeps it sealed; sealed at its start at seal_pa
    name = "air"                       # (gauge) unless the stage before had it sealed already
    seal_pa = 221e3

A stage that lists the cavity may not also prescribe a ``[[stage.pressure]]`` on its surfaces.
"""
from __future__ import annotations

from fesnow.errors import CaseError, did_you_mean
from fesnow.schema import ListOf, Scalar, Table, Vector, positive

F, S = (float,), (str,)

CAVITY = Table({
    "name": Scalar(S),
    "surfaces": Vector(item=Scalar(S), doc="mesh surfaces around the cavity"),
    "normals": Scalar(S, default="into_cavity", choices=("into_cavity", "out_of_cavity"),
                      doc="which way the surfaces' face normals point"),
    "body": Scalar(S, default=None, doc="rigid body closing an open cavity (required when the surfaces are open)"),
    "axis": Vector(3, default=[0.0, 1.0, 0.0], doc="the closure's axis direction (reference state)"),
    "axis_point_m": Vector(3, default=None, doc="a point on the axis (default: the body's reference node)"),
    "exponent": Scalar(F, default=1.0, check=lambda v: None if 1.0 <= v <= 1.67 else "must lie in [1, 1.67]",
                       doc="polytropic exponent n: 1 isothermal, 1.4 adiabatic (air)"),
    "p_atm_pa": Scalar(F, default=101325.0, check=positive, doc="ambient pressure (the gauge's zero)"),
})

STAGE_CAVITY = Table({
    "name": Scalar(S, doc="a [[cavity]]"),
    "seal_pa": Scalar(F, check=lambda v: None if v > -101325.0 else "must exceed -101325 Pa (vacuum)",
                      doc="gauge pressure at which the stage seals it (unless sealed before)"),
})

CASE_TABLES = {"cavity": ListOf(CAVITY, default=[])}
STAGE_TABLES = {"cavity": ListOf(STAGE_CAVITY, default=[])}


def validate_cavities(data: dict) -> None:
    """Names unique, bodies rigid bodies, stage entries name a cavity once and prescribe no pressure on
    its surfaces (the mesh surfaces are checked when the model is built)."""
    cavs = data.get("cavity", [])
    bodies = [b["name"] for b in data.get("rigid_body", [])]
    names: list[str] = []
    for i, c in enumerate(cavs):
        where = f"cavity[{i}]"
        if c["name"] in names:
            raise CaseError(f"{where}.name = {c['name']!r}: duplicate cavity name")
        names.append(c["name"])
        if not c["surfaces"]:
            raise CaseError(f"{where}.surfaces = []: name at least one surface")
        if c.get("body") is not None and c["body"] not in bodies:
            raise CaseError(f"{where}.body = {c['body']!r}: not a [[rigid_body]]{did_you_mean(c['body'], bodies)}; "
                            f"rigid bodies: {bodies}")
        if sum(x * x for x in c["axis"]) == 0.0:
            raise CaseError(f"{where}.axis = {c['axis']!r}: a zero vector")
    surf = {c["name"]: set(c["surfaces"]) for c in cavs}
    for i, st in enumerate(data.get("stage", [])):
        seen = set()
        for j, e in enumerate(st.get("cavity", [])):
            where = f"stage[{i}].cavity[{j}]"
            if e["name"] not in surf:
                raise CaseError(f"{where}.name = {e['name']!r}: not a [[cavity]]{did_you_mean(e['name'], names)}; "
                                f"cavities: {names}")
            if e["name"] in seen:
                raise CaseError(f"{where}.name = {e['name']!r}: listed twice in the stage")
            seen.add(e["name"])
            for k, p in enumerate(st.get("pressure", [])):
                if p["surface"] in surf[e["name"]]:
                    raise CaseError(f"stage[{i}].pressure[{k}].surface = {p['surface']!r}: a surface of cavity "
                                    f"{e['name']!r}, which this stage keeps sealed (its pressure follows the gas "
                                    "law); drop the pressure entry or the stage's cavity entry")
