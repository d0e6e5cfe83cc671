"""All interactions of a model (rigid bodies and couplings, contact pairs, ties) and their wiring into
the solver: contact pairs and ties are force terms (in that order, so that a tie hands on the contact
forces of its slave nodes), rigid bodies and ties are constraints (in that order, so that a tie whose
master is a rigid body's node sees its velocity). The stud laws (``studs``, :mod:`fesnow.contact.stud_law`)
are force terms after the pairs (each reads its host pair's contact of the step) and answer as pairs do
(history, health, node forces, checkpoint arrays). The sealed gas cavities (``cavities``,
:mod:`fesnow.explicit.cavity`) are force terms before the ties (a tie hands on their pressure on its slave
nodes), sealed and opened per stage. Built once per run; each stage sets the bodies'
dof drives (:meth:`stage_setup`, after ``Solver.set_drive``)."""
from __future__ import annotations

import numpy as np


class Interactions:
    def __init__(self, bodies=(), pairs=(), ties=(), studs=(), cavities=()):
        self.bodies = list(bodies)
        self.pairs = list(pairs)
        self.ties = list(ties)
        self.studs = list(studs)
        self.cavities = list(cavities)

    def __bool__(self) -> bool:
        return bool(self.bodies or self.pairs or self.ties or self.cavities)

    @property
    def ground_terms(self) -> list:
        """Pairs and stud laws: every term whose node forces the wheel can name."""
        return self.pairs + self.studs

    def body(self, name: str):
        for b in self.bodies:
            if b.name == name:
                return b
        raise KeyError(name)

    def attach(self, solver) -> None:
        """The pairs and ties as force terms, the bodies and ties as constraints (module docstring)."""
        solver.attach(force_terms=self.pairs + self.studs + self.cavities + self.ties,
                      constraints=self.bodies + self.ties)
        solver.interactions = self

    def stage_setup(self, solver, drives: dict | None = None, initial: dict | None = None,
                    reset_peaks: bool = True, sealed: dict | None = None) -> None:
        """drives: body name -> [(dof, kind, value, amp index)]; initial: body name -> (V, W) or None;
        reset_peaks: start the stage's contact peaks (not when a stage resumes from a checkpoint);
        sealed: cavity name -> seal_pa of the stage's [[stage.cavity]] (the others are opened)."""
        drives = drives or {}
        for c in self.cavities:
            c.set_stage(solver, (sealed or {}).get(c.name))
        for b in self.bodies:
            b.set_drive(solver, drives.get(b.name, ()))
            if initial and initial.get(b.name):
                b.set_initial_velocity(*initial[b.name])
        for t in self.ties:
            t.set_drive(solver)
        if reset_peaks:
            for p in self.ground_terms:
                p.reset_stage_peaks()

    def stable_dt(self, solver) -> float:
        return min([b.stable_dt(solver) for b in self.bodies] + [np.inf])

    def limiting_body(self, solver):
        best, dt = None, np.inf
        for b in self.bodies:
            d = b.stable_dt(solver)
            if d < dt:
                best, dt = b, d
        return best, dt

    # --- outputs --------------------------------------------------------------------------------
    def history(self) -> dict:
        row = {}
        for p in self.ground_terms:
            row.update(p.history())
        for b in self.bodies:
            row.update(b.history())
        for c in self.cavities:
            row.update(c.history())
        return row

    def free_residual(self) -> float:
        """Norm of the out-of-balance force (and moment) on the free dofs of the rigid bodies, for the
        dynamic-relaxation criterion (their slave nodes are prescribed dofs of the nodal residual)."""
        r2 = 0.0
        for b in self.bodies:
            if hasattr(b, "free_residual"):
                r2 += float(b.free_residual()) ** 2
        return float(np.sqrt(r2))

    def point_fields(self, nn: int) -> dict:
        f: dict = {}
        for p in self.pairs:
            p.point_fields(nn, f)
        return f

    def health(self) -> dict:
        out = {}
        if self.pairs:
            out["contact"] = {p.name: p.health() for p in self.ground_terms}
            out["max_penetration_ratio"] = max(p.health()["max_penetration_ratio"] for p in self.pairs)
        if self.bodies:
            out["rigid_bodies"] = {b.name: b.health() for b in self.bodies}
        if self.ties:
            out["ties"] = {t.name: t.health() for t in self.ties}
        if self.cavities:
            out["cavities"] = {c.name: c.health() for c in self.cavities}
        return out

    def state_arrays(self) -> dict:
        out = {}
        for kind, items in (("pair", self.pairs), ("body", self.bodies), ("tie", self.ties), ("stud", self.studs),
                           ("cavity", self.cavities)):
            for i, it in enumerate(items):
                for k, a in it.state_arrays().items():
                    out[f"{kind}{i}_{it.name}/{k}"] = a
        return out

    def update_surfaces(self, solver) -> None:
        """Rebuild contact surfaces whose blocks lost elements (erosion); before a checkpoint's arrays
        are copied in, so that their sizes match."""
        for p in self.pairs:
            p.update_surfaces(solver)

    def restore(self, solver) -> None:
        """After arrays were loaded from a checkpoint."""
        for p in self.pairs:
            p.restore(solver.model.X, solver.state.u)

