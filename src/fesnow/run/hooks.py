"""Stage hooks: protocols that take part in every stage of a run without special cases in the stage loop
(the wheel protocol, ``wheel.program.WheelProgram``, is one). ``StageRunner`` calls, per stage:

1. ``stage_start(ctx)`` before the drive is set; ``drives(stage, entries, amp_index, solver)`` while the
   drive is built (rigid-body dof drives to add); ``initial_velocity(stage, solver)`` after the stage's
   own initial velocities (not on a resume);
2. per step ``after_step(solver, dt)``; at each history point ``sample(ctx)``; before each checkpoint
   ``flush()``; ``state_arrays()`` are checkpointed with the run (and restored in place);
3. ``stage_end(ctx, result)`` once the stage completed (it may add to ``result.wheel`` and
   ``result.health``); ``close()`` when the run stops inside the stage (interrupted or failed).
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from fesnow.protocols import require


@dataclass
class StageContext:
    """What a hook may read of the run at a stage: the case, the solver, the results of the stages so
    far (``results[:index]`` are done), the stage's index and directory, and whether it resumed."""

    case: Any
    solver: Any
    results: list
    index: int
    sdir: Path
    resumed: bool = False

    @property
    def stage(self) -> dict:
        return self.case.stages[self.index]


class StageHook(Protocol):
    def stage_start(self, ctx: StageContext) -> None: ...

    def drives(self, stage: dict, entries: dict, amp_index, solver) -> None: ...

    def initial_velocity(self, stage: dict, solver) -> None: ...

    def after_step(self, solver, dt: float) -> None: ...

    def sample(self, ctx: StageContext) -> None: ...

    def flush(self) -> None: ...

    def state_arrays(self) -> dict[str, np.ndarray]: ...

    def stage_end(self, ctx: StageContext, result) -> None: ...

    def close(self) -> None: ...


def check_hook(hook) -> None:
    """Raise TypeError naming the ``StageHook`` methods that ``hook`` lacks."""
    require(hook, StageHook, f"stage hook {type(hook).__name__}")
