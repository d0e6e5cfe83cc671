"""The build layer: a validated case (:mod:`fesnow.case`) resolved against the physics registries and
turned into a model (mesh, element blocks) and its interactions (rigid bodies, groups, contact, ties).
It imports the case layer and the physics packages; neither imports it (docs/architecture.md).

>>> from fesnow.build import load_case, build_model, build_interactions
>>> case = load_case("cases/rubber_block.toml")     # read, validated, materials resolved
>>> model = build_model(case)
"""
from .interactions import build_interactions
from .mesh import Mesh, build_mesh
from .model import check_runnable, check_stage_references, check_step_budget, build_model
from .resolve import load_case, resolve_case, validate_case

__all__ = ["load_case", "validate_case", "resolve_case", "build_mesh", "Mesh", "build_model",
           "check_stage_references", "check_step_budget", "check_runnable", "build_interactions"]
