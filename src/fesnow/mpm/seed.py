"""Material points seeded from a hexahedral mesh, and the background grid around them (numpy only).

Each hexahedron is split into n0 x n1 x n2 sub-cells in its natural coordinates, n_k = max(1,
round(ppc * edge_k / h)) along its local axis k, so that the particle spacing is about h / ppc
everywhere (a graded bed such as ``meshing.snow_bed`` gets more points per coarse element). A point
sits at the centre of its sub-cell, xi_k = -1 + (2 m + 1) / n_k, and carries the sub-cell's volume
(its 2 x 2 x 2 Gauss rule, exact for the trilinear map), so the particles hold the mesh's volume.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fesnow.elements.hex8_geometry import GAUSS, XI, shape_derivatives

WALL_KINDS = {"free": 0, "slip": 1, "stick": 2}
FACES = ("x-", "x+", "y-", "y+", "z-", "z+")


def seed_hexahedra(X: np.ndarray, conn: np.ndarray, h: np.ndarray, ppc: int) -> tuple[np.ndarray, np.ndarray]:
    """Particle positions (np, 3) and reference volumes (np,) of the hexahedra conn over nodes X."""
    Xe = X[conn]  # (ne, 8, 3)
    # local edge vectors: node 0->1 (xi), 0->3 (eta), 0->4 (zeta), mean over the four parallel edges
    e = np.stack([(Xe[:, [1, 2, 6, 5]] - Xe[:, [0, 3, 7, 4]]).mean(axis=1),
                  (Xe[:, [3, 2, 6, 7]] - Xe[:, [0, 1, 5, 4]]).mean(axis=1),
                  (Xe[:, [4, 5, 6, 7]] - Xe[:, [0, 1, 2, 3]]).mean(axis=1)], axis=1)  # (ne, 3, 3)
    hmin = float(np.min(h))
    nsub = np.maximum(1, np.rint(ppc * np.linalg.norm(e, axis=2) / hmin)).astype(np.int64)  # (ne, 3)
    xs, vs = [], []
    for key in np.unique(nsub, axis=0):  # elements with the same split share the natural coordinates
        sel = np.nonzero((nsub == key).all(axis=1))[0]
        g = [-1.0 + (2.0 * np.arange(n) + 1.0) / n for n in key]
        xi = np.stack(np.meshgrid(*g, indexing="ij"), axis=-1).reshape(-1, 3)  # (q, 3)
        N = np.prod(1.0 + xi[:, None, :] * XI[None, :, :], axis=2) / 8.0  # (q, 8)
        Xs = Xe[sel]
        xs.append(np.einsum("qa,ead->eqd", N, Xs).reshape(-1, 3))
        # the sub-cell's volume by its own 2 x 2 x 2 Gauss rule (exact: det J of a trilinear map has degree
        # 2 in each coordinate)
        xg = xi[:, None, :] + GAUSS[None, :, :] / key[None, None, :]  # (q, 8, 3)
        J = np.einsum("qgak,ead->eqgdk", shape_derivatives(xg), Xs)
        vs.append((np.linalg.det(J).sum(axis=2) / np.prod(key)).reshape(-1))
    return np.concatenate(xs), np.concatenate(vs)


@dataclass
class Grid:
    """A uniform background grid: node (i, j, k) at origin + (i, j, k) * h; ``walls[d]`` = (lower wall
    node index, upper wall node index, lower kind, upper kind) along axis d (kinds: WALL_KINDS)."""

    origin: np.ndarray  # (3,)
    h: np.ndarray  # (3,)
    dims: np.ndarray  # (3,) int64 nodes per axis
    walls: np.ndarray  # (3, 4) int64

    @property
    def n_nodes(self) -> int:
        return int(np.prod(self.dims))


def make_grid(lo: np.ndarray, hi: np.ndarray, cell: float, walls: dict[str, str], margin: float) -> Grid:
    """The grid over the box [lo, hi]: cells of about ``cell`` fitted to the box along each axis; a face
    with a wall lies on a grid plane, a free face gets ``margin`` of grid beyond it; two ghost nodes
    beyond every face keep each particle's 3 x 3 x 3 stencil on the grid."""
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    n = np.maximum(1, np.rint((hi - lo) / cell)).astype(np.int64)
    h = (hi - lo) / n
    wl = np.zeros((3, 4), np.int64)
    origin = np.empty(3)
    dims = np.empty(3, np.int64)
    for d in range(3):
        k_lo, k_hi = WALL_KINDS[walls.get(FACES[2 * d], "free")], WALL_KINDS[walls.get(FACES[2 * d + 1], "free")]
        e_lo = 0 if k_lo else int(np.ceil(margin / h[d]))
        e_hi = 0 if k_hi else int(np.ceil(margin / h[d]))
        origin[d] = lo[d] - (e_lo + 2) * h[d]
        i_lo = e_lo + 2
        i_hi = i_lo + n[d]
        dims[d] = i_hi + e_hi + 3
        wl[d] = (i_lo if k_lo else -1, i_hi if k_hi else dims[d] + 1, k_lo, k_hi)
    return Grid(origin, h, dims, wl)
