"""A closed gas cavity (``[[cavity]]``, docs/case_format.md; Abaqus's pneumatic fluid cavity, LS-DYNA's
``*AIRBAG_SIMPLE_PRESSURE_VOLUME``): the pressure on its surfaces follows the volume they enclose.

Volume. With the surfaces' faces oriented into the cavity (the pressure convention: a positive
pressure pushes against the face normal) and the field F = (x - c)_perp / 2, the part of x - c normal
to the axis (point c, unit direction a), div F = 1, so by the divergence theorem

    V = - sum_faces int F . (x_xi x x_eta) dxi deta + V_closure,

each face integrated by 2 x 2 Gauss points (exact for bilinear faces: the integrand is at most
quadratic in each coordinate), through the nodal forces of a unit pressure on the faces, which the
cavity then scales by its pressure (:func:`enclosed_volume_flux`). F is parallel to any plane normal
to the axis, so an opening whose rims lie in such planes (a tire's inner liner, open at the two rim
seats) adds no flux through the discs that close it to the axis; what the discs enclose beyond the cavity is the solid under the rigid bands
that join the rims pairwise along the axis (the rim well between the two rim seats; on the tire also
the bead tops under the side walls' inner halves), V_closure = sum over bands of +-h / 3 (A_1 + A_2 +
sqrt(A_1 A_2)) (frusta: exact for prisms or similar rims), computed once at the reference state: the
rims must follow a rigid body (``body``), whose reference point and rotation carry the axis
(c = x_O + Q (c_0 - x_O0), a = Q a_0); so must a tie slave on a rim (the side walls' edges, tied to
the bead). A closed surface has no rims and needs no body (any axis gives the same volume).

Gas. Sealed at the gauge pressure p_s with volume V_s, an ideal gas compressed polytropically keeps
(p + p_atm) V^n = (p_s + p_atm) V_s^n: n = 1 isothermal (slow), 1.4 adiabatic for air (fast), so

    p(V) = (p_s + p_atm) (V_s / V)^n - p_atm.

The pressure acts as a follower load on the faces (``node_kernels.pressure_forces``), so its work is
external work W_ext as a prescribed pressure's; ``cavity_<name>_W_J`` records it, int p dV by the
trapezoid rule (the gas's energy change is minus it). A stage seals the cavity (``[[stage.cavity]]``)
at its start, unless it was sealed already (the gas is kept across stages that name it); a stage that
does not name it opens it (no pressure).
"""
from __future__ import annotations

import numpy as np
from numba import njit

from . import node_kernels as nk
from .protocol import ForceTerm
from .solver import SolverError

# state: sealed flag, gas content (p_s + p_atm) V_s^n, volume, gauge pressure, gas work, sealing volume
SEALED, CONTENT, VOL, PRES, WORK, V_SEAL = range(6)


@njit(cache=True)
def enclosed_volume_flux(faces, X, u, c, a, ff):
    """V - V_closure = sum_k sum_b F(x_b) . ff[k, b], with ff the nodal forces of a unit follower pressure,
    -int N_b (x_xi x x_eta) (``node_kernels.pressure_forces``, 2 x 2 Gauss): F = (x - c)_perp / 2 is affine,
    so F(x) = sum_b N_b F(x_b) on a bilinear face and this is minus the faces' flux of F (module
    docstring). A serial sum: the same at any thread count."""
    s = 0.0
    for k in range(faces.shape[0]):
        for b in range(4):
            n = faces[k, b]
            x0 = X[n, 0] + u[n, 0] - c[0]
            x1 = X[n, 1] + u[n, 1] - c[1]
            x2 = X[n, 2] + u[n, 2] - c[2]
            ax = x0 * a[0] + x1 * a[1] + x2 * a[2]
            s += 0.5 * ((x0 - ax * a[0]) * ff[k, b, 0] + (x1 - ax * a[1]) * ff[k, b, 1]
                        + (x2 - ax * a[2]) * ff[k, b, 2])
    return s


def _rims(faces: np.ndarray) -> list[np.ndarray]:
    """The open edges of a consistently oriented surface, grouped into rims: a list of (ne, 2) arrays of
    directed edges (a -> b as the faces list them)."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components
    e = np.stack([faces, np.roll(faces, -1, axis=1)], axis=-1).reshape(-1, 2)
    e = e[e[:, 0] != e[:, 1]]  # a degenerate (triangular) quad's collapsed edge
    key = {}
    for i, (p, q) in enumerate(map(tuple, e)):
        if (p, q) in key:
            raise ValueError(f"edge {p}-{q} is listed twice in the same direction: the faces' normals are not "
                             "consistently oriented")
        key[(p, q)] = i
    open_ = np.array([(q, p) not in key for p, q in map(tuple, e)], bool)
    b = e[open_]
    if not b.size:
        return []
    nodes, inv = np.unique(b, return_inverse=True)
    inv = inv.reshape(-1, 2)
    g = coo_matrix((np.ones(len(b)), (inv[:, 0], inv[:, 1])), shape=(nodes.size, nodes.size))
    n, lab = connected_components(g, directed=False)
    return [b[lab[inv[:, 0]] == j] for j in range(n)]


def closure_volume(faces: np.ndarray, X: np.ndarray, c: np.ndarray, a: np.ndarray) -> tuple[float, np.ndarray]:
    """(V_closure, the rims' nodes) of faces oriented into the cavity (module docstring). The rims,
    sorted along the axis, are closed pairwise (first with second, third with fourth, ...) by bands of
    revolution; ValueError for an opening that does not pair so, or a rim not in a plane normal to the
    axis."""
    rims = _rims(faces)
    if not rims:
        return 0.0, np.zeros(0, np.int64)
    A, y = [], []
    for r in rims:
        p = X[np.unique(r)] - c
        ya = p @ a
        size = np.linalg.norm(p - np.outer(ya, a), axis=1).max()
        if np.ptp(ya) > 1e-6 * max(size, 1e-300):
            raise ValueError(f"a rim of the opening (nodes {int(r[0, 0])}, ...) does not lie in a plane normal to "
                             f"the axis {a.tolist()} (axial spread {np.ptp(ya):.3g} m)")
        p0, p1 = X[r[:, 0]] - c, X[r[:, 1]] - c
        A.append(-0.5 * float((np.cross(p0, p1) @ a).sum()))  # signed area of the rim as the outward normal runs it
        y.append(float(ya.mean()))
    order = np.argsort(y)
    if len(rims) % 2 or any(A[i] * A[j] >= 0.0 for i, j in zip(order[::2], order[1::2])):
        raise ValueError(f"the surfaces are open along {len(rims)} rims at axial positions "
                         f"{[round(y[i], 6) for i in order]} m that do not pair into bands (a cavity is closed, or "
                         "open at rims that bound rigid bands of revolution: a tire at its rim seats)")
    V = 0.0
    for lo, hi in zip(order[::2], order[1::2]):  # a band from rim lo to rim hi: a frustum, its sign by rim hi
        a0, a1 = abs(A[lo]), abs(A[hi])
        V += float(np.sign(A[hi])) * (y[hi] - y[lo]) / 3.0 * (a0 + a1 + np.sqrt(a0 * a1))
    return V, np.unique(np.concatenate(rims))


class Cavity(ForceTerm):
    """One ``[[cavity]]``: its faces (into the cavity), the rigid body that carries its axis (or None
    for a closed surface), the gas law's exponent n and p_atm (module docstring)."""

    kind = "cavity"

    def __init__(self, name: str, faces: np.ndarray, X: np.ndarray, *, body=None, axis=(0.0, 1.0, 0.0),
                 point=None, exponent: float = 1.0, p_atm: float = 101325.0):
        self.name = name
        self.faces = np.ascontiguousarray(faces, np.int64)
        self.body = body
        self.a0 = np.asarray(axis, float) / np.linalg.norm(axis)
        self.c0 = np.asarray(point if point is not None else (body.ref0 if body is not None else np.zeros(3)),
                             float)
        self.n = float(exponent)
        self.p_atm = float(p_atm)
        self.V_closure, self.rim_nodes = closure_volume(self.faces, X, self.c0, self.a0)
        if self.rim_nodes.size and body is None:
            raise ValueError("the surfaces are open: name the rigid body that closes the opening (body = ...)")
        self.acc = np.zeros(6)
        self._one = np.ones(len(self.faces))
        self._ff = np.zeros((len(self.faces), 4, 3))
        self._r0 = self.c0 - (body.ref0 if body is not None else 0.0)
        self._c = self.c0.copy()
        self._a = self.a0.copy()

    def volume(self, X: np.ndarray, u: np.ndarray) -> float:
        """The enclosed volume at the configuration X + u (the body's current axis); leaves the unit
        pressure's nodal forces in ``_ff``."""
        if self.body is not None:  # c = x_O + Q (c_0 - x_O0), a = Q a_0
            Q = self.body.Q
            np.dot(Q, self._r0, out=self._c)
            self._c += self.body.x
            np.dot(Q, self.a0, out=self._a)
        nk.pressure_forces(self.faces, X, u, self._one, self._ff)
        return enclosed_volume_flux(self.faces, X, u, self._c, self._a, self._ff) + self.V_closure

    def set_stage(self, solver, seal_pa: float | None) -> None:
        """Seal at gauge ``seal_pa`` and the present volume unless sealed already; None: open it."""
        acc = self.acc
        if seal_pa is None:
            acc[SEALED] = acc[PRES] = 0.0
            return
        if acc[SEALED]:
            return
        V = self.volume(solver.model.X, solver.state.u)
        if V <= 0.0:
            raise ValueError(f"cavity {self.name!r}: its enclosed volume is {V:.4g} m^3: the faces' normals point "
                             "out of the cavity (set normals = 'out_of_cavity', or 'into_cavity' if it says so)")
        acc[SEALED], acc[VOL], acc[V_SEAL], acc[PRES] = 1.0, V, V, seal_pa
        acc[CONTENT] = (seal_pa + self.p_atm) * V ** self.n

    # --- force term -------------------------------------------------------------------------------
    def add_forces(self, solver, dt: float) -> None:
        acc = self.acc
        if not acc[SEALED]:
            return
        V = self.volume(solver.model.X, solver.state.u)
        if not V > 0.0:
            raise SolverError(f"cavity {self.name!r}: its volume is {V:.4g} m^3 at t = {solver.state.t:.6g} s "
                              f"(sealed at {acc[V_SEAL]:.4g} m^3): the surfaces folded through each other")
        p = acc[CONTENT] / V ** self.n - self.p_atm
        acc[WORK] += 0.5 * (acc[PRES] + p) * (V - acc[VOL])
        acc[VOL], acc[PRES] = V, p
        self._ff *= p  # the unit pressure's forces of volume()
        nk.scatter_faces(self.faces, self._ff, solver.state.fext)

    # --- outputs ----------------------------------------------------------------------------------
    def history(self) -> dict[str, float]:
        a, n = self.acc, self.name
        return {f"cavity_{n}_p_pa": a[PRES], f"cavity_{n}_V_m3": a[VOL], f"cavity_{n}_W_J": a[WORK]}

    def health(self) -> dict:
        a = self.acc
        return {"sealed": bool(a[SEALED]), "p_pa": float(a[PRES]), "V_m3": float(a[VOL]),
                "V_sealed_m3": float(a[V_SEAL]), "V_closure_m3": self.V_closure}

    def state_arrays(self) -> dict[str, np.ndarray]:
        return {"acc": self.acc}
