"""Staged runs: each stage sets the drive (BCs, loads, damping, mass scaling) on the state it
inherits, steps to its end (or, quasi-static, to its dynamic-relaxation criterion), writes history,
fields and its end state. Checkpoints at a wall-clock interval and on SIGINT/SIGTERM; ``resume``
continues from the last checkpoint and gives the same result as an uninterrupted run.

Run directory layout::

    run.json                      status, per-stage summary (wall time, steps, criteria, health)
    checkpoint.h5                 last checkpoint (state, solver extras, output schedule)
    stages/<name>/history.h5/.csv scalar series of the stage
    stages/<name>/fields.xdmf     ParaView fields (+ fields_fields/ frames)
    stages/<name>/end_state.h5    the stage's end state (a later stage may restart_from it)
"""
from __future__ import annotations

import os
import signal
import time as _time
from contextlib import contextmanager, nullcontext
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from fesnow.build.interactions import build_interactions
from fesnow.build.model import build_model
from fesnow.elements.quality import min_scaled_corner_jacobian
from fesnow.case.load import Case
from fesnow.explicit.erosion import Erosion, ErosionRule
from fesnow.explicit.profile import StepProfile, component_label
from fesnow.explicit.solver import SolverError, Solver, StageNotConverged, State
from fesnow.io.atomic import atomic_write_json, link_tree, sweep_stale
from fesnow.io.checkpoint import copy_saved, load_checkpoint, save_checkpoint
from fesnow.io.fields import FieldWriter
from fesnow.io.history import HistoryWriter
from fesnow.meshing.snow_bed import geostatic_stress
from fesnow.model import Model
from fesnow.wheel.program import WheelProgram
from fesnow.wheel.travel import check_bed_length

from .columns import Column
from .drive import apply_initial_velocity, stage_drive  # noqa: F401 (stage_drive: also fesnow.run.stages')
from .hooks import StageContext, check_hook
from .progress import JsonProgress, StageProgress


class RunInterrupted(RuntimeError):
    pass


@dataclass
class StageResult:
    name: str
    status: str = "pending"
    steps: int = 0
    wall_s: float = 0.0
    t_start: float = 0.0
    t_end: float = 0.0
    dt_min: float = np.inf
    dt_max: float = 0.0
    criterion: dict = field(default_factory=dict)
    health: dict = field(default_factory=dict)
    wheel: dict = field(default_factory=dict)  # the wheel protocol's stage summary (fesnow.wheel)


def _studs(mesh: dict) -> str | None:
    """The tire's studs as built ([mesh] studs of a tire generator: none, retracted or extended)."""
    if mesh.get("generator") != "tire":
        return None
    v = mesh.get("studs")
    return {None: "retracted", True: "retracted", False: "none"}.get(v, v) if not isinstance(v, str) else v


class StageRunner:
    """Runs the stages of a case into a run directory."""

    def __init__(self, case: Case, out_dir: str | Path, *, progress: bool | str = True, threads: int | None = None,
                 profile: bool = False):
        """``profile``: time every component of each stage (explicit/profile.py): a table per stage on
        stdout and ``profile.json`` in the run directory (of the stages this process ran: a resumed run's
        covers the part after the resume); the results are the same as without."""
        self.case = case
        self.profile = StepProfile() if profile else None
        self.out = Path(out_dir)
        self.progress = progress
        self.model: Model = build_model(case)
        sv = case.data["solver"]
        self.solver = Solver(self.model, bulk_viscosity=tuple(sv["bulk_viscosity"]), safety=sv["safety_factor"])
        self.results: list[StageResult] = [StageResult(s["name"]) for s in case.stages]
        self.columns = {n: Column(self.model, n) for s in case.stages for n in s["output"]["column_sets"]}
        self._stop_signal = None
        self.checkpoint_interval = sv["checkpoint_interval_s"]
        self.first_checkpoint = (sv["first_checkpoint_s"], sv["first_checkpoint_steps"])  # wall s, steps
        self.solver.stop_on_inverted = sv["inverted_corners"] == "stop"  # element health (solver.py)
        self.energy_limit = sv["energy_error_limit"]
        self.steps_per_stage: int | None = None  # a stage ends after this many steps (the sweep's warm-up)
        rules = [ErosionRule(i, **p["erosion"]) for i, p in enumerate(case.data["part"])
                 if p.get("erosion") is not None]
        self.erosion = Erosion(rules) if rules else None
        if self.erosion:
            self.solver.attach(monitors=[self.erosion])
            for r in rules:  # an inverted element of an erodible part erodes instead of stopping the run
                self.solver.erode_inverted[r.block] = \
                    lambda ids, bi=r.block: self.erosion.inverted(self.solver, bi, ids)
        self.interactions = build_interactions(case, self.model)  # rigid bodies, contact, ties
        if self.interactions:
            self.interactions.attach(self.solver)
            if self.erosion:  # eroded elements change the contact surfaces
                self.erosion.listeners.extend(self.interactions.pairs)
        self.hooks = []  # stage hooks (run.hooks)
        if case.data.get("wheel"):  # the wheel protocol: axle drives and traction records
            check_bed_length(case, self.model)  # refuse a rolling stage that overruns its bed
            self.hooks.append(WheelProgram(case, self.model, self.interactions))
        for h in self.hooks:
            check_hook(h)

    # --- persistence ----------------------------------------------------------------------------
    def _extras(self) -> dict[str, np.ndarray]:
        ex = {"mass": self.solver.mass}
        for i, b in enumerate(self.model.blocks):
            ex[f"block{i}/mass_scale"] = b.mass_scale
        for k, v in self.interactions.state_arrays().items():  # bodies, friction springs, contact state
            ex[f"interactions/{k}"] = v
        for h in self.hooks:
            ex.update(h.state_arrays())
        return ex

    def save_state(self, path: Path, meta: dict) -> None:
        arrays = dict(self.solver.state.arrays())
        arrays.update({f"extra/{k}": v for k, v in self._extras().items()})
        extra_meta = {"erosion": self.erosion.state()} if self.erosion else {}
        save_checkpoint(path, arrays, {"state": self.solver.state.meta(), **extra_meta, **meta})

    def load_state(self, path: Path) -> dict:
        arrays, meta = load_checkpoint(path, flat=True)
        self.solver.state.load(arrays, meta["state"])
        self.interactions.update_surfaces(self.solver)  # eroded contact surfaces: sizes as saved
        for k, v in self._extras().items():
            copy_saved(k, v, arrays.get(f"extra/{k}"))
        if self.erosion and "erosion" in meta:
            self.erosion.load(meta["erosion"])
        self.interactions.restore(self.solver)
        return meta

    def write_status(self, status: str, message: str = "") -> None:
        atomic_write_json(self.out / "run.json", {
            "status": status, "message": message, "case": str(self.case.path) if self.case.path else None,
            "pid": os.getpid(), "heartbeat": _time.time(),  # a dead 'running' run: pid gone, heartbeat old
            "title": self.case.data["title"], "nodes": self.model.nn,
            "studs": _studs(self.case.data["mesh"]),
            "tire_preset": (self.case.data["mesh"].get("preset") or "coarse")
            if self.case.data["mesh"].get("generator") == "tire" else None,  # the report's coarse-mesh note
            "elements": sum(b.ne for b in self.model.blocks),
            "stages": [r.__dict__ for r in self.results]})

    # --- signals ------------------------------------------------------------------------------
    @contextmanager
    def _signals(self):
        def handler(signum, frame):
            self._stop_signal = signum
        old = {}
        for sig in (signal.SIGINT, signal.SIGTERM):
            try:
                old[sig] = signal.signal(sig, handler)
            except ValueError:  # not the main thread
                pass
        try:
            yield
        finally:
            for sig, h in old.items():
                signal.signal(sig, h)

    # --- running ------------------------------------------------------------------------------
    def run(self, resume: bool = False, stop_after_steps: int | None = None, *, start_stage: int = 0,
            initial_state: str | Path | None = None) -> list[StageResult]:
        """Run (or resume) every stage. ``stop_after_steps`` simulates an interrupt (tests).

        ``start_stage`` > 0 skips the first stages and starts stage ``start_stage`` from the state in
        ``initial_state`` (the ``end_state.h5`` of stage ``start_stage - 1``, e.g. from a sweep's shared
        prefix). The caller fills ``self.results`` for the skipped stages and, where a later stage
        names one in ``restart_from``, provides its ``stages/<name>/end_state.h5`` in the run directory
        (:meth:`adopt_stages` does both from a finished run).
        """
        self.out.mkdir(parents=True, exist_ok=True)
        sweep_stale(self.out)  # temporaries of a killed earlier run (io/atomic.py)
        ck_meta = None
        if not 0 <= start_stage <= len(self.case.stages):
            raise ValueError(f"start_stage = {start_stage}: the case has {len(self.case.stages)} stages")
        if resume and (start_stage or initial_state is not None):
            raise ValueError("resume and start_stage/initial_state exclude each other")
        if initial_state is not None:
            self.load_state(Path(initial_state))
        if resume:
            ck = self.out / "checkpoint.h5"
            if not ck.exists():
                raise FileNotFoundError(f"nothing to resume: {ck} does not exist")
            ck_meta = self.load_state(ck)
            start_stage = int(ck_meta["stage_index"])
            for r, d in zip(self.results, ck_meta["results"]):
                r.__dict__.update(d)
        else:
            self.apply_initial_stress()
        self.write_status("running")
        with self._signals():
            for i in range(start_stage, len(self.case.stages)):
                started = ck_meta is not None and i == start_stage and ck_meta.get("started", True)
                self._run_stage(i, ck_meta if started else None, stop_after_steps)
        self.write_status("completed")
        return self.results

    def adopt_stages(self, src: Path, done: list[dict], start: int) -> Path:
        """Take the first ``start`` stages from the finished run ``src``: their folders hard-linked into
        this run directory (``io.atomic.link_tree``), their results (``done``: run.json's or a sweep
        record's stage list) copied. Returns the state to pass to ``run(start_stage=start,
        initial_state=...)``. Raises RuntimeError where a stage name differs."""
        src = Path(src)
        for j, st in enumerate(self.case.stages[:start]):
            if st["name"] != done[j]["name"]:
                raise RuntimeError(f"{src}: stage {j} is {done[j]['name']!r}, not {st['name']!r}")
            link_tree(src / "stages" / st["name"], self.out / "stages" / st["name"])
            self.results[j].__dict__.update(done[j])
        return src / "stages" / self.case.stages[start - 1]["name"] / "end_state.h5"

    def apply_initial_stress(self) -> None:
        """Geostatic start: sigma_zz = -rho g depth, lateral k0 sigma_zz, turned into the law's history."""
        names = [b.name for b in self.model.blocks]
        for ist in self.case.data["initial_stress"]:
            bi = names.index(ist["part"])
            b, bs = self.model.blocks[bi], self.solver.state.blocks[bi]
            zc = self.model.X[b.conn][:, :, 2].mean(axis=1)
            top = getattr(b, "top_z", None)  # a particle block: its seed mesh's top (particles sit below it)
            if top is None:
                top = float(self.model.X[b.conn][:, :, 2].max())
            top = ist.get("surface_z_m", top)
            nu = float(b.params.get("nu", 0.3))
            k0 = ist.get("k0", nu / (1.0 - nu))
            sig = geostatic_stress(zc, top, b.props[0], ist["gravity_mps2"], k0)
            keys, inv = np.unique(np.round(sig, 9), axis=0, return_inverse=True)
            hist = np.array([b.law.history_from_stress(b.props, k) for k in keys])[inv.reshape(-1)]
            bs["hist"][:, :, :, :] = hist[None, :, None, :]
            bs["sig"][:, :, :] = sig[:, None, :]

    def _stage_dir(self, name: str) -> Path:
        d = self.out / "stages" / name
        d.mkdir(parents=True, exist_ok=True)
        return d

    def _run_stage(self, i: int, ck_meta: dict | None, stop_after_steps: int | None) -> None:
        prof = self.profile
        if prof is None:
            return self._stage(i, ck_meta, stop_after_steps)
        name, steps0 = self.case.stages[i]["name"], self.results[i].steps  # (restart_from resets state.step)
        prof.start_stage(name)
        try:
            self._stage(i, ck_meta, stop_after_steps)
        finally:
            prof.uninstall()
            prof.end_stage(self.results[i].steps - steps0)
            atomic_write_json(self.out / "profile.json", prof.as_json())
            print(prof.table(name), flush=True)

    def _section(self, label: str):
        """A timed section of the stage when profiling, else nothing."""
        return self.profile.section(label) if self.profile is not None else nullcontext()

    def profile_targets(self, hist):
        """(object, method, label) of the stage loop's components, then the solver's
        (``Solver.profile_targets``)."""
        yield from self.solver.profile_targets()
        yield self, "history_row", "history sampling"
        yield hist, "append", "history sampling"
        for h in self.hooks:
            yield h, "sample", component_label(h, "sampling")
            yield h, "after_step", component_label(h, "after each step")
        yield self, "write_fields", "field output"
        for method in ("checkpoint", "_flush_writers", "write_status"):  # with the heartbeat
            yield self, method, "checkpoints"
        yield self, "relaxation_criterion", "relaxation criterion"
        yield self, "_keep_good", "last good state copy"

    def _keep_good(self, good: State) -> None:
        """Copy the state and the solver extras a failure falls back to (``_fail``)."""
        good.copy_from(self.solver.state)
        self._good_extras = (good.step, {k: np.array(v, copy=True) for k, v in self._extras().items()})

    def _stage(self, i: int, ck_meta: dict | None, stop_after_steps: int | None) -> None:
        case, solver = self.case, self.solver
        stage = case.stages[i]
        res = self.results[i]
        sdir = self._stage_dir(stage["name"])
        wall0 = _time.perf_counter() - (res.wall_s if ck_meta else 0.0)
        with self._section("stage start"):  # restart_from, the drive, initial velocities, writers
            if ck_meta is None:
                rf = stage.get("restart_from")
                if rf is not None:
                    self.load_state(self.out / "stages" / rf / "end_state.h5")
            t0_stage = ck_meta["stage_t0"] if ck_meta else solver.state.t
            ctx = StageContext(case, solver, self.results, i, sdir, resumed=ck_meta is not None)
            for h in self.hooks:
                h.stage_start(ctx)
            stage_drive(solver, case, stage, self.hooks, resumed=ck_meta is not None)
            solver.stage_t0 = t0_stage
            if ck_meta and "element_health" in ck_meta:  # the stage's distortion record so far
                solver.restore_element_health(ck_meta["element_health"])
            if self.erosion:
                self.erosion.enabled = stage["erosion"]
            if ck_meta is None:
                ke0 = solver.nodal_kinetic_energy()
                apply_initial_velocity(solver, stage)
                for h in self.hooks:
                    h.initial_velocity(stage, solver)
                solver.state.energy.E0 += solver.nodal_kinetic_energy() - ke0  # the stage's initial velocities
                res.t_start = t0_stage
            qs = stage["kind"] == "quasi_static"
            relax = stage["relaxation"]
            duration = stage["duration_s"]
            t_end = t0_stage + (stage.get("max_duration_s", 3.0 * duration) if qs else duration)
            t_min = t0_stage + relax.get("min_time_s", max(solver.drive.end_time, duration if not qs else 0.0)) \
                if qs else t_end
            out = stage["output"]
            h_dt = out.get("history_interval_s", duration / out["history_points"])
            f_dt = out.get("field_interval_s", duration / out["field_frames"])
            next_h = ck_meta["next_h"] if ck_meta else t0_stage
            next_f = ck_meta["next_f"] if ck_meta else t0_stage
            if ck_meta:
                hist = HistoryWriter(sdir / "history.h5", sdir / "history.csv", mode="a")
                hist.truncate_after(solver.state.t)
                fields = FieldWriter.reopen(sdir, "fields", resume_time=solver.state.t)
            else:
                hist = HistoryWriter(sdir / "history.h5", sdir / "history.csv")
                fields = FieldWriter(sdir, "fields", self.model.X,
                                     [(b.cell_type, b.conn, b.name) for b in self.model.blocks]
                                     + [("quad", f, f"facets_{k}") for k, f in self.model.facets.items()])
            pbar = self._progress(stage["name"], i, t0_stage, t_end)
            good = State(self.model)  # the last good state (_keep_good)
        if self.profile is not None:  # from here on the components are timed (explicit/profile.py)
            self.profile.wrap_all(self.profile_targets(hist))
        last_ck = _time.perf_counter()
        first_ck = True  # the stage's first checkpoint comes early (solver.first_checkpoint_s/_steps)
        good_every = 200
        steps0 = solver.state.step
        converged = None
        try:
            while solver.state.t < t_end - 1e-15 * max(1.0, t_end):
                if solver.state.step % good_every == 0:
                    self._keep_good(good)
                try:
                    dt = solver.step(t_end)
                except SolverError:
                    self._fail(i, sdir, good, "error", hist, fields)
                    raise
                for h in self.hooks:  # e.g. the wheel's ground-force impulses
                    h.after_step(solver, dt)
                res.steps += 1
                res.dt_min = min(res.dt_min, dt)
                res.dt_max = max(res.dt_max, dt)
                st = solver.state
                if st.t >= next_h - 1e-12 * h_dt:
                    hist.append(self.history_row(stage, i))
                    for h in self.hooks:
                        h.sample(ctx)
                    next_h += h_dt
                    err = st.energy.balance_error()
                    if not np.isfinite(err):  # NaN energies: a NaN force on a prescribed dof, a NaN term
                        self._fail(i, sdir, good, "NaN energy", hist, fields)
                        raise SolverError(f"the energy balance is {err} (NaN or Inf energies) at t = {st.t:.6g} s "
                                          f"in stage {stage['name']!r}: {st.energy.as_dict()}")
                    if err > self.energy_limit and max(st.energy.E_kin, st.energy.E_int) > 0 \
                            and st.step > 100:
                        t_bad = st.t
                        self._fail(i, sdir, good, "runaway energy", hist, fields)
                        raise SolverError(f"energy-balance error {err:.3g} exceeds solver.energy_error_limit "
                                          f"= {self.energy_limit} at t = {t_bad:.6g} s in stage "
                                          f"{stage['name']!r}: the run is unstable (runaway energy)")
                if st.t >= next_f - 1e-12 * f_dt:
                    self.write_fields(fields, out["distortion"])
                    next_f += f_dt
                if qs and st.t >= t_min and st.step % 50 == 0:
                    crit = self.relaxation_criterion()
                    if crit["ke_ratio"] < relax["ke_ratio"] and crit["residual"] < relax["residual"]:
                        converged = crit
                        break
                if pbar is not None and st.step % 50 == 0:
                    pbar.update(st.t)
                if self.steps_per_stage is not None and st.step - steps0 >= self.steps_per_stage:
                    break
                if self._stop_signal is not None or (stop_after_steps is not None
                                                     and st.step - steps0 >= stop_after_steps):
                    res.wall_s = _time.perf_counter() - wall0
                    self._flush_writers(hist)
                    self.checkpoint(i, next_h, next_f, t0_stage)
                    hist.close()
                    fields.close()
                    for h in self.hooks:
                        h.close()
                    self.write_status("interrupted", f"stopped in stage {stage['name']!r} at t = {st.t:.6g} s;"
                                      " continue with --resume")
                    raise RunInterrupted(f"run interrupted in stage {stage['name']!r} at t = {st.t:.6g} s; "
                                         f"checkpoint written to {self.out / 'checkpoint.h5'}")
                since = _time.perf_counter() - last_ck
                if since > self.checkpoint_interval or (first_ck and (since > self.first_checkpoint[0] or
                                                                      st.step - steps0 >= self.first_checkpoint[1])):
                    res.wall_s = _time.perf_counter() - wall0
                    self._flush_writers(hist)  # the history up to the checkpoint is on disk before it
                    self.checkpoint(i, next_h, next_f, t0_stage)
                    self.write_status("running")  # the heartbeat
                    last_ck = _time.perf_counter()
                    first_ck = False
        finally:
            if pbar is not None:
                pbar.close()
        with self._section("stage end"):  # final history row and frame, end state, summary
            if not hist.as_arrays() or hist.as_arrays()["time"][-1] < solver.state.t:
                hist.append(self.history_row(stage, i))
                for h in self.hooks:
                    h.sample(ctx)
            if not fields.times.size or fields.times[-1] < solver.state.t:
                self.write_fields(fields, out["distortion"])
            hist.close()
            fields.close()
            res.t_end = solver.state.t
            res.wall_s = _time.perf_counter() - wall0
            res.status = "completed"
            if qs and converged is None:  # the criterion is checked every 50 steps: the last step counts too
                crit = self.relaxation_criterion()
                if crit["ke_ratio"] < relax["ke_ratio"] and crit["residual"] < relax["residual"]:
                    converged = crit
            if qs and converged is None and not stage.get("allow_unconverged", False):
                res.status = "not_converged"
            if qs:
                res.criterion = converged or {**self.relaxation_criterion(), "converged": False}
                res.criterion.setdefault("converged", True)
                res.criterion.update({"ke_ratio_limit": relax["ke_ratio"], "residual_limit": relax["residual"]})
            res.health = self.health()
            for h in self.hooks:
                h.stage_end(ctx, res)
            self.save_state(sdir / "end_state.h5", {"stage": stage["name"]})
            self.checkpoint(i + 1, 0.0, 0.0, solver.state.t, started=False)
            self.write_status("running")
            if res.status == "not_converged":
                c = res.criterion
                msg = (f"quasi-static stage {stage['name']!r} did not converge by t = {solver.state.t:.6g} s "
                       f"(residual {c['residual']:.3g} against {c['residual_limit']:.3g}, E_kin/E_int "
                       f"{c['ke_ratio']:.3g} against {c['ke_ratio_limit']:.3g}); its end state is kept. Lengthen "
                       "max_duration_s or set allow_unconverged = true in the stage; "
                       "'fesnow run --resume' continues with the next stage")
                self.write_status("not_converged", msg)
                raise StageNotConverged(msg)

    def _flush_writers(self, hist) -> None:
        """Flush the stage's history and the hooks' records before a checkpoint."""
        hist.flush()
        for h in self.hooks:
            h.flush()

    def _fail(self, i, sdir, good: State, why: str, *writers) -> None:
        """Keep the last good state as the checkpoint of a failed run: the nodal state and the solver
        extras (masses, contact, rigid bodies and groups, wheel) as copied together at the good step;
        the live arrays are set back to them too. The stage's writers are flushed (what the history,
        fields and wheel records hold so far stays)."""
        for w in writers:
            w.close()
        for h in self.hooks:
            h.close()
        self.solver.state.copy_from(good)
        live = self._extras()
        step, extras = getattr(self, "_good_extras", None) or (None, None)
        if extras is None or step != good.step:  # no copy in this stage yet: the live arrays, as before
            extras = live
        else:
            for k, v in live.items():
                if k in extras and v.shape == extras[k].shape:  # (an eroded surface may have shrunk since)
                    v[...] = extras[k]
        save_checkpoint(self.out / "last_good_state.h5",
                        {**good.arrays(), **{f"extra/{k}": v for k, v in extras.items()}},
                        {"state": good.meta(), "stage_index": i, "reason": why})
        self.results[i].status = "failed"
        self.write_status("failed", f"{why}; last good state (t = {good.t:.6g} s) in last_good_state.h5")

    def checkpoint(self, stage_index, next_h, next_f, stage_t0, started: bool = True) -> None:
        """``started`` False: a stage boundary (the next stage has written nothing yet)."""
        self.save_state(self.out / "checkpoint.h5", {
            "stage_index": stage_index, "next_h": next_h, "next_f": next_f, "stage_t0": stage_t0,
            "started": started, "element_health": self.solver.element_health_state(),
            "results": [r.__dict__ for r in self.results]})

    # --- outputs ------------------------------------------------------------------------------
    def relaxation_criterion(self) -> dict:
        s, sv = self.solver.state, self.solver
        e = s.energy
        free = sv.drive.u.map < 0
        r = (s.fext + sv.mass[:, None] * sv.drive.g_now - s.fint) * free
        ref = np.linalg.norm(s.fext + sv.mass[:, None] * sv.drive.g_now + s.R)
        ref = max(ref, np.linalg.norm(s.fint), 1e-300)
        rb = self.interactions.free_residual() if self.interactions else 0.0  # free dofs of rigid bodies
        return {"ke_ratio": float(e.E_kin / max(abs(e.E_int), 1e-300)),
                "residual": float(np.sqrt(np.linalg.norm(r) ** 2 + rb ** 2) / ref), "time": s.t}

    def history_row(self, stage: dict, i: int) -> dict:
        s = self.solver.state
        row = {"time": s.t, "stage_time": s.t - self.solver.stage_t0, "stage": float(i), "step": float(s.step),
               "dt": s.dt_prev}
        row.update({k: float(v) for k, v in s.energy.as_dict().items()})
        row["E0"] = float(s.energy.E0)  # the balance's reference (initial velocities of stages add to it)
        for name, w in s.energy.per_part_energy.items():
            row[f"E_int_{name}"] = float(w)
        row["added_mass"] = float(sum(self.solver.added_mass().values()))
        for b in self.model.blocks:  # a block's own channels (material points: mass and momentum)
            if hasattr(b, "history_channels"):
                row.update(b.history_channels(self.solver))
        for name in stage["output"]["reaction_sets"]:
            ids = self.model.node_sets[name]
            for d, ax in enumerate("xyz"):
                row[f"RF_{name}_{ax}"] = float(s.R[ids, d].sum())
        for name in stage["output"]["displacement_sets"]:
            ids = self.model.node_sets[name]
            for d, ax in enumerate("xyz"):
                row[f"U_{name}_{ax}"] = float(s.u[ids, d].mean())
        for name in stage["output"]["column_sets"]:  # run/columns.py
            row[f"rho_{name}_kgpm3"] = self.columns[name].density(self.model, s)
            row[f"A_{name}_m2"] = self.columns[name].area
        row.update({k: float(v) for k, v in self.interactions.history().items()})  # contact, rigid bodies
        return row

    def write_fields(self, fields: FieldWriter, distortion: bool = False) -> None:
        s = self.solver.state
        cell: dict[str, dict] = {}
        for b, bs in zip(self.model.blocks, s.blocks):
            for k, a in b.cell_fields(bs, s.buf, s.u).items():
                cell.setdefault(k, {})[b.name] = a
            if distortion and b.cell_type == "hexahedron":  # elements/quality.py
                cell.setdefault("min_scaled_jacobian", {})[b.name] = min_scaled_corner_jacobian(
                    b.conn, self.model.X + s.u, bs.get("alive"))
        fields.write(s.t, {"displacement": s.u, "velocity": s.v, "reaction": s.R,
                           **self.interactions.point_fields(self.model.nn)}, cell)  # + contact fields

    def health(self) -> dict:
        e = self.solver.state.energy
        h = {"energy_error": e.balance_error(),
             "hourglass_share": float(e.E_hg / max(abs(e.E_int), 1e-300)),
             "added_mass_kg": self.solver.added_mass(),
             "E_kin": e.E_kin, "E_int": e.E_int}
        if self.erosion:
            h.update(self.erosion.state())
        h.update(self.interactions.health())  # contact penetration, rigid-body reactions
        h.update(self.solver.element_health())  # distortion: the smallest scaled corner Jacobian
        return h

    def _progress(self, name, index, t0, t1):
        if not self.progress:
            return None
        if self.progress == "json":  # for a parent process (run/side_by_side.py)
            return JsonProgress(name, index, t0, t1)
        return StageProgress(name, t0, t1)
