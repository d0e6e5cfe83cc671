"""The element-block interface: what the solver, the model, the output and the contact surfaces use of a
block of elements. ``fesnow.model.ElementBlock`` (C3D8R, C3D8 F-bar) and
``fesnow.elements.shell4.ShellBlock`` (S4R) implement it; a new element type implements it too
(docs/extending.md). numba-free: the kernels a block calls live in its own ``*_kernels.py``.

The arrays of a block's dynamic state (``state_arrays``) are a dict the solver keeps per block and
hands back to ``compute``, ``cell_fields`` and the optional hooks; the solver reads ``fe`` (element
nodal forces, (ne, nodes_per_element, 3)), ``dte`` (element stable steps), ``alive`` and ``eint``
from it and checkpoints every array in it.
"""
from __future__ import annotations

from typing import Any, Protocol, runtime_checkable

import numpy as np

from fesnow.protocols import methods


@runtime_checkable
class ElementBlockLike(Protocol):
    """One block of elements of one formulation and one material law."""

    name: str
    part: str
    formulation: str  #: "C3D8R", "C3D8", "S4R"
    conn: np.ndarray  #: (ne, nodes_per_element) node ids
    law: Any  #: the block's :class:`fesnow.materials.base.Law`
    props: np.ndarray  #: the law's packed parameters
    mass_scale: np.ndarray | None  #: (ne,) factor >= 1 on the element density (mass scaling)
    cell_type: str  #: meshio/XDMF cell type of the output ("hexahedron", "quad")
    nodes_per_element: int

    @property
    def ne(self) -> int: ...

    @property
    def nip(self) -> int: ...  # material points per element (state arrays' second axis)

    def prepare(self, X: np.ndarray) -> None:
        """Reference operators, stiffness and scratch arrays from the reference coordinates X (nn, 3)."""

    def element_mass(self) -> np.ndarray:
        """(ne,) element masses without mass scaling."""

    def add_mass(self, m: np.ndarray) -> None:
        """Add the block's lumped nodal masses (with mass scaling) to m (nn,)."""

    def compute(self, bs: dict, X, u, v, buf: int, dt: float, b1: float, b2: float) -> None:
        """Element forces at the current state into bs["fe"], one row per chunk into ``self.out``
        (columns of ``fesnow.elements.hex8_kernels``: stable step, work, hourglass energy, errors)."""

    def cell_fields(self, bs: dict, buf: int, u: np.ndarray) -> dict[str, np.ndarray]:
        """Per-element output fields (stress, Mises, history ...)."""

    def state_nbytes(self) -> int:
        """Bytes of ``state_arrays()`` (checked against the memory budget before allocation)."""

    def state_arrays(self) -> dict[str, np.ndarray]:
        """A fresh dynamic state of the block."""


@runtime_checkable
class ExtraDofs(Protocol):
    """Optional: a block with degrees of freedom of its own (the shells' nodal rotations). ``Model.prepare``
    calls ``link`` once every block is prepared: the blocks of a model share one registry of those dofs
    (``Model.rotations``; its prescribed dofs are the stage drive's ``rot``). The solver calls the others
    after the translations' central difference, for the kinetic energy and at a kinetic-damping restart."""

    def link(self, model): ...

    def update_extra_dofs(self, solver, bs: dict, dt: float) -> None: ...

    def extra_kinetic_energy(self, solver, bs: dict) -> float: ...

    def zero_extra_velocity(self, solver, bs: dict) -> float: ...


class ExternalThroughGrid(Protocol):
    """Optional: a block whose nodes receive their external forces through a background grid (material
    points, docs/mpm.md). The solver calls it after the force terms, before the constraints."""

    def distribute_external(self, solver, bs: dict, dt: float) -> None: ...


def check_block(block) -> None:
    """Raise TypeError naming what ``block`` lacks of :class:`ElementBlockLike` (and, if it has any of
    the hooks, of :class:`ExtraDofs`)."""
    missing = [k for k in ("name", "part", "formulation", "conn", "law", "props", "cell_type", "nodes_per_element",
                           "ne", "nip", "prepare", "element_mass", "add_mass", "compute", "cell_fields",
                           "state_nbytes", "state_arrays") if not hasattr(block, k)]
    hooks = methods(ExtraDofs)
    if any(hasattr(block, h) for h in hooks):
        missing += [h for h in hooks if not hasattr(block, h)]
    if missing:
        raise TypeError(f"element block {getattr(block, 'name', block)!r} of type {type(block).__name__} lacks "
                        f"{missing} (fesnow.elements.protocol)")
