"""Read a case file and validate it: the schema (:mod:`fesnow.case.spec`), then its cross references
(names of parts, materials, amplitudes, bodies, pairs, shell sections, the wheel). No physics is
imported here: material and friction laws are resolved by :mod:`fesnow.build.resolve`, the model by
:mod:`fesnow.build.model` (docs/architecture.md).

Every error names the dotted key and the value.
"""
from __future__ import annotations

import copy
from dataclasses import dataclass, field
from pathlib import Path

from fesnow.errors import CaseError, did_you_mean
from fesnow.tomlfile import read_toml
from fesnow.wheel.case_schema import validate_wheel

from fesnow.effects import apply_effects

from .interactions import validate_interactions
from .cavity import validate_cavities
from .stud_law import validate_stud_laws
from .locate import with_line
from .shells import validate_shell_parts
from .spec import CASE, SCHEMA_VERSION, STAGE


@dataclass
class Case:
    data: dict  # validated, defaults filled
    path: Path | None
    materials: dict = field(default_factory=dict)  # name -> (Law, resolved params): fesnow.build.resolve

    @property
    def stages(self) -> list[dict]:
        return self.data["stage"]

    @property
    def base_dir(self) -> Path:
        return self.path.parent if self.path else Path.cwd()


#: case files above this size are refused before parsing; nesting deeper than MAX_DEPTH is refused
MAX_CASE_BYTES = 64 * 2 ** 20
MAX_DEPTH = 32


def _check_depth(raw, limit: int = MAX_DEPTH) -> None:
    """Refuse tables/arrays nested deeper than ``limit`` (iteratively: no recursion on hostile input)."""
    todo = [(raw, "", 0)]
    while todo:
        v, where, d = todo.pop()
        if d > limit:
            raise CaseError(f"{where or 'case'}: nested more than {limit} levels deep")
        if isinstance(v, dict):
            todo.extend((x, f"{where}.{k}" if where else str(k), d + 1) for k, x in v.items())
        elif isinstance(v, list):
            todo.extend((x, f"{where}[{i}]", d + 1) for i, x in enumerate(v))


MAX_EXTENDS = 8  #: depth of ``extends`` chains


def load_case(path: str | Path) -> Case:
    path = Path(path)
    raw = read_raw_case(path)
    base = raw.pop("_extends", None)
    try:
        case = validate_case(raw, path)
    except CaseError as e:
        if base:  # a derived case's stage indices are not its file's: no line named
            raise
        raise CaseError(with_line(str(e), [path])) from None
    if base:
        case.data["_extends"] = base  # (fesnow run writes it as an absolute path into DIR/case.toml)
    return case


def _merge(base: dict, over: dict, top: bool = False) -> dict:
    """``over`` on ``base``: tables merge key by key (recursively), any other value (arrays of tables
    included) replaces the base's, except the top-level ``[[stage]]`` list, which merges by stage name:
    a stage of ``over`` named as a base stage is merged into it (in the base's order), others are appended
    (as Abaqus steps: a derived case changes or adds steps)."""
    out = dict(base)
    for k, v in over.items():
        if top and k == "stage" and isinstance(v, list) and isinstance(out.get(k), list):
            stages = [dict(st) for st in out[k]]
            names = [st.get("name") for st in stages]
            for st in v:
                if isinstance(st, dict) and st.get("name") in names:
                    i = names.index(st["name"])
                    stages[i] = _merge(stages[i], st)
                else:
                    stages.append(st)
            out[k] = stages
        else:
            out[k] = _merge(out[k], v) if isinstance(v, dict) and isinstance(out.get(k), dict) else v
    return out


def read_raw_case(path: Path, chain: tuple = ()) -> dict:
    """The TOML of a case file; with ``extends = "base.toml"`` (relative to the file) the base case with
    this file's keys merged on it (:func:`_merge`), then its ``drop_stages`` (stage names) left out
    (docs/case_format.md, "Derived cases")."""
    raw = _read_toml(path)
    base = raw.pop("extends", None)
    top = not chain
    drop = raw.pop("drop_stages", None)
    if base is not None:
        if not isinstance(base, str):
            raise CaseError(f"{path}: extends = {base!r}: expected the path of a case file")
        bp = (path.parent / base).resolve()
        if bp in chain or len(chain) >= MAX_EXTENDS:
            raise CaseError(f"{path}: extends = {base!r}: a cycle or a chain longer than {MAX_EXTENDS}")
        raw = _merge(read_raw_case(bp, chain + (path.resolve(),)), raw, top=True)
    if drop is not None:
        names = [st.get("name") for st in raw.get("stage", []) if isinstance(st, dict)]
        if not isinstance(drop, list) or not all(isinstance(d, str) for d in drop):
            raise CaseError(f"{path}: drop_stages = {drop!r}: expected a list of stage names")
        for d in drop:
            if d not in names:
                raise CaseError(f"{path}: drop_stages: {d!r} is not a stage{did_you_mean(d, names)}; "
                                f"stages: {names}")
        raw["stage"] = [st for st in raw["stage"] if st.get("name") not in drop]
    if top and base is not None:
        raw["_extends"] = base
    return raw


def _read_toml(path: Path) -> dict:
    raw = read_toml(path, CaseError, "case file", MAX_CASE_BYTES)
    _check_depth(raw)
    return raw


def _drop_stud_groups(data: dict) -> None:
    """A tire without studs ([mesh] studs = 'none'): leave out the ``studs_only`` rigid groups and the
    contacts, extensions and wheel channels that name them (``data['dropped']`` lists what went)."""
    m = data.get("mesh") or {}
    if not any(isinstance(t, dict) and t.get("generator") == "tire" and t.get("studs") in ("none", False)
               for t in [m, *(m.get("include") or [])]):
        return
    gone = {g["name"] for g in data.get("rigid_group", []) if g.get("studs_only")}
    if not gone:
        return
    data["rigid_group"] = [g for g in data["rigid_group"] if g["name"] not in gone]
    pairs = {c["name"] for c in data.get("contact", []) if c["slave"] in gone or c["master"] in gone}
    data["contact"] = [c for c in data.get("contact", []) if c["name"] not in pairs]
    for st in data["stage"]:
        if st.get("extend"):
            st["extend"] = [e for e in st["extend"] if e["group"] not in gone]
    if data.get("wheel"):
        data["wheel"]["ground_contacts"] = [c for c in data["wheel"]["ground_contacts"] if c not in pairs]
    data["dropped"] = {"rigid_group": sorted(gone), "contact": sorted(pairs)}


#: stage keys a ``[stage_defaults]`` table cannot set: they identify a stage
_NOT_DEFAULTS = ("name", "restart_from")


def apply_stage_defaults(raw: dict) -> dict:
    """``[stage_defaults]``: keys every stage takes unless it sets them itself, as settings persist from
    step to step in Abaqus (docs/case_format.md, "Stage defaults"). A table merges under the stage's own
    (the stage's keys win); any other value, a list of boundary conditions, pressures or rigid drives
    included, is the stage's own where it gives one."""
    d = raw.pop("stage_defaults", None)
    if d is None:
        return raw
    if not isinstance(d, dict):
        raise CaseError(f"stage_defaults = {d!r}: expected a table of stage keys")
    allowed = [k for k in STAGE.fields if k not in _NOT_DEFAULTS]
    for k in d:
        if k not in allowed:
            raise CaseError(f"stage_defaults.{k}: not a key stages can take by default{did_you_mean(k, allowed)}")
    raw["stage"] = [_merge(copy.deepcopy(d), st) if isinstance(st, dict) else st for st in raw.get("stage", [])]
    return raw


def validate_case(raw: dict, path: Path | None = None) -> Case:
    raw = apply_stage_defaults(dict(raw))
    ver = raw.get("schema_version")
    if ver is None:
        raise CaseError("schema_version: required key is missing (this fesnow reads version "
                        f"{SCHEMA_VERSION})")
    if ver != SCHEMA_VERSION:
        raise CaseError(f"schema_version = {ver!r}: this fesnow reads version {SCHEMA_VERSION}")
    raw, active = apply_effects(dict(raw))  # [effects.<name>] tables become case keys (docs/effects.md)
    data = CASE.validate(raw, "")
    data["effects"] = active
    _drop_stud_groups(data)
    names = set()
    for i, p in enumerate(data["part"]):
        if p["name"] in names:
            raise CaseError(f"part[{i}].name = {p['name']!r}: duplicate part name")
        names.add(p["name"])
        if p["material"] not in data["materials"]:
            raise CaseError(f"part[{i}].material = {p['material']!r}: no such material"
                            f"{did_you_mean(p['material'], data['materials'])}; defined: {sorted(data['materials'])}")
    amps = data["amplitudes"]
    stage_names: list[str] = []
    for i, st in enumerate(data["stage"]):
        where = f"stage[{i}]"
        if st["name"] in stage_names:
            raise CaseError(f"{where}.name = {st['name']!r}: duplicate stage name")
        rf = st.get("restart_from")
        if rf is not None and rf not in stage_names:
            raise CaseError(f"{where}.restart_from = {rf!r}: must name an earlier stage"
                            f"{did_you_mean(rf, stage_names)}; earlier: {stage_names}")
        stage_names.append(st["name"])
        for kind in ("bc", "load", "pressure"):
            for j, item in enumerate(st[kind]):
                a = item.get("amplitude")
                if a is not None and a not in amps:
                    raise CaseError(f"{where}.{kind}[{j}].amplitude = {a!r}: no such amplitude"
                                    f"{did_you_mean(a, amps)}; defined: {sorted(amps)}")
        ms = st.get("mass_scaling")
        if ms and ms.get("parts"):
            for p in ms["parts"]:
                if p not in names:
                    raise CaseError(f"{where}.mass_scaling.parts: {p!r} is not a part"
                                    f"{did_you_mean(p, names)}")
        if st["kind"] == "quasi_static" and st["relaxation"]["damping"] == "mass" \
                and "alpha_per_s" not in st["relaxation"]:
            raise CaseError(f"{where}.relaxation.alpha_per_s: required with damping = 'mass'")
    validate_interactions(data, names)  # rigid bodies, couplings, contact, ties, stage.rigid
    validate_stud_laws(data)  # [[stud_law]] names and hosts
    validate_cavities(data)  # [[cavity]] and [[stage.cavity]]
    validate_shell_parts(data)  # S4R sections, rebar layers
    validate_wheel(data, names)  # [wheel] and [stage.wheel]
    return Case(data, path)


#: steps one stage may take at the estimated stable step (a duration that needs more is refused)
