"""The drive of a stage, one object: prescribed translations and shell rotations (boundary conditions and
the dofs that constraints reserve), point loads, follower pressures, gravity, amplitudes and damping.

``Solver.set_drive`` builds a new one at each stage start (``run.drive.stage_drive`` translates the stage
table); the constraints then reserve their dofs in it (``Interactions.stage_setup``), so every prescribed
dof has one owner and a node can follow one constraint only. Amplitude i is evaluated per step as
A_i(t^n) (loads, pressures, gravity), A_i(t^(n+1/2)) (velocity BCs) and (A_i(t^(n+1)) - A_i(t^n))/dt
(displacement BCs, so that the prescribed displacement is met at t^(n+1)).
"""
from __future__ import annotations

import numpy as np

from fesnow.explicit import node_kernels as nk


class Prescribed:
    """Prescribed dofs of ``n`` rows x 3: ``map[row, dof]`` is the dof's slot (-1: free); slot k has the
    velocity ``vel[k]`` at t^(n+1/2), from its BC (``scale``, ``amp``, ``is_disp``) or written by the
    constraint that reserved it. ``labels`` are the rows' node ids (for messages; rows are node ids if None)."""

    def __init__(self, n: int, bcs=(), rows_of=None, labels=None):
        self.labels = labels
        self.map = np.full((n, 3), -1, np.int32)
        scale, amp, disp = [], [], []
        for nodes, dof, kind, value, a in bcs:
            rows = rows_of(nodes) if rows_of is not None else np.asarray(nodes, np.int64)
            for r in rows:
                k = int(self.map[r, dof])
                if k < 0:  # a later BC on the same dof replaces the earlier one
                    k = len(scale)
                    self.map[r, dof] = k
                    scale.append(0.0)
                    amp.append(0)
                    disp.append(False)
                if kind == "fixed":
                    scale[k], amp[k], disp[k] = 0.0, 0, False
                else:
                    scale[k], amp[k], disp[k] = float(value), int(a), kind == "displacement"
        self.scale = np.array(scale, dtype=np.float64)
        self.amp = np.array(amp, dtype=np.int64)
        self.is_disp = np.array(disp, dtype=bool)
        self.vel = np.zeros(len(scale))

    def reserve(self, rows, conflict: str) -> np.ndarray:
        """Make every dof of ``rows`` a slot whose velocity the caller writes each step; the (k, 3) slots.
        ``conflict`` (with ``{node}``) is the message of the ValueError for a dof already prescribed."""
        rows = np.asarray(rows, np.int64)
        taken = self.map[rows] >= 0
        if taken.any():
            r = int(rows[np.nonzero(taken.any(axis=1))[0][0]])
            raise ValueError(conflict.format(node=int(self.labels[r]) if self.labels is not None else r))
        n0, add = self.scale.size, 3 * rows.size
        idx = (n0 + np.arange(add)).reshape(-1, 3).astype(np.int32)
        self.map[rows] = idx
        self.scale = np.concatenate([self.scale, np.zeros(add)])
        self.amp = np.concatenate([self.amp, np.zeros(add, np.int64)])
        self.is_disp = np.concatenate([self.is_disp, np.zeros(add, bool)])
        self.vel = np.concatenate([self.vel, np.zeros(add)])
        return idx.astype(np.int64)

    def fill(self, amp_rate: np.ndarray, amp_mid: np.ndarray) -> None:
        """The BC slots' velocities at t^(n+1/2) (reserved slots get 0 here; their owners write them)."""
        if self.scale.size:
            nk.fill_bc_velocity(self.scale, self.amp, self.is_disp, amp_rate, amp_mid, self.vel)


class Drive:
    """Everything a stage prescribes; see the module docstring. ``bcs`` / ``rotation_bcs``: (nodes, dof,
    kind 'fixed'|'velocity'|'displacement', value, amp index); ``loads``: (nodes, dof, value, amp);
    ``pressures``: (faces, value, amp); amplitude 0 is conventionally the unit amplitude."""

    def __init__(self, model, *, bcs=(), rotation_bcs=(), loads=(), pressures=(), amplitudes=(), gravity=None,
                 gravity_amp: int = -1, alpha: float = 0.0, kinetic_damping: bool = False):
        rot = model.rotations  # the shells' rotational nodes (elements.shell4.RotationalNodes) or None
        self.u = Prescribed(model.nn, bcs)
        if rot is None and any(np.size(b[0]) for b in rotation_bcs):
            raise ValueError("rotational boundary condition in a model without shell elements (only shell "
                             "nodes have rotations)")
        self.rot = Prescribed(rot.nr if rot is not None else 0, rotation_bcs,
                              rows_of=rot.index_of if rot is not None else None,
                              labels=rot.nodes if rot is not None else None)
        self.amplitudes = list(amplitudes)
        namp = max(1, len(self.amplitudes))
        self.amp_now, self.amp_rate, self.amp_mid = np.zeros(namp), np.zeros(namp), np.zeros(namp)
        cat = (lambda xs, dt: np.concatenate(xs).astype(dt) if xs else np.zeros(0, dt))
        loads = [(np.asarray(n, np.int64), d, float(v), int(a)) for n, d, v, a in loads]
        self.load_nodes = cat([n for n, *_ in loads], np.int64)
        self.load_dofs = cat([np.full(n.size, d) for n, d, _, _ in loads], np.int64)
        self.load_scale = cat([np.full(n.size, v) for n, _, v, _ in loads], np.float64)
        self.load_amp = cat([np.full(n.size, a) for n, _, _, a in loads], np.int64)
        pres = [(np.asarray(f, np.int64).reshape(-1, 4), float(v), int(a)) for f, v, a in pressures]
        self.pressure_faces = np.concatenate([f for f, _, _ in pres]) if pres else np.zeros((0, 4), np.int64)
        self.pressure_scale = cat([np.full(len(f), v) for f, v, _ in pres], np.float64)
        self.pressure_amp = cat([np.full(len(f), a) for f, _, a in pres], np.int64)
        self.pressure_now = np.zeros(len(self.pressure_faces))
        self.pressure_ff = np.zeros((len(self.pressure_faces), 4, 3))
        self.gravity = np.zeros(3) if gravity is None else np.asarray(gravity, float)
        self.gravity_amp = gravity_amp
        self.g_now = np.zeros(3)
        self.alpha = float(alpha)  # mass-proportional damping (1/s)
        self.kinetic_damping = bool(kinetic_damping)

    @property
    def end_time(self) -> float:
        """The last time (from the stage start) at which an amplitude still changes."""
        return max([a.end_time for a in self.amplitudes] + [0.0])

    def reserve_translations(self, nodes, who: str) -> np.ndarray:
        """Every translation of ``nodes`` follows the constraint ``who`` (a rigid body, a group, a tie)."""
        return self.u.reserve(nodes, f"{who}: node {{node}} is already constrained (a boundary condition, another "
                                     "rigid body or a tie); a node can follow one constraint only")

    def reserve_rotations(self, rows, who: str) -> np.ndarray:
        """Every rotation of the shells' rotational nodes ``rows`` follows the tie ``who``."""
        return self.rot.reserve(rows, f"{who}: shell node {{node}} has a rotational boundary condition or another "
                                      "rotational tie, but its rotation follows the tie's master (drop the "
                                      "condition, or set rotations = false)")

    def evaluate_amplitudes(self, t_stage: float, dt: float) -> None:
        for i, A in enumerate(self.amplitudes):
            a0 = A(t_stage)
            self.amp_now[i] = a0
            self.amp_rate[i] = (A(t_stage + dt) - a0) / dt if dt > 0 else 0.0
            self.amp_mid[i] = A(t_stage + 0.5 * dt)

    def external_forces(self, X: np.ndarray, u: np.ndarray, fext: np.ndarray) -> None:
        """f_ext at t^n: point loads, follower pressures (on the current faces), gravity's g(t^n)."""
        nk.fill_zero(fext)
        if self.load_nodes.size:
            nk.add_point_loads(self.load_nodes, self.load_dofs, self.load_scale, self.load_amp, self.amp_now, fext)
        if self.pressure_faces.shape[0]:
            np.multiply(self.pressure_scale, self.amp_now[self.pressure_amp], out=self.pressure_now)
            nk.pressure_forces(self.pressure_faces, X, u, self.pressure_now, self.pressure_ff)
            nk.scatter_faces(self.pressure_faces, self.pressure_ff, fext)
        ga = 1.0 if self.gravity_amp < 0 else self.amp_now[self.gravity_amp]
        np.multiply(self.gravity, ga, out=self.g_now)

    def fill_velocities(self) -> None:
        """The prescribed velocities at t^(n+1/2) of the BC slots, translations and rotations."""
        self.u.fill(self.amp_rate, self.amp_mid)
        self.rot.fill(self.amp_rate, self.amp_mid)
