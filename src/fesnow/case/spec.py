"""The case-file schema, version 1 (TOML, SI units). See docs/case_format.md for a commented example."""
from __future__ import annotations

import math

from fesnow.errors import CaseError
from fesnow.names import (AMPLITUDE_KINDS, DOFS, FORMULATIONS, HOURGLASS_KINDS, MPM_FACES, MPM_FORMULATIONS, MPM_WALLS,
                          ROT_DOFS, SHELL_FORMULATIONS)
from fesnow.schema import ListOf, MapOf, OneOf, Scalar, Table, Vector, non_negative, positive, unit_interval
from fesnow.wheel.case_schema import STAGE_WHEEL, WHEEL  # the wheel protocol (docs/tire_on_snow.md)

from .interactions import CASE_TABLES as _INTERACTION_TABLES, STAGE_TABLES as _STAGE_INTERACTION
from .shells import SECTION  # S4R parts (docs/shells.md)
from .cavity import CASE_TABLES as _CAVITY_TABLES, STAGE_TABLES as _STAGE_CAVITY
from .stud_law import CASE_TABLES as _STUD_LAW_TABLES

SCHEMA_VERSION = 1
F, I, S = (float,), (int,), (str,)


def _box(v):
    if len(v) != 2 or any(len(r) != 3 for r in v):
        return "expected [[xmin, ymin, zmin], [xmax, ymax, zmax]]"
    if any(v[0][i] > v[1][i] for i in range(3)):
        return "min corner must not exceed max corner"
    return None


def _strictly_increasing(v):
    return None if all(b > a for a, b in zip(v, v[1:])) else "must be strictly increasing"


def _amplitude_check(t, path):
    k = t["type"]
    if k in ("ramp", "smooth_step"):
        if "t1_s" not in t:
            raise CaseError(f"{path}.t1_s: required for amplitude type {k!r}")
        if t["t1_s"] <= t.get("t0_s", 0.0):
            raise CaseError(f"{path}.t1_s = {t['t1_s']!r}: must exceed t0_s = {t.get('t0_s', 0.0)!r}")
    if k == "table":
        for key in ("time_s", "value"):
            if key not in t:
                raise CaseError(f"{path}.{key}: required for amplitude type 'table'")
        if len(t["time_s"]) != len(t["value"]) or len(t["time_s"]) < 2:
            raise CaseError(f"{path}.value: needs as many entries as time_s (at least 2), "
                            f"got {len(t['value'])} and {len(t['time_s'])}")


_GEN_KEYS = {"box": ("size_m", "divisions", "origin_m"),
             "snow_bed": ("length_m", "width_m", "depth_m", "band_width_m", "fine_m", "coarse_m",
                          "fine_depth_m", "track_length_m", "growth"),
             "tire": ("preset", "studs", "rim_closing_travel_m", "circumferential_segments",
                      "sidewall_segments", "stud_protrusion_m", "stud_count", "stud_pin_diameter_m",
                      "groove_depth_m", "circumferential_grooves_m", "transverse_grooves",
                      "transverse_groove_fraction")}
_STUD_KEYS = ("stud_protrusion_m", "stud_count", "stud_pin_diameter_m")


#: elements of a generated box mesh (about 1 kB of state each): checked before allocation
MAX_ELEMENTS = 20_000_000
#: segments of the tire generator around or along a side wall (the thesis-size preset has 460 and 18 + 19)
MAX_TIRE_SEGMENTS = 20_000


def _mesh_check(t, path):
    if ("generator" in t) == ("file" in t):
        raise CaseError(f"{path}: give exactly one of 'generator' or 'file'")
    if t.get("generator") == "box":
        for k in ("size_m", "divisions"):
            if k not in t:
                raise CaseError(f"{path}.{k}: required for generator 'box'")
    if t.get("generator") == "box":
        n = math.prod(t["divisions"])
        if n > MAX_ELEMENTS:
            raise CaseError(f"{path}.divisions = {t['divisions']}: {n:.4g} elements, more than the limit of "
                            f"{MAX_ELEMENTS:.4g} (checked before the mesh is allocated)")
    if t.get("generator") == "snow_bed" and t.get("fine_m"):
        # every element is at least fine_m on a side: (L/fine_m + 1) per axis bounds the count from above
        n = math.prod(t[k] / t["fine_m"] + 1.0 for k in ("length_m", "width_m", "depth_m") if t.get(k))
        if n > MAX_ELEMENTS:
            raise CaseError(f"{path}.fine_m = {t['fine_m']!r}: up to {n:.4g} elements in the bed, more than the "
                            f"limit of {MAX_ELEMENTS:.4g} (checked before the mesh is allocated)")
    if t.get("generator") == "tire":
        for k, lim in (("circumferential_segments", MAX_TIRE_SEGMENTS), ("sidewall_segments", MAX_TIRE_SEGMENTS)):
            v = t.get(k)
            if v is not None and max(v if isinstance(v, list) else [v]) > lim:
                raise CaseError(f"{path}.{k} = {v!r}: more than {lim} segments (checked before the mesh is "
                                "allocated)")
    gen = t.get("generator")
    for k in t:
        owner = [g for g, keys in _GEN_KEYS.items() if k in keys]
        if owner and gen not in owner:
            raise CaseError(f"{path}.{k}: only used with generator {owner[0]!r} (this mesh: "
                            f"{gen or 'file'})")
    if t.get("studs") in ("none", False):
        for k in _STUD_KEYS:
            if t.get(k) is not None:
                raise CaseError(f"{path}.{k}: the tire has no studs ({path}.studs = {t['studs']!r})")


def _set_check(t, path):
    if sum(k in t for k in ("box_m", "nodes", "from")) != 1:
        raise CaseError(f"{path}: give exactly one of 'box_m', 'nodes' or 'from'")


def _bc_check(t, path):
    if t["type"] != "fixed" and "value" not in t:
        raise CaseError(f"{path}.value: required for type {t['type']!r}")


def _grooves(v):
    return None if all(w > 0 for _, w in v) else "each groove is [y_m, width_m] with width > 0"


dof = OneOf(Scalar(S, choices=DOFS + ROT_DOFS), Vector(item=Scalar(S, choices=DOFS + ROT_DOFS)))  # r*: shells

_MESH_SOURCE = {
    "generator": Scalar(S, default=None, choices=("box", "snow_bed", "tire"), doc="built-in mesh generator"),
    "length_m": Scalar(F, default=None, check=positive, doc="snow_bed: along travel (x)"),
    "width_m": Scalar(F, default=None, check=positive, doc="snow_bed: lateral (y)"),
    "depth_m": Scalar(F, default=None, check=positive, doc="snow_bed: depth (z), surface at z = 0"),
    "band_width_m": Scalar(F, default=None, check=positive, doc="snow_bed: refined band under the track"),
    "fine_m": Scalar(F, default=None, check=positive, doc="snow_bed: element size in the band"),
    "coarse_m": Scalar(F, default=None, check=positive, doc="snow_bed: largest element size"),
    "fine_depth_m": Scalar(F, default=None, check=positive, doc="snow_bed: refined depth below the surface"),
    "track_length_m": Scalar(F, default=None, check=positive, doc="snow_bed: refined length (default all)"),
    "growth": Scalar(F, default=None, check=lambda v: None if v >= 1 else "must be >= 1"),
    "size_m": Vector(3, default=None, item=Scalar(F, check=positive)),
    "divisions": Vector(3, default=None, item=Scalar(I, check=positive)),
    "origin_m": Vector(3, default=None),
    "preset": Scalar(S, default=None, choices=("coarse", "fine"), doc="tire: 215/70 R17 preset (docs/tire_model.md)"),
    "studs": Scalar((str, bool), default=None, check=lambda v: None if v in (True, False, "none", "retracted",
                                                                            "extended") else
                    "must be 'none', 'retracted' or 'extended' (true = 'retracted', false = 'none')",
                    doc="tire: 'none' (no studs), 'retracted' (flush, default) or 'extended' (2 mm out)"),
    "rim_closing_travel_m": Scalar(F, default=None, check=non_negative, doc="tire: rim halves start this far out"),
    "circumferential_segments": Scalar(I, default=None, check=positive, doc="tire: segments around"),
    "sidewall_segments": Vector(2, default=None, item=Scalar(I, check=positive),
                                doc="tire: side wall segments below and above the widest point"),
    "stud_protrusion_m": Scalar(F, default=None, check=non_negative,
                                doc="tire: stud tips this far above the tread surface (replaces the studs mode's)"),
    "stud_count": Scalar(I, default=None, check=positive, doc="tire: studs at equal pitch (preset: 120)"),
    "stud_pin_diameter_m": Scalar(F, default=None, check=positive, doc="tire: stud pin diameter (preset: 2.4 mm)"),
    "groove_depth_m": Scalar(F, default=None, check=positive,
                             doc="tire: tread (groove) depth; the under-tread takes the rest of the tread thickness"),
    "circumferential_grooves_m": Vector(default=None, item=Vector(2), check=_grooves,
                                        doc="tire: circumferential grooves as [lateral centre y, width] pairs"),
    "transverse_grooves": Scalar(I, default=None, check=non_negative,
                                 doc="tire: transverse grooves around the tire (blocks between them; 0: none)"),
    "transverse_groove_fraction": Scalar(F, default=None, check=lambda v: None if 0 < v < 1 else "must lie in (0, 1)",
                                         doc="tire: transverse groove width as a fraction of the block pitch"),
    "file": Scalar(S, default=None, doc="mesh file read with meshio (Abaqus .inp included)"),
}

MESH_INCLUDE = Table({
    "name": Scalar(S, doc="prefix of this mesh's sets; its elements form the element set <name>"),
    "offset_m": Vector(3, default=[0.0, 0.0, 0.0], doc="translation applied to this mesh"),
    **_MESH_SOURCE,
}, check=_mesh_check)

MESH = Table({
    **_MESH_SOURCE,
    "include": ListOf(MESH_INCLUDE, default=[], doc="further meshes (a snow bed beside a tire mesh); their "
                                                    "sets are named <name>_<set>"),
}, check=_mesh_check)

MATERIAL = Table({"law": Scalar(S, doc="material law name (fesnow material --list)")}, open=True)

HOURGLASS = Table({
    "kind": Scalar(S, default="stiffness", choices=HOURGLASS_KINDS),
    "coefficient": Scalar(F, default=0.1, check=non_negative),
    "viscous_coefficient": Scalar(F, default=0.1, check=non_negative),
})

EROSION = Table({
    "min_jacobian": Scalar(F, default=0.05, check=non_negative),
    "max_density_kgpm3": Scalar(F, default=917.0, check=positive),
    "max_log_strain": Scalar(F, default=None, check=positive),
    "interval_steps": Scalar(I, default=10, check=positive),
})

INITIAL_STRESS = Table({
    "part": Scalar(S),
    "type": Scalar(S, choices=("geostatic",)),
    "surface_z_m": Scalar(F, default=None, doc="free surface height (default: top of the part)"),
    "gravity_mps2": Scalar(F, default=9.81, check=positive),
    "k0": Scalar(F, default=None, check=non_negative,
                 doc="lateral/vertical stress ratio (default nu/(1 - nu))"),
})

MPM = Table({
    "cell_m": Scalar(F, default=None, check=positive, doc="grid spacing (fitted to the part's box per axis)"),
    "particles_per_cell": Scalar(I, default=2, check=positive, doc="particles per grid cell along each axis"),
    "walls": Table({f: Scalar(S, default="free" if f == "z+" else "stick" if f == "z-" else "slip", choices=MPM_WALLS)
                    for f in MPM_FACES}, default={},
                   doc="grid wall on each face of the part's box: free, slip (no normal velocity) or stick"),
    "margin_m": Scalar(F, default=None, check=positive,
                       doc="grid beyond a free face (default: half the box along that axis, at least 4 cells)"),
    "pic_blend": Scalar(F, default=1.0, check=unit_interval, doc="beta of the particle velocity update: 1 APIC, 0 FLIP"),
}, default=None)

PART = Table({
    "name": Scalar(S),
    "elements": Scalar(S, default="all", doc="'all' or an element set of the mesh"),
    "material": Scalar(S),
    "formulation": Scalar(S, default="C3D8R", choices=FORMULATIONS + SHELL_FORMULATIONS + MPM_FORMULATIONS),
    "hourglass": Table(HOURGLASS.fields, default={}),
    "erosion": Table(EROSION.fields, default=None),
    "section": SECTION,  # shell parts: thickness, points, offset, frame, rebar layers (docs/shells.md)
    "mpm": MPM,  # formulation "MPM": the background grid and the particles (docs/mpm.md)
})

SET = Table({
    "box_m": Vector(default=None, item=Vector(3), check=_box),
    "nodes": Vector(default=None, item=Scalar(I, check=non_negative)),
    "from": Scalar(S, default=None, doc="a generator or mesh set"),
}, check=_set_check)

AMPLITUDE = Table({
    "type": Scalar(S, choices=AMPLITUDE_KINDS),
    "value": OneOf(Scalar(F), Vector(), default=None),
    "t0_s": Scalar(F, default=None, check=non_negative),
    "t1_s": Scalar(F, default=None, check=positive),
    "from": Scalar(F, default=None),
    "to": Scalar(F, default=None),
    "time_s": Vector(default=None, check=_strictly_increasing),
}, check=_amplitude_check)

BC = Table({
    "set": Scalar(S),
    "dof": dof,
    "type": Scalar(S, choices=("fixed", "velocity", "displacement")),
    "value": Scalar(F, default=None, doc="m (displacement) or m/s (velocity), times the amplitude"),
    "amplitude": Scalar(S, default=None),
}, check=_bc_check)

LOAD = Table({
    "set": Scalar(S),
    "dof": Scalar(S, choices=DOFS),
    "value_N": Scalar(F),
    "distribute": Scalar(S, default="total", choices=("total", "per_node")),
    "amplitude": Scalar(S, default=None),
})

PRESSURE = Table({
    "surface": Scalar(S),
    "value_pa": Scalar(F),
    "amplitude": Scalar(S, default=None),
})

MASS_SCALING = Table({
    "target_dt_s": Scalar(F, check=positive),
    "parts": Vector(default=None, item=Scalar(S), doc="default: all parts"),
    "mode": Scalar(S, default="fixed", choices=("fixed", "variable")),
    "interval_steps": Scalar(I, default=100, check=positive),
})

RELAXATION = Table({
    "damping": Scalar(S, default="kinetic", choices=("kinetic", "mass")),
    "alpha_per_s": Scalar(F, default=None, check=positive),
    "ke_ratio": Scalar(F, default=1e-4, check=positive, doc="end when E_kin/E_int falls below"),
    "residual": Scalar(F, default=1e-3, check=positive,
                       doc="and |f_ext - f_int| on free dofs / |f_ext + R| below"),
    "min_time_s": Scalar(F, default=None, check=non_negative,
                         doc="earliest end (default: when every amplitude has reached its end)"),
})

OUTPUT = Table({
    "field_interval_s": Scalar(F, default=None, check=positive),
    "field_frames": Scalar(I, default=20, check=positive, doc="frames per stage if no interval"),
    "history_interval_s": Scalar(F, default=None, check=positive),
    "history_points": Scalar(I, default=200, check=positive),
    "reaction_sets": Vector(default=[], item=Scalar(S)),
    "displacement_sets": Vector(default=[], item=Scalar(S)),
    "column_sets": Vector(default=[], item=Scalar(S),
                          doc="node sets on a snow surface: history rho_<set>_kgpm3, the mean density of the "
                              "solid column under the set's x-y box, and A_<set>_m2, that box's area"),
    "distortion": Scalar((bool,), default=False,
                         doc="write min_scaled_jacobian (the smallest scaled corner Jacobian) of every hexahedron"),
})

INITIAL = Table({
    "set": Scalar(S, default="all"),
    "velocity_mps": Vector(3),
})

STAGE = Table({
    "name": Scalar(S),
    "kind": Scalar(S, default="dynamic", choices=("dynamic", "quasi_static")),
    "duration_s": Scalar(F, check=positive),
    "max_duration_s": Scalar(F, default=None, check=positive, doc="quasi-static: stop here at the latest"),
    "restart_from": Scalar(S, default=None),
    "bc": ListOf(BC, default=[]),
    "load": ListOf(LOAD, default=[]),
    "pressure": ListOf(PRESSURE, default=[]),
    "gravity_mps2": Vector(3, default=None),
    "initial_velocity": ListOf(INITIAL, default=[]),
    "mass_scaling": Table(MASS_SCALING.fields, default=None),
    "relaxation": Table(RELAXATION.fields, default={}),
    "output": Table(OUTPUT.fields, default={}),
    "dt_max_s": Scalar(F, default=None, check=positive),
    "erosion": Scalar((bool,), default=True, doc="apply the parts' erosion rules in this stage"),
    "allow_unconverged": Scalar((bool,), default=False,
                                doc="quasi-static: a stage that ends unconverged does not stop the run"),
    **_STAGE_INTERACTION,  # [[stage.rigid]] dof drives of rigid bodies and couplings (docs/contact.md)
    **_STAGE_CAVITY,  # [[stage.cavity]]: the sealed gas cavities of the stage
    "wheel": Table(STAGE_WHEEL.fields, default=None, check=STAGE_WHEEL.check),  # axle drive of the stage
})

SOLVER = Table({
    "safety_factor": Scalar(F, default=0.9, check=unit_interval),
    "bulk_viscosity": Vector(2, default=[0.06, 1.2], item=Scalar(F, check=non_negative)),
    "checkpoint_interval_s": Scalar(F, default=300.0, check=positive, doc="wall-clock seconds"),
    "inverted_corners": Scalar(S, default="stop", choices=("stop", "report"),
                               doc="a hexahedron corner Jacobian <= 0: stop the run, or count it in the health"),
    "first_checkpoint_s": Scalar(F, default=10.0, check=positive,
                                 doc="first checkpoint of a stage after this many wall-clock seconds"),
    "first_checkpoint_steps": Scalar(I, default=2000, check=positive,
                                     doc="or after this many steps of the stage, whichever comes first"),
    "energy_error_limit": Scalar(F, default=0.05, check=positive,
                                 doc="stop a run whose energy-balance error exceeds this"),
})

ENVIRONMENT = Table({
    "temperature_c": Scalar(F, default=None, check=lambda v: None if -90.0 <= v <= 60.0 else
                            "must lie in [-90, 60] °C", doc="ambient temperature (effects: docs/effects.md)"),
}, default={})

def _gap_range(t, path):
    if (t.get("key") is None) == (not t.get("keys")):
        raise CaseError(f"{path}: give either key (one dotted case key) or keys (several set to the same value), "
                        f"got key = {t.get('key')!r}, keys = {t.get('keys')!r}")
    if not t["lo"] <= t["nominal"] <= t["hi"]:
        raise CaseError(f"{path}: needs lo <= nominal <= hi, got lo = {t['lo']!r}, nominal = {t['nominal']!r}, "
                        f"hi = {t['hi']!r}")


# [gap]: how `fesnow gap` maps measured-data conditions onto this case (docs/gap.md); read by fesnow.gap only
GAP_CONDITION = Table({
    "keys": ListOf(Scalar(S), doc="dotted case keys (docs/sweep.md) that this condition sets"),
    "scale": Scalar(F, default=1.0, doc="key value = scale * condition + offset"),
    "offset": Scalar(F, default=0.0),
})
GAP_PARAM = Table({
    "key": Scalar(S, default=None, doc="dotted case key of a model parameter that recalibration may move"),
    "keys": ListOf(Scalar(S), default=[], doc="or several dotted keys that take the same value (e.g. mu of "
                   "several contact pairs)"),
    "nominal": Scalar(F), "lo": Scalar(F), "hi": Scalar(F),
}, check=lambda t, path: _gap_range(t, path))
GAP_PLATE = Table({
    "set": Scalar(S, doc="the plate's node set (listed in the stage's reaction_sets, displacement_sets and "
                         "column_sets)"),
    "stage": Scalar(S, doc="the stage that presses the plate in"),
}, default=None)
GAP = Table({
    "conditions": MapOf(GAP_CONDITION, default={}),
    "plate": GAP_PLATE,
    "fixed": MapOf(Scalar((str, float, int)), default={},
                   doc="conditions the model holds at one value (a measured row with another is refused)"),
    "recalibrate": MapOf(GAP_PARAM, default={}),
    "numerics": MapOf(Table({}, open=True), default={},
                      doc="refinement runs of the numerical screen: name -> {dotted key = value}"),
    "signature_strength": MapOf(Scalar(F), default={},
                                doc="effect -> strength of its signature runs (default: the registry default)"),
}, default=None)

CASE = Table({
    "schema_version": Scalar(I),
    "title": Scalar(S, default=""),
    "description": Scalar(S, default=""),
    "mesh": MESH,
    "materials": MapOf(MATERIAL),
    "part": ListOf(PART),
    "sets": MapOf(SET, default={}),
    "surfaces": MapOf(Table({"from": Scalar(S)}), default={}),
    "amplitudes": MapOf(AMPLITUDE, default={}),
    "solver": Table(SOLVER.fields, default={}),
    "initial_stress": ListOf(INITIAL_STRESS, default=[]),
    **_INTERACTION_TABLES,  # rigid_body, coupling, contact, general_contact, tie (docs/contact.md)
    **_STUD_LAW_TABLES,  # stud_law: studs as a force law at tread nodes (docs/mpm.md)
    **_CAVITY_TABLES,  # cavity: sealed gas cavities (explicit/cavity.py)
    "environment": ENVIRONMENT,
    "gap": GAP,  # measured-data condition mapping of `fesnow gap` (docs/gap.md)
    "wheel": Table(WHEEL.fields, default=None),  # which body is the axle, parts the tire, pairs the ground
    "stage": ListOf(STAGE),
})
