"""The step protocol: what ``Solver.step`` calls on the objects attached to it, and in which order
(docs/architecture.md, "The step").

Per step n -> n+1, after the element forces and the external forces at t^n:

1. every :class:`ForceTerm` in attachment order: ``add_forces(solver, dt)`` adds to f_ext
   (contact pairs, then ties; a compliant stud mounting first of all);
2. the prescribed velocities of the stage drive at t^(n+1/2), then every :class:`Constraint` in order:
   ``apply(solver, dt)`` writes the velocities of the dofs it reserved in the drive (rigid bodies and
   groups, then ties);
3. the central difference; the energies, where each force term's ``energy()`` (dissipation and penalty
   energy) is booked and the work it did through f_ext (``take_fext_work()``) is taken out of W_ext;
4. every :class:`Monitor`: ``after_step(solver)`` on the committed state (erosion).

The stable step is the least of the elements' and of every constraint's ``stable_dt(solver)``.
A class states what it is by subclassing the protocol (and inherits the defaults: no work through f_ext,
no stable-step limit); ``check(obj, protocol)`` names what an object lacks. numba-free.
"""
from __future__ import annotations

import math
from typing import Protocol

from fesnow.protocols import require


class ForceTerm(Protocol):
    """Adds forces at t^n to the solver's f_ext (contact, ties, connectors)."""

    def add_forces(self, solver, dt: float) -> None: ...

    def energy(self) -> float:
        """Energy the term holds or dissipated (frictional dissipation + penalty energy), J."""
        return 0.0

    def take_fext_work(self) -> float:
        """Work its forces did through f_ext since the last call (booked by the update as external
        work, which it is not); 0 for a term that does none."""
        return 0.0


class Constraint(Protocol):
    """Sets the velocities at t^(n+1/2) of the dofs it reserved in the drive (``Drive.reserve_*``)."""

    def apply(self, solver, dt: float) -> None: ...

    def stable_dt(self, solver) -> float:
        """The largest stable step it allows before the safety factor (inf: no limit)."""
        return math.inf


class Monitor(Protocol):
    """Looks at the committed state after each step (and may change it: erosion)."""

    def after_step(self, solver) -> None: ...


def check(obj, protocol) -> None:
    """Raise TypeError naming the methods of ``protocol`` that ``obj`` lacks."""
    require(obj, protocol, f"{type(obj).__name__} attached as a {protocol.__name__}")
