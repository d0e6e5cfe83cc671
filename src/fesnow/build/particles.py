"""A part with ``formulation = "MPM"``: material points seeded from its hexahedra, its background grid
(docs/mpm.md). The particles become new nodes of the model; the part's hexahedra and the nodes only
they use leave it."""
from __future__ import annotations

import numpy as np

from fesnow.errors import CaseError
from fesnow.mpm.block import ParticleBlock
from fesnow.mpm.seed import make_grid, seed_hexahedra


def build_particle_part(i: int, p: dict, law, params, X: np.ndarray, conn: np.ndarray, first_node: int):
    """(block, particle coordinates) of part ``p`` (index ``i``) over the hexahedra ``conn``; the
    particles get node ids first_node, first_node + 1, ..."""
    where = f"part[{i}]"
    mp = p.get("mpm")
    if mp is None or mp.get("cell_m") is None:
        raise CaseError(f"{where}.mpm.cell_m: required for formulation 'MPM' (the grid spacing, m)")
    if p.get("erosion") is not None:
        raise CaseError(f"{where}.erosion: material points do not erode (formulation 'MPM'); remove it")
    Xe = X[np.unique(conn)]
    lo, hi = Xe.min(axis=0), Xe.max(axis=0)
    size = hi - lo
    margin = mp.get("margin_m")
    if margin is None:
        margin = max(0.5 * float(size.max()), 4.0 * mp["cell_m"])
    grid = make_grid(lo, hi, mp["cell_m"], mp["walls"], margin)
    n_cells = grid.n_nodes
    if n_cells > 2e8:
        raise CaseError(f"{where}.mpm.cell_m = {mp['cell_m']!r}: the grid would have {n_cells:.3g} nodes "
                        "(more than 2e8); use a coarser grid or a smaller part")
    xp, vp = seed_hexahedra(X, conn, grid.h, mp["particles_per_cell"])
    ids = np.arange(first_node, first_node + len(xp))[:, None]
    blk = ParticleBlock(p["name"], p["name"], ids, law, params, law.pack(params), vp, grid,
                        beta=mp["pic_blend"], top_z=float(hi[2]))
    return blk, xp
