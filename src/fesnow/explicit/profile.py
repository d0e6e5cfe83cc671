"""Where the wall time of a stage went, per component (``fesnow run --profile``).

The profile times a component by wrapping the callable that does its work on the object that owns it
(an element block's ``compute``, a contact pair's ``add_forces``, the solver's ``central_difference``,
the runner's ``write_fields``): the instance attribute shadows the method while the profile is installed
and is removed by :meth:`StepProfile.uninstall`. With no profile nothing is wrapped and the step runs
exactly the code it runs without one (no timer, no check); with one the same calls run in the same
order, so the results are the same to the bit.

Times are exclusive: a wrapped call made inside another one (the step's own work around its components)
is booked to the inner label and taken off the outer one, so the components add up to at most the stage's
wall time; what no wrapper covers (the stage loop's own bookkeeping) is the stage's ``unattributed_s``.
No numba here.
"""
from __future__ import annotations

import time
from contextlib import contextmanager

#: force terms and constraints by class: the label's kind (a component is "<kind> <name>")
_KINDS = {"NodeFacePair": "contact", "NodeShapePair": "contact", "Tie": "tie", "Mounting": "mounting",
          "RigidGroup": "rigid group", "Erosion": "erosion", "WheelProgram": "wheel"}


def component_label(obj, role: str = "") -> str:
    """"<kind> <name>[ (role)]": the kind from the class (:data:`_KINDS`), else ``obj.kind`` (a rigid
    body: rigid_body, coupling), else the class name; the name is ``obj.name`` (the case's name)."""
    kind = _KINDS.get(type(obj).__name__) or getattr(obj, "kind", None)
    kind = kind if isinstance(kind, str) else type(obj).__name__
    name = getattr(obj, "name", None)
    label = f"{kind} {name}" if isinstance(name, str) and name else kind
    return f"{label} ({role})" if role else label


_NONE = object()  # "the object had no instance attribute of its own"


class StepProfile:
    """Exclusive wall seconds and calls per component label, per stage."""

    def __init__(self, clock=time.perf_counter):
        self.clock = clock
        self.stages: dict[str, dict] = {}  # stage name -> {"wall_s", "steps", "seconds", "calls"}
        self._seconds: dict[str, float] = {}
        self._calls: dict[str, int] = {}
        self._stack: list[float] = []  # inclusive seconds of the calls nested in each open call
        self._wrapped: list[tuple[object, str, object]] = []  # (object, attribute, its own instance value)
        self._stage = None

    # --- wrapping -------------------------------------------------------------------------------
    def wrap(self, obj, attr: str, label: str) -> None:
        """Time ``obj.attr(...)`` under ``label`` (once: an attribute already wrapped is left as it is)."""
        f = getattr(obj, attr)
        if getattr(f, "_fesnow_profiled", False):
            return
        enter, leave = self._enter, self._leave

        def timed(*args, **kwargs):
            t0 = enter()
            try:
                return f(*args, **kwargs)
            finally:
                leave(label, t0)

        timed._fesnow_profiled = True
        own = getattr(obj, "__dict__", {}).get(attr, _NONE)
        setattr(obj, attr, timed)
        self._wrapped.append((obj, attr, own))

    def wrap_all(self, targets) -> None:
        """``targets``: (object, attribute, label) triples (``Solver.profile_targets``)."""
        for obj, attr, label in targets:
            self.wrap(obj, attr, label)

    def uninstall(self) -> None:
        """Remove every wrapper: the objects' own methods show through again."""
        for obj, attr, own in reversed(self._wrapped):
            if own is _NONE:
                delattr(obj, attr)
            else:
                setattr(obj, attr, own)
        self._wrapped.clear()

    @contextmanager
    def section(self, label: str):
        """Time a block of code as one component (e.g. a stage's set-up)."""
        t0 = self._enter()
        try:
            yield
        finally:
            self._leave(label, t0)

    def _enter(self) -> float:
        self._stack.append(0.0)
        return self.clock()

    def _leave(self, label: str, t0: float) -> None:
        """Book the call's exclusive time (its own, less the wrapped calls inside it) to ``label``."""
        dt = self.clock() - t0
        self._seconds[label] = self._seconds.get(label, 0.0) + dt - self._stack.pop()
        self._calls[label] = self._calls.get(label, 0) + 1
        if self._stack:
            self._stack[-1] += dt

    # --- stages ---------------------------------------------------------------------------------
    def start_stage(self, name: str) -> None:
        self._seconds.clear()
        self._calls.clear()
        self._stage = (name, self.clock())

    def end_stage(self, steps: int) -> dict:
        """Close the open stage: its record (also kept in ``self.stages``)."""
        name, t0 = self._stage
        wall = self.clock() - t0
        rec = {"wall_s": wall, "steps": int(steps), "seconds": dict(self._seconds), "calls": dict(self._calls)}
        self.stages[name] = rec
        self._stage = None
        return rec

    # --- reports --------------------------------------------------------------------------------
    def as_json(self) -> dict:
        """Per stage: wall_s, steps, unattributed_s and component -> seconds, steps, share (of wall_s),
        ms_per_step, calls; components largest first."""
        out = {}
        for name, r in self.stages.items():
            wall, steps = r["wall_s"], r["steps"]
            comps = {k: {"seconds": s, "steps": steps, "share": s / wall if wall > 0 else 0.0,
                         "ms_per_step": 1e3 * s / steps if steps else 0.0, "calls": r["calls"][k]}
                     for k, s in sorted(r["seconds"].items(), key=lambda kv: -kv[1])}
            out[name] = {"wall_s": wall, "steps": steps, "unattributed_s": wall - sum(r["seconds"].values()),
                         "components": comps}
        return out

    def table(self, name: str) -> str:
        """The stage's components as a text table: ms per step and % of the stage's wall time."""
        st = self.as_json()[name]
        steps = st["steps"]
        w = max([len(k) for k in st["components"]] + [20])
        lines = [f"profile of stage {name!r}: {steps} steps, {st['wall_s']:.3f} s wall "
                 f"({1e3 * st['wall_s'] / max(steps, 1):.3f} ms per step)",
                 f"  {'component':<{w}} {'ms/step':>9} {'% of step':>9} {'calls':>8}"]
        for k, c in st["components"].items():
            lines.append(f"  {k:<{w}} {c['ms_per_step']:9.4f} {100 * c['share']:9.2f} {c['calls']:8d}")
        un = st["unattributed_s"]
        lines.append(f"  {'(unattributed)':<{w}} {1e3 * un / max(steps, 1):9.4f} "
                     f"{100 * un / max(st['wall_s'], 1e-300):9.2f}")
        return "\n".join(lines)
