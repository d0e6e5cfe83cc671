"""Helpers of the shell tests: one-block shell models built from the core classes, quasi-static solutions
by dynamic relaxation (mass-proportional damping at about twice the lowest frequency), and small
quaternion tools."""
from __future__ import annotations

import numpy as np

from fesnow.elements import rebar as rb
from fesnow.elements.shell4 import ShellBlock, ShellSection
from fesnow.explicit import amplitudes as amp
from fesnow.explicit.solver import Solver
from fesnow.materials.registry import get_law
from fesnow.model import Hourglass, Model


def shell_model(X, conn, sets=None, *, law="linear_elastic", params=None, thickness=0.01, points=5,
                rule="gauss", offset=0.0, frame=None, layers=(), hourglass=0.1, ps_tol=None):
    lw = get_law(law)
    p = lw.resolve(params or {"density": 7850.0, "E": 2e11, "nu": 0.3})
    sec = ShellSection(thickness, points, rule, offset, 5.0 / 6.0, frame or rb.FrameRule("element"), tuple(layers))
    hg = Hourglass("stiffness", hourglass) if hourglass > 0 else Hourglass("none", 0.0)
    blk = ShellBlock("shell", "shell", np.asarray(conn), lw, p, lw.pack(p), sec, hg)
    if ps_tol is not None:
        blk.plane_stress_tol = ps_tol
    model = Model(np.asarray(X, float), [blk], dict(sets or {}))
    model.prepare()
    return model, blk


def drive(solver: Solver, *, fixed=(), rot_fixed=(), loads=(), pressures=(), alpha=0.0, amplitudes=None,
          bcs=()):
    """fixed / rot_fixed: [(nodes, dofs)]; loads: [(nodes, dof, value per node)]; pressures: [(faces, p)]."""
    b = [(n, d, "fixed", 0.0, 0) for n, ds in fixed for d in ds] + list(bcs)
    rot = [(n, d, "fixed", 0.0, 0) for n, ds in rot_fixed for d in ds]
    solver.set_drive(bcs=b, rotation_bcs=rot, loads=[(n, d, v, 0) for n, d, v in loads],
                     pressures=[(f, p, 0) for f, p in pressures], amplitudes=amplitudes or [amp.UNIT],
                     alpha=alpha)


def relax(solver: Solver, omega1: float, periods: float = 3.0, max_steps: int = 200_000) -> int:
    """Run for ``periods`` lowest periods (2 pi / omega1) with the damping already set; returns the steps."""
    t_end = solver.state.t + periods * 2.0 * np.pi / omega1
    n = 0
    while solver.state.t < t_end and n < max_steps:
        solver.step()
        n += 1
    return n


def qexp(w) -> np.ndarray:
    w = np.asarray(w, float)
    a = np.linalg.norm(w)
    if a == 0:
        return np.array([1.0, 0.0, 0.0, 0.0])
    return np.r_[np.cos(0.5 * a), np.sin(0.5 * a) * w / a]


def qmul(p, q) -> np.ndarray:
    w1, v1, w2, v2 = p[0], p[1:], q[0], q[1:]
    return np.r_[w1 * w2 - v1 @ v2, w1 * v2 + w2 * v1 + np.cross(v1, v2)]


def rotation_matrix(axis, angle) -> np.ndarray:
    a = np.asarray(axis, float) / np.linalg.norm(axis)
    K = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    return np.eye(3) + np.sin(angle) * K + (1 - np.cos(angle)) * K @ K
