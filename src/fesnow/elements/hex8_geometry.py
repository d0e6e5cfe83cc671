"""Reference-configuration operators of the 8-node hexahedron, computed once per element block.

Node order is Abaqus/VTK: 0-3 the bottom face counter-clockwise, 4-7 the top face.

* ``mean_gradient``: Flanagan & Belytschko (1981) mean-quadrature gradient
  G_a = (1/V0) int_V0 dN_a/dX dV, integrated exactly by 2x2x2 Gauss quadrature (the integrand is at
  most cubic in each natural coordinate). A linear field is reproduced exactly (patch test):
  sum_a X_a (x) G_a = I, sum_a G_a = 0.
* ``hourglass_vectors``: the four FB hourglass base vectors gamma_alpha = (h_alpha - (h_alpha.X) G)/sqrt(8),
  orthogonal to every linear field, so the hourglass displacement sum_a u_a gamma_alpha,a vanishes for
  any affine motion, rigid rotation included.
* ``gauss_gradients``: dN_a/dX and det(J) w at the eight Gauss points, for the fully integrated element.
"""
from __future__ import annotations

import numpy as np

XI = np.array([[-1, -1, -1], [1, -1, -1], [1, 1, -1], [-1, 1, -1],
               [-1, -1, 1], [1, -1, 1], [1, 1, 1], [-1, 1, 1]], dtype=np.float64)
_G = 1.0 / np.sqrt(3.0)
GAUSS = XI * _G  #: 2x2x2 Gauss points (weights 1), ordered like the nodes
HOURGLASS = np.stack([XI[:, 0] * XI[:, 1], XI[:, 1] * XI[:, 2], XI[:, 0] * XI[:, 2],
                      XI[:, 0] * XI[:, 1] * XI[:, 2]])  #: (4, 8) base vectors h_alpha
FACES = np.array([[0, 3, 2, 1], [4, 5, 6, 7], [0, 1, 5, 4], [1, 2, 6, 5], [2, 3, 7, 6], [3, 0, 4, 7]])
#: the six faces with outward normals by the right-hand rule (Abaqus S1..S6)


def shape_derivatives(xi: np.ndarray) -> np.ndarray:
    """dN_a/dxi_j at natural points ``xi`` (..., 3) -> (..., 8, 3)."""
    xi = np.asarray(xi, dtype=np.float64)
    one = 1.0 + xi[..., None, :] * XI  # (..., 8, 3)
    d = np.empty(one.shape)
    d[..., 0] = XI[:, 0] * one[..., 1] * one[..., 2]
    d[..., 1] = XI[:, 1] * one[..., 0] * one[..., 2]
    d[..., 2] = XI[:, 2] * one[..., 0] * one[..., 1]
    return d / 8.0


_DN = shape_derivatives(GAUSS)  # (8g, 8, 3)
_DN_A = np.ascontiguousarray(_DN.transpose(1, 0, 2).reshape(8, 24))  # [a, (g, j)]


def _jacobians(X: np.ndarray) -> np.ndarray:
    """J (ne, 8 gauss, 3, 3), J_ij = dX_i/dxi_j, of element coordinates X (ne, 8, 3) (one GEMM)."""
    ne = X.shape[0]
    Xt = np.ascontiguousarray(np.swapaxes(X, 1, 2)).reshape(ne * 3, 8)
    return np.ascontiguousarray((Xt @ _DN_A).reshape(ne, 3, 8, 3).transpose(0, 2, 1, 3))


def _det_adj3(J: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """det and adjugate (inverse times det) of a stack of 3x3 matrices, in closed form."""
    a, b, c = J[..., 0, 0], J[..., 0, 1], J[..., 0, 2]
    d, e, f = J[..., 1, 0], J[..., 1, 1], J[..., 1, 2]
    g, h, i = J[..., 2, 0], J[..., 2, 1], J[..., 2, 2]
    adj = np.empty(J.shape)
    adj[..., 0, 0] = e * i - f * h
    adj[..., 1, 0] = f * g - d * i
    adj[..., 2, 0] = d * h - e * g
    adj[..., 0, 1] = c * h - b * i
    adj[..., 1, 1] = a * i - c * g
    adj[..., 2, 1] = b * g - a * h
    adj[..., 0, 2] = b * f - c * e
    adj[..., 1, 2] = c * d - a * f
    adj[..., 2, 2] = a * e - b * d
    det = a * adj[..., 0, 0] + b * adj[..., 1, 0] + c * adj[..., 2, 0]
    return det, adj


def reference_operators(X: np.ndarray, full: bool = False) -> dict[str, np.ndarray]:
    """The reference operators of elements X (ne, 8, 3): ``det`` (det(J) w, (ne, 8)) and, one-point
    (``full`` False), the FB mean gradient ``G`` (ne, 8, 3) = sum_g dN/dX det / V0, or, fully integrated,
    ``dNdX`` (ne, 8, 8, 3). The mean gradient contracts the adjugates (det J^-1) directly, so no
    (ne, 8, 8, 3) array is formed for it."""
    det, adj = _det_adj3(_jacobians(X))
    out = {"det": det}
    if full:
        inv = adj / np.where(det != 0, det, np.nan)[..., None, None]
        out["dNdX"] = np.matmul(_DN[None], inv)  # dN/dxi_j dxi_j/dX_i
    else:
        V0 = det.sum(axis=1)
        G = _DN_A @ adj.reshape(X.shape[0], 24, 3)  # sum over (g, j) of dN_a/dxi_j adj_ji
        out["G"] = G / np.where(V0 != 0, V0, np.nan)[:, None, None]
    return out


def gauss_gradients(X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """For element coordinates X (ne, 8, 3): dN/dX (ne, 8 gauss, 8 nodes, 3) and det(J)*w (ne, 8)."""
    r = reference_operators(X, full=True)
    return r["dNdX"], r["det"]


def mean_gradient(X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """FB mean gradient G (ne, 8, 3) and exact volume V0 (ne,) of elements with coordinates X (ne, 8, 3)."""
    r = reference_operators(X)
    return r["G"], r["det"].sum(axis=1)


def hourglass_vectors(X: np.ndarray, G: np.ndarray) -> np.ndarray:
    """Normalised FB hourglass vectors gamma (ne, 4, 8)."""
    hx = np.matmul(HOURGLASS[None], X)  # (ne, 4, 3)
    gam = HOURGLASS[None] - np.matmul(hx, np.swapaxes(G, 1, 2))
    return gam / np.sqrt(8.0)


def check_orientation(X: np.ndarray) -> np.ndarray:
    """Indices of elements whose Jacobian is not positive at some Gauss point (inverted or mis-ordered)."""
    det = _det_adj3(_jacobians(X))[0]
    return np.nonzero((det <= 0).any(axis=1))[0]
