"""The snow column under a node set (stage output ``column_sets``, docs/case_format.md "Output").

The column of a set is the solid (hexahedral) elements of the blocks that hold its nodes whose current
centroids lie in the current x-y bounding box of the set's nodes: the snow now under the plate or in the
rut, as a core taken there would sample it. Mass is conserved element by element, so the column's mean
density is its mass over its volume,

    rho = sum_e rho0_e V0_e / sum_e J_e V0_e    (J_e: the element's mean det F; eroded elements left out),

the final rut density of Richmond (1995), CRREL Report 95-7 (z = h (1 - rho0 / rho_f) for a column that
compacts in one dimension). ``A`` is the box's area: a plate's mean contact pressure is -RF_z / A.
"""
from __future__ import annotations

import numpy as np

from fesnow.errors import CaseError


class Column:
    """The column of elements under one node set of ``model``."""

    def __init__(self, model, name: str):
        self.ids = model.node_sets[name]
        self.name = name
        lo, hi = self._box(model.X[self.ids])
        self.area = float(np.prod(hi - lo))
        if not self.area > 0.0:
            raise CaseError(f"output.column_sets: node set {name!r} spans no area in x-y (its nodes' bounding "
                            f"box is {(hi - lo).tolist()} m): a column needs a surface patch")
        in_set = np.zeros(len(model.X), bool)
        in_set[self.ids] = True
        self.blocks = [k for k, b in enumerate(model.blocks) if b.cell_type == "hexahedron" and in_set[b.conn].any()]
        if not self.blocks:
            raise CaseError(f"output.column_sets: node set {name!r} is on no solid (hexahedral) block")

    @staticmethod
    def _box(x):
        return x[:, :2].min(axis=0), x[:, :2].max(axis=0)

    def members(self, model, x: np.ndarray, alive=None):
        """(block index, element ids) of the elements whose centroids at positions ``x`` lie under the set's
        x-y box there (and are alive: ``alive[k]`` per block, None for all)."""
        lo, hi = self._box(x[self.ids])
        out = []
        for k in self.blocks:
            c = x[model.blocks[k].conn].mean(axis=1)[:, :2]
            inside = np.all((c >= lo) & (c <= hi), axis=1)
            if alive is not None:
                inside &= alive[k] != 0
            out.append((k, np.nonzero(inside)[0]))
        return out

    def density(self, model, state) -> float:
        """Mean density (kg/m^3) of the alive elements whose current centroids lie under the set's current
        x-y box; NaN when none does."""
        m = v = 0.0
        for k, e in self.members(model, model.X + state.u, [bs["alive"] for bs in state.blocks]):
            b, bs = model.blocks[k], state.blocks[k]
            J = np.linalg.det(b.deformation_gradient(bs, state.buf, state.u)[e]).mean(axis=1)
            m += float(b.element_mass()[e].sum())
            v += float((J * b.V0[e]).sum())
        return m / v if v > 0.0 else float("nan")

    def describe(self, model) -> str:
        """One line for ``fesnow check``: the column at the reference state."""
        mem = self.members(model, model.X)
        n = sum(len(e) for _, e in mem)
        mass = sum(float(model.blocks[k].element_mass()[e].sum()) for k, e in mem)
        return (f"  column {self.name!r}: {n} solid elements under its {self.area:.4g} m^2 box, {mass:.4g} kg "
                f"(history rho_{self.name}_kgpm3, A_{self.name}_m2)")
