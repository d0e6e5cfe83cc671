"""Element erosion: elements that distort past a criterion leave the mesh, and their mass and stored
strain energy are booked.

Criteria (any one erodes an element): a corner Jacobian <= 0 (an inverted element, found by the
solver's element-health check every step: :meth:`Erosion.inverted`); the volume ratio J = det F below
``min_jacobian``; the current
density rho0/J above ``max_density_kgpm3`` (default: ice, 917 kg/m^3, so snow never exceeds ice
density silently); the largest principal logarithmic strain magnitude above ``max_log_strain``.
An eroded element keeps zero force and an infinite stable time step; its nodes keep their mass (as
LS-DYNA does), so momentum is unchanged. The energy balance stays closed: the internal work done on
the element remains in W_int; ``E_eroded`` reports the part of E_int that left with eroded elements.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fesnow.explicit.protocol import Monitor


@dataclass
class ErosionRule:
    block: int
    min_jacobian: float | None = 0.05
    max_density_kgpm3: float | None = 917.0
    max_log_strain: float | None = None
    interval_steps: int = 10


class Erosion(Monitor):
    """A solver monitor checking its rules every ``interval_steps`` steps."""

    def __init__(self, rules: list[ErosionRule]):
        self.rules = rules
        self.eroded_mass = 0.0
        self.eroded_energy = 0.0
        self.eroded_count = 0
        self.inverted_count = 0  # of which eroded for an inverted corner
        self.enabled = True
        self.listeners: list = []  # objects with elements_eroded(n), told after each erosion (contact pairs)

    def after_step(self, solver) -> None:
        if not self.enabled:
            return
        s = solver.state
        for r in self.rules:
            if s.step % r.interval_steps:
                continue
            b, bs = solver.model.blocks[r.block], s.blocks[r.block]
            alive = bs["alive"].astype(bool)
            F = b.deformation_gradient(bs, s.buf, s.u)
            J = np.linalg.det(F).mean(axis=1)
            bad = np.zeros(b.ne, bool)
            if r.min_jacobian is not None:
                bad |= J < r.min_jacobian
            if r.max_density_kgpm3 is not None:
                bad |= b.props[0] / np.maximum(J, 1e-300) > r.max_density_kgpm3
            if r.max_log_strain is not None:
                lam = np.linalg.eigvalsh(np.einsum("epki,epkj->epij", F, F)).clip(1e-300)
                bad |= (0.5 * np.abs(np.log(lam))).max(axis=(1, 2)) > r.max_log_strain
            new = np.nonzero(bad & alive)[0]
            if new.size:
                self.erode(b, bs, new)

    def inverted(self, solver, block: int, ids: np.ndarray) -> bool:
        """Erode elements of ``block`` whose corner Jacobian inverted (the solver's element health check);
        False when erosion is off in this stage (the solver then stops on them)."""
        if not self.enabled:
            return False
        bs = solver.state.blocks[block]
        ids = ids[bs["alive"][ids].astype(bool)]
        if ids.size:
            self.erode(solver.model.blocks[block], bs, ids)
            self.inverted_count += int(ids.size)
        return True

    def erode(self, b, bs, ids: np.ndarray) -> None:
        bs["alive"][ids] = 0
        bs["fe"][ids] = 0.0
        bs["sig"][ids] = 0.0
        bs["dte"][ids] = np.inf
        self.eroded_mass += float((b.props[0] * b.V0[ids]).sum())
        self.eroded_energy += float(bs["eint"][ids].sum())
        self.eroded_count += int(ids.size)
        for listener in self.listeners:
            listener.elements_eroded(int(ids.size))

    def state(self) -> dict:
        return {"eroded_mass_kg": self.eroded_mass, "eroded_energy_J": self.eroded_energy,
                "eroded_elements": self.eroded_count, "eroded_inverted": self.inverted_count}

    def load(self, d: dict) -> None:
        self.eroded_mass = float(d["eroded_mass_kg"])
        self.eroded_energy = float(d["eroded_energy_J"])
        self.eroded_count = int(d["eroded_elements"])
        self.inverted_count = int(d.get("eroded_inverted", 0))
