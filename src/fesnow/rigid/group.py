"""A group of B free rigid bodies (the tire's studs) updated in one numba kernel per step.

Each body k has its own reference node O_k, its own mass M0_k (first moment S0_k = M0_k c0_k and
inertia J0_k about O_k, body frame), its rigid facets (a closed surface: contact master or slave)
and the nodes it is coupled to (the tread nodes it is embedded in). All six dofs of every body are
free: a stud is driven only by the material it is embedded in. The time integration is that of
:class:`fesnow.rigid.body.RigidBody` (read its docstring), body by body, in one kernel:

* resultant F, moment M about x_O of f_ext + m g - f_int over the body's slave nodes, plus M0 g;
* M = M0 + sum m_i, S = Q S0 + sum m_i r_i, J = Q J0 Q^T + sum m_i (|r_i|^2 I - r_i r_i^T);
* Newton-Euler about O, [M I, -[S]x; [S]x, J] [a; alpha] = [F - w x (w x S); M - w x (J w)], the
  velocity terms at t^n (one fixed-point pass), a 6 x 6 Gauss elimination with partial pivoting
  in place (no allocation);
* V, w += dt_avg (a, alpha); x_O += dt V; Q <- exp([w dt]x) Q (Rodrigues);
* each slave node gets the secant velocity to its exact rigid position at t^(n+1).

**Extension.** The facet nodes of every body (not its coupled nodes) sit at
x_O + Q (r_i0 + e(t) a_k), a_k the body's axis in its own frame: radial, away from a given line (the
wheel axis), evaluated at the reference configuration and rotated with the body. e(t) = distance x
amplitude(stage time) in a stage that names the group in ``[[stage.extend]]``; a later stage that
does not name it holds the last value (kept in the group's state array, so checkpoints and
``restart_from`` carry it). The facet nodes carry no mass, so the offset changes no mass property;
the forces on them go to the body as before, and the drive's work, -sum f . de a (the pins pushing
into what they touch), is booked in the history (``RG_<g>_W_extend``). The solver's energy balance
closes with it already in W_ext (the contact pairs remove their work with the facet nodes' full
velocity, extension included).

**Shared coupled nodes.** On a coarse mesh neighbouring studs can hold the same tread nodes (the
coarse tire: 240 of its 720 anchor nodes belong to two studs, an element edge each). A node can
follow one motion only, so such a node follows the mean of the rigid positions the k bodies give it
(weights 1/k, a tie to the bodies' material points): its force and its lumped mass go 1/k to each
body (the transpose of the velocity map, so the coupling does no work and conserves momentum up to
the mass lumping, as for :class:`fesnow.contact.tie.Tie`). Bodies that share three or more
non-collinear nodes would be rigidly joined; that is refused.

**Mounting.** With ``mounting`` (a :class:`fesnow.contact.mounting.MountingSpec`, the default of a case's
``[[rigid_group]]``) the coupled nodes are not slaves: each body hangs on a distributing coupling of
them through a spring-dashpot (:mod:`fesnow.contact.mounting`), its slave entries are its facet nodes
only and its mass is its own; the connector's force and moment enter the resultant through ``fb``.
Without it (``mounting = { kind = "rigid" }``) the coupled nodes are tied as described here. The
energy booking of the compliant bodies assumes no kinetic-damping restart (a restart zeroes the
bodies' velocities without booking their kinetic energy in E_damp).

**Stable time step.** The kinematic coupling adds no stiffness: a body carries the lumped masses of
the nodes it holds, and the element stiffness that reaches it through node i is at most
m_i (2/dt_e)^2, so its frequency in any translation or any rotation,
omega^2 = sum k_i w_i^2 / (M0 + sum m_i w_i^2) (w_i = 1, or |n x r_i| for a rotation about n), is at
most (2/dt_e)^2: a body never needs a smaller step than the elements it holds. ``stable_dt`` is
therefore infinite (contact stiffness on the facets is not fed in, as for rigid-body facets;
docs/contact.md).

Cost: one kernel call per step, no Python loop over bodies and no allocation: about 90-100 us per step
for the 120 studs of the coarse tire on the loaded 2-core development machine (13 us fixed plus
0.65 us per body), against 53 ms for 120 RigidBody.apply calls (tests/test_rigid_group.py).
"""
from __future__ import annotations

import numpy as np

from fesnow.explicit.protocol import Constraint

from .group_kernels import E_EXT, E_WEXT, G_FAX, G_HG, G_KE, G_P, G_Q, G_V, G_W, G_X, NEXT, NS, group_step


# --- mass properties of a closed facet surface ------------------------------------------------------
def closed_surface_properties(x: np.ndarray, quads: np.ndarray, origin) -> tuple[float, np.ndarray, np.ndarray]:
    """Volume V, first moment int (x - o) dV and second moment int (x - o)(x - o)^T dV of the region a
    closed, outward-oriented quad surface encloses (divergence theorem: tetrahedra from o to the two
    triangles of each quad; exact for planar quads)."""
    q = np.asarray(quads, np.int64)
    p = np.asarray(x, float)[q] - np.asarray(origin, float)
    tris = np.concatenate([p[:, [0, 1, 2]], p[:, [0, 2, 3]]])  # (2 nf, 3, 3)
    a, b, c = tris[:, 0], tris[:, 1], tris[:, 2]
    v = np.einsum("ij,ij->i", a, np.cross(b, c)) / 6.0
    s = a + b + c
    V = float(v.sum())
    first = (v[:, None] * s).sum(axis=0) / 4.0
    outer = (np.einsum("ti,tj->tij", a, a) + np.einsum("ti,tj->tij", b, b) + np.einsum("ti,tj->tij", c, c)
             + np.einsum("ti,tj->tij", s, s))
    second = (v[:, None, None] * outer).sum(axis=0) / 20.0
    return V, first, second


def inertia_from_second_moment(C: np.ndarray) -> np.ndarray:
    return np.trace(C) * np.eye(3) - C


# --- the group ------------------------------------------------------------------------------------
class RigidGroup(Constraint):
    """B free rigid bodies with their reference nodes, facets and coupled nodes; a solver constraint
    (``apply(solver, dt)``), like :class:`fesnow.rigid.body.RigidBody`. See the module docstring.

    refs (B, 3): reference nodes; facets: list of (nf_k, 4) node ids; anchors: list of node-id arrays
    coupled to each body; M0 (B,), first (B, 3) = M0 c0 and J0 (B, 3, 3) about the reference node;
    axes (B, 3) unit extension axes (or None: no extension)."""

    kind = "rigid_group"

    def __init__(self, name: str, X: np.ndarray, refs, facets, anchors, M0, first=None, J0=None, axes=None,
                 labels=None, mounting=None):
        self.name = name
        self._X = X
        self.ref0 = np.ascontiguousarray(np.asarray(refs, float).reshape(-1, 3))
        B = self.ref0.shape[0]
        self.B = B
        self.labels = list(labels) if labels is not None else [str(k) for k in range(B)]
        self.M0 = np.ascontiguousarray(np.asarray(M0, float).reshape(B))
        self.S0 = np.zeros((B, 3)) if first is None else np.ascontiguousarray(np.asarray(first, float).reshape(B, 3))
        self.J0 = np.zeros((B, 3, 3)) if J0 is None else np.ascontiguousarray(np.asarray(J0, float).reshape(B, 3, 3))
        self.axes = None if axes is None else np.asarray(axes, float).reshape(B, 3)
        self.body_facets = [np.asarray(f, np.int64).reshape(-1, 4) for f in facets]
        self.facets = np.concatenate(self.body_facets) if self.body_facets else np.zeros((0, 4), np.int64)
        self.facet_body = np.repeat(np.arange(B), [len(f) for f in self.body_facets])
        self.shapes: list = []
        anchors = [np.unique(np.asarray(a, np.int64)) for a in anchors]
        fnodes = [np.unique(f) for f in self.body_facets]
        self.mounting = None
        if mounting is not None:  # compliant: the anchors are the host nodes of a connector, not slaves
            self.mounting = mounting.connect(self, X, anchors, self._mount_axes())
            anchors = [np.zeros(0, np.int64) for _ in anchors]
        # slave entries per body (sorted node ids, as RigidBody), with the extension axis of facet nodes
        ent_n, ent_ax, ptr = [], [], [0]
        for k in range(B):
            fn = fnodes[k]
            an = np.setdiff1d(anchors[k], fn)
            nn = np.concatenate([fn, an])
            isf = np.concatenate([np.ones(fn.size, bool), np.zeros(an.size, bool)])
            o = np.argsort(nn, kind="stable")
            nn, isf = nn[o], isf[o]
            a = np.zeros((nn.size, 3))
            if self.axes is not None:
                a[isf] = self.axes[k]
            ent_n.append(nn)
            ent_ax.append(a)
            ptr.append(ptr[-1] + nn.size)
        self.ptr = np.asarray(ptr, np.int64)
        self.ent_nodes = np.concatenate(ent_n) if ent_n else np.zeros(0, np.int64)
        self.ent_ax = np.ascontiguousarray(np.concatenate(ent_ax) if ent_ax else np.zeros((0, 3)))
        self.ent_body = np.repeat(np.arange(B), np.diff(self.ptr))
        self.ent_r0 = np.ascontiguousarray(X[self.ent_nodes] - self.ref0[self.ent_body])
        self.nodes, self.ent_slot, cnt = np.unique(self.ent_nodes, return_inverse=True, return_counts=True)
        self.ent_slot = self.ent_slot.astype(np.int64).reshape(-1)
        self.ent_w = 1.0 / cnt[self.ent_slot]
        self.shared_nodes = int((cnt > 1).sum())
        self._check_shared(cnt)
        self.state = np.zeros((B, NS))
        self.state[:, G_X:G_X + 3] = self.ref0
        self.state[:, G_Q:G_Q + 9] = np.eye(3).reshape(-1)
        self.ext = np.zeros(NEXT)
        self.ext_dist = 0.0
        self.ext_amp = -1  # -1: hold the last extension
        self.uidx = np.zeros((0, 3), np.int64)
        self._tgt = np.zeros((self.nodes.size, 3))
        self._scr = np.zeros(160)
        self.fb = self.mounting.fb if self.mounting is not None else np.zeros((B, 6))

    def _mount_axes(self) -> np.ndarray:
        """Each body's axis for the mounting's axial/lateral split: the extension axis, else the
        principal axis of least inertia (a stud's long axis)."""
        if self.axes is not None:
            return self.axes
        out = np.zeros((self.B, 3))
        for k in range(self.B):
            ev, vec = np.linalg.eigh(self.J0[k])
            if not ev[0] > 0:
                raise ValueError(f"body {self.labels[k]!r}: no inertia for the mounting's axis (give radial_axis)")
            out[k] = vec[:, 0]
        return out

    def _check_shared(self, cnt) -> None:
        if not (cnt > 1).any():
            return
        shared = np.nonzero(cnt[self.ent_slot] > 1)[0]
        by_pair: dict = {}
        for k in np.unique(self.ent_nodes[shared]):
            bodies = self.ent_body[self.ent_nodes == k]
            for i in range(len(bodies)):
                for j in range(i + 1, len(bodies)):
                    by_pair.setdefault((int(bodies[i]), int(bodies[j])), []).append(int(k))
        for (i, j), ns in by_pair.items():
            if len(ns) >= 3:
                P = self._X[ns]
                sv = np.linalg.svd(P - P[0], compute_uv=False)
                if sv[1] > 1e-9 * max(1.0, float(sv[0])):
                    raise ValueError(f"rigid_group {self.name!r}: bodies {self.labels[i]!r} and {self.labels[j]!r} "
                                     f"share {len(ns)} non-collinear coupled nodes, which joins them rigidly; "
                                     "refine the mesh or make them one body")

    # --- views ----------------------------------------------------------------------------------
    @property
    def x(self):
        return self.state[:, G_X:G_X + 3]

    @property
    def Q(self):
        return self.state[:, G_Q:G_Q + 9].reshape(self.B, 3, 3)

    @property
    def V(self):
        return self.state[:, G_V:G_V + 3]

    @property
    def W(self):
        return self.state[:, G_W:G_W + 3]

    @property
    def extension(self) -> float:
        return float(self.ext[E_EXT])

    def mass_properties(self, solver):
        """(M (B,), S (B, 3), J (B, 3, 3)) about the current reference points, slave masses included."""
        X, u, m = solver.model.X, solver.state.u, solver.mass
        r = X[self.ent_nodes] + u[self.ent_nodes] - self.x[self.ent_body]
        mw = m[self.ent_nodes] * self.ent_w
        B = self.B
        Q = self.Q
        M = self.M0 + np.bincount(self.ent_body, mw, B)
        S = np.einsum("bij,bj->bi", Q, self.S0)
        J = np.einsum("bij,bjk,blk->bil", Q, self.J0, Q)
        for i in range(3):
            S[:, i] += np.bincount(self.ent_body, mw * r[:, i], B)
            for k in range(3):
                J[:, i, k] += np.bincount(self.ent_body, mw * ((r * r).sum(1) * (i == k) - r[:, i] * r[:, k]), B)
        return M, S, J

    def set_initial_velocity(self, V=None, W=None) -> None:
        if V is not None:
            self.state[:, G_V:G_V + 3] = V
        if W is not None:
            self.state[:, G_W:G_W + 3] = W

    # --- stage drive ----------------------------------------------------------------------------
    def set_drive(self, solver, entries=()) -> None:
        """entries: ("extend", distance_m, amplitude index) for this stage, or none (hold the last
        extension). Reserves every slave dof and checks that every body has mass and inertia."""
        self.ext_amp = -1
        self.ext_dist = 0.0
        for e in entries:
            if e[0] == "extend":
                if self.axes is None:
                    raise ValueError(f"rigid_group {self.name!r}: extension without an axis (give radial_axis)")
                self.ext_dist = float(e[1])
                self.ext_amp = int(e[2])
            else:
                raise ValueError(f"rigid_group {self.name!r}: all dofs are free; {e[0]!r} is not a group drive")
        M, S, J = self.mass_properties(solver)
        ev = np.linalg.eigvalsh(J)[:, 0]
        bad = np.nonzero((M <= 0) | ~(ev > 0))[0]
        if bad.size:
            k = int(bad[0])
            raise ValueError(f"rigid_group {self.name!r}: body {self.labels[k]!r} has no mass or a singular "
                             f"inertia (M = {M[k]:.3g} kg, smallest principal inertia {ev[k]:.3g} kg m^2); give "
                             "density_kg_m3 or mass_kg, or couple it to nodes")
        self.uidx = solver.drive.reserve_translations(self.nodes, f"rigid_group {self.name!r}") \
            if self.nodes.size else np.zeros((0, 3), np.int64)
        if self.mounting is not None:  # its connectors are a force term (before the ties: host forces)
            self.mounting.setup(solver)
            solver.attach(force_terms=[self.mounting], first=True)

    # --- the step -------------------------------------------------------------------------------
    def apply(self, solver, dt: float) -> None:
        s = solver.state
        a = self.ext_amp
        e_now = self.ext[E_EXT]
        if a >= 0:
            e_next = self.ext_dist * (solver.drive.amp_now[a] + dt * solver.drive.amp_rate[a])
        else:
            e_next = e_now
        kd = bool(s.kd_restart and solver.drive.kinetic_damping)
        fax = group_step(self.ptr, self.ent_nodes, self.ent_r0, self.ent_ax, self.ent_w, self.ent_slot, self.nodes,
                         self.uidx, self.M0, self.S0, self.J0, solver.model.X, s.u, s.fext, s.fint, solver.mass,
                         solver.drive.g_now, s.dt_prev, dt, e_next, kd, self.state, self._tgt, self._scr, solver.drive.u.vel,
                         self.fb)
        if dt > 0:
            self.ext[E_WEXT] -= fax * (e_next - e_now)
            self.ext[E_EXT] = e_next

    def stable_dt(self, solver) -> float:
        """Rigid anchoring: no limit (module docstring); compliant mounting: its connectors' step,
        2 / omega (sqrt(1 + zeta^2) - zeta) of the stiffest mode (fesnow.contact.mounting)."""
        return self.mounting.dt_stable if self.mounting is not None else np.inf

    def attached_step(self, solver) -> np.ndarray:
        """Per body 2 sqrt(M/k), k = sum m_a (2/dt_e)^2 of the elements joining it to deformable
        material (the RigidBody estimate, for ``fesnow check``): never below the elements' step."""
        on = np.full(solver.model.nn, -1, np.int64)
        on[self.ent_nodes] = self.ent_body
        k = np.zeros(self.B)
        for b, bs in zip(solver.model.blocks, solver.state.blocks):
            if not hasattr(b, "nodal_mass_w") or b.nodal_mass_w is None:
                continue
            ob = on[b.conn]
            part = (ob >= 0).any(axis=1) & ~(ob >= 0).all(axis=1)
            if not part.any():
                continue
            dte = bs["dte"][part]
            ok = np.isfinite(dte) & (dte > 0)
            mw = b.props[0] * b.mass_scale[part][:, None] * b.nodal_mass_w[part]
            kk = mw * (2.0 / np.where(ok, dte, np.inf))[:, None] ** 2
            sel = ob[part] >= 0
            np.add.at(k, ob[part][sel], kk[sel])
        M, _, _ = self.mass_properties(solver)
        with np.errstate(divide="ignore"):
            return np.where(k > 0, 2.0 * np.sqrt(M / np.where(k > 0, k, 1.0)), np.inf)

    # --- outputs --------------------------------------------------------------------------------
    def history(self) -> dict[str, float]:
        st, n = self.state, self.name
        row = {f"RG_{n}_extension_m": float(self.ext[E_EXT]), f"RG_{n}_W_extend": float(self.ext[E_WEXT]),
               f"RG_{n}_F_axial": float(st[:, G_FAX].sum()), f"RG_{n}_KE": float(st[:, G_KE].sum())}
        P = st[:, G_P:G_P + 3].sum(axis=0)
        H = st[:, G_HG:G_HG + 3].sum(axis=0)
        for i, a in enumerate("xyz"):
            row[f"RG_{n}_P_{a}"] = float(P[i])
        for i, a in enumerate("xyz"):
            row[f"RG_{n}_H_{a}"] = float(H[i])
        row[f"RG_{n}_U_max"] = float(np.sqrt(((self.x - self.ref0) ** 2).sum(axis=1)).max()) if self.B else 0.0
        if self.mounting is not None:
            row[f"RG_{n}_E_mount"] = self.mounting.spring_energy()
            row[f"RG_{n}_D_mount"] = self.mounting.dissipation()
        return row

    def health(self) -> dict:
        d = np.sqrt(((self.x - self.ref0) ** 2).sum(axis=1))
        return {"bodies": self.B, "extension_m": float(self.ext[E_EXT]), "mass_kg": float(self.M0.sum()),
                "max_displacement_m": float(d.max()) if self.B else 0.0,
                "shared_coupled_nodes": self.shared_nodes,
                "mounting": "rigid" if self.mounting is None else "compliant"}

    def state_arrays(self) -> dict[str, np.ndarray]:
        out = {"state": self.state, "ext": self.ext}
        if self.mounting is not None:  # host frames, last host forces, spring energy, dissipation
            out.update({"mount_state": self.mounting.state, "mount_acc": self.mounting.acc})
        return out


# --- geometry of the case readers (fesnow.build.rigid_groups) -----------------------------------
def axes_from_line(refs: np.ndarray, point, direction) -> np.ndarray:
    """Unit radial directions from the line (point, direction) to the points ``refs``."""
    d = np.asarray(direction, float)
    d = d / np.linalg.norm(d)
    r = np.asarray(refs, float) - np.asarray(point, float)
    r = r - np.outer(r @ d, d)
    n = np.linalg.norm(r, axis=1)
    if (n < 1e-12).any():
        k = int(np.argmin(n))
        raise ValueError(f"body {k} lies on the radial_axis line: no radial direction")
    return r / n[:, None]
