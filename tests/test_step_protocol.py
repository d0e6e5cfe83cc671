"""The step protocol (fesnow.explicit.protocol, docs/architecture.md "The step"), the stage drive
(fesnow.explicit.drive) and the stage hooks (fesnow.run.hooks): the order of the calls, what a
constraint's reserved dofs do, the checks that name what an object lacks, and erosion's notice."""
from __future__ import annotations

import ast
from pathlib import Path

import numpy as np
import pytest

from conftest import box_model
from fesnow.explicit import amplitudes as amp
from fesnow.explicit.erosion import Erosion
from fesnow.explicit.protocol import Constraint, ForceTerm, Monitor
from fesnow.explicit.solver import Solver
from fesnow.protocols import implements
from fesnow.run.hooks import StageHook, check_hook
from fesnow.wheel.program import WheelProgram
from shell_support import shell_model


class _Log(ForceTerm, Constraint, Monitor):
    """Records (call, step) for every protocol call; as a constraint it drives ``node`` at ``speed`` in x."""

    def __init__(self, log, node=None, speed=0.0):
        self.log, self.node, self.speed, self.idx = log, node, speed, None

    def add_forces(self, solver, dt):
        self.log.append(("add_forces", solver.state.step))

    def apply(self, solver, dt):
        self.log.append(("apply", solver.state.step))
        if self.idx is not None:
            solver.drive.u.vel[self.idx[0]] = (self.speed, 0.0, 0.0)

    def after_step(self, solver):
        self.log.append(("after_step", solver.state.step))


def _solver():
    model, sets = box_model(divisions=(1, 1, 1))
    s = Solver(model)
    s.set_drive(amplitudes=[amp.UNIT])
    return s, sets


def test_calls_in_the_documented_order():
    """Per step: the force terms at t^n, then the constraints, then (after the commit) the monitors."""
    s, _ = _solver()
    log = []
    t = _Log(log)
    s.attach(force_terms=[t], constraints=[t], monitors=[t])
    s.step()
    s.step()
    assert log == [("add_forces", 0), ("apply", 0), ("after_step", 1),
                   ("add_forces", 1), ("apply", 1), ("after_step", 2)]


def test_a_constraint_moves_the_dofs_it_reserved():
    """A node whose translations a constraint reserved moves with the velocity the constraint writes
    (u = v dt after one step from rest); the same constraint without the reservation moves nothing."""
    for reserve in (True, False):
        s, _ = _solver()
        c = _Log([], node=0, speed=2.0)
        if reserve:
            c.idx = s.drive.reserve_translations([0], "test constraint")
        s.attach(constraints=[c])
        dt = s.step()
        ux = s.state.u[0, 0]
        if reserve:
            assert ux == pytest.approx(2.0 * dt, rel=1e-12)
        else:
            assert ux == 0.0


def test_a_dof_has_one_owner():
    """A fixed node cannot be reserved by a constraint; the message names who asked and the node."""
    s, sets = _solver()
    node = int(sets["zmin"][0])
    s.set_drive(bcs=[(sets["zmin"], 2, "fixed", 0.0, 0)], amplitudes=[amp.UNIT])
    with pytest.raises(ValueError, match=rf"rigid body 'lid': node {node} is already constrained"):
        s.drive.reserve_translations([node], "rigid body 'lid'")
    other = int(np.setdiff1d(np.arange(s.model.nn), sets["zmin"])[0])
    assert s.drive.reserve_translations([other], "rigid body 'lid'").shape == (1, 3)


def test_rotational_bcs_and_ties_share_the_drive():
    """Shell rotations: a rotational BC and a tie's reservation of the same node conflict (named); a BC
    on a node that is no shell node is refused; the rotation table is the drive's, rebuilt by set_drive."""
    X = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0.0]])
    model, blk = shell_model(X, [[0, 1, 2, 3]], {"left": np.array([0, 3])})
    s = Solver(model)
    s.set_drive(rotation_bcs=[(np.array([0]), 1, "fixed", 0.0, 0)], amplitudes=[amp.UNIT])
    rows = model.rotations.index_of([0])
    assert s.drive.rot.map[rows[0], 1] >= 0 and (s.drive.rot.map[model.rotations.index_of([1])] < 0).all()
    with pytest.raises(ValueError, match=r"tie 't': shell node 0 has a rotational boundary condition"):
        s.drive.reserve_rotations(rows, "tie 't'")
    s.set_drive(amplitudes=[amp.UNIT])  # a new stage: no rotational BC
    assert s.drive.reserve_rotations(rows, "tie 't'").shape == (1, 3)
    solid, _ = box_model(divisions=(1, 1, 1))
    with pytest.raises(ValueError, match="without shell elements"):
        Solver(solid).set_drive(rotation_bcs=[(np.array([0]), 0, "fixed", 0.0, 0)])


def test_attach_names_what_is_missing_and_keeps_order():
    s, _ = _solver()

    class NoApply:
        def stable_dt(self, solver):
            return 1.0

    with pytest.raises(TypeError, match=r"NoApply attached as a Constraint lacks \['apply'\]"):
        s.attach(constraints=[NoApply()])
    a, b = _Log([]), _Log([])
    s.attach(force_terms=[a])
    s.attach(force_terms=[b], first=True)
    s.attach(force_terms=[a])  # already attached: stays where it is
    assert s.force_terms == [b, a]


def test_erosion_tells_its_listeners():
    model, _ = box_model(divisions=(2, 1, 1))
    s = Solver(model)
    told = []
    ero = Erosion([])
    ero.listeners.append(type("L", (), {"elements_eroded": lambda self, n: told.append(n)})())
    ero.erode(model.blocks[0], s.state.blocks[0], np.array([1]))
    assert told == [1] and ero.eroded_count == 1 and s.state.blocks[0]["alive"][1] == 0


def test_stage_hooks():
    """The wheel program is a stage hook; an object lacking hook methods is refused by name."""
    assert implements(WheelProgram, StageHook)
    with pytest.raises(TypeError, match=r"stage hook object lacks \['stage_start'"):
        check_hook(object())


def test_the_solver_probes_no_capabilities():
    """The step resolves optional hooks once (typed protocols): no hasattr and no getattr with a default
    (a probe) in the solver."""
    path = Path(__file__).parents[1] / "src" / "fesnow" / "explicit" / "solver.py"
    probes = [n.lineno for n in ast.walk(ast.parse(path.read_text())) if isinstance(n, ast.Call)
              and isinstance(n.func, ast.Name) and (n.func.id == "hasattr" or n.func.id == "getattr"
                                                    and len(n.args) == 3)]
    assert probes == [], f"capability probes at lines {probes} of {path}"
