"""One explicit step and the state it maps to the next (orchestration around the pure kernels).

Step n -> n+1: element forces at x^n (per block, then a gather into f_int) -> stable time step ->
external forces at t^n (loads, follower pressure, force terms such as contact) -> constraint
velocities at t^(n+1/2) -> central-difference update -> commit (time, history buffers, energies).
Nothing is allocated per step: every array is created when the solver is built.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from fesnow.elements import hex8_kernels as hk  # column names of the per-chunk output rows
from fesnow.elements.protocol import ExternalThroughGrid, ExtraDofs
from fesnow.explicit import node_kernels as nk
from fesnow.explicit import protocol
from fesnow.explicit.drive import Drive
from fesnow.explicit.protocol import Constraint, ForceTerm, Monitor
from fesnow.explicit.profile import component_label
from fesnow.io.checkpoint import CheckpointError
from fesnow.chunks import n_chunks
from fesnow.model import Model
from fesnow.protocols import implements

ENERGY_KEYS = ("E_kin", "E_int", "E_hg", "E_visc", "E_damp", "W_ext", "W_int")


class SolverError(RuntimeError):
    """A run stopped for a numerical reason; the message names the element, part and time."""


class StageNotConverged(RuntimeError):
    """A quasi-static stage reached its time limit without meeting its relaxation criterion (and does not
    set ``allow_unconverged``); its end state and a checkpoint at the next stage are kept."""


@dataclass
class Energies:
    W_int: float = 0.0  # total internal work (strain + hourglass + viscous)
    E_hg_stiff: float = 0.0  # current hourglass stiffness energy
    D_hg: float = 0.0  # viscous hourglass dissipation
    D_bv: float = 0.0  # bulk-viscosity dissipation
    W_ext: float = 0.0
    W_ext_pending: float = 0.0
    W_int_pending: float = 0.0
    D_damp: float = 0.0
    E_kin: float = 0.0
    E_contact: float = 0.0  # frictional dissipation + penalty energy of force terms
    E0: float = 0.0
    per_part_energy: dict = field(default_factory=dict)  # strain energy by part, sum dt V sigma:D

    @property
    def E_hg(self) -> float:
        return self.E_hg_stiff + self.D_hg

    @property
    def E_int(self) -> float:
        """Strain energy: internal work less hourglass and viscous parts."""
        return self.W_int - self.E_hg - self.D_bv

    def balance_error(self) -> float:
        """|E_kin + E_int + E_visc + E_hg + E_damp + E_contact - W_ext - E0| / max(E_kin, E_int, W_ext)."""
        tot = self.E_kin + self.W_int + self.D_damp + self.E_contact - self.W_ext - self.E0
        ref = max(abs(self.E_kin), abs(self.E_int), abs(self.W_ext), 1e-300)
        return abs(tot) / ref

    def as_dict(self) -> dict[str, float]:
        return {"E_kin": self.E_kin, "E_int": self.E_int, "E_hg": self.E_hg, "E_visc": self.D_bv,
                "E_damp": self.D_damp, "E_contact": self.E_contact, "W_ext": self.W_ext,
                "W_int": self.W_int, "energy_error": self.balance_error()}


class State:
    """Dynamic state: nodal vectors, per-block double-buffered F/history, energies, time."""

    def __init__(self, model: Model):
        nn = model.nn
        self.t = 0.0
        self.step = 0
        self.dt_prev = 0.0
        self.buf = 0  # index of the "old" F/history buffer
        self.u = np.zeros((nn, 3))
        self.v = np.zeros((nn, 3))
        self.fint = np.zeros((nn, 3))
        self.fext = np.zeros((nn, 3))
        self.R = np.zeros((nn, 3))
        self.blocks = [b.state_arrays() for b in model.blocks]
        self.energy = Energies(per_part_energy={b.name: 0.0 for b in model.blocks})
        self.ke_prev = 0.0
        self.kd_restart = False  # kinetic damping: restart the free dofs from rest at the next update

    # --- checkpoint support -------------------------------------------------------------------
    def arrays(self) -> dict[str, np.ndarray]:
        out = {"u": self.u, "v": self.v, "fint": self.fint, "fext": self.fext, "R": self.R}
        for i, bs in enumerate(self.blocks):
            for k, a in bs.items():
                out[f"block{i}/{k}"] = a
        return out

    def meta(self) -> dict:
        e = self.energy
        return {"t": self.t, "step": self.step, "dt_prev": self.dt_prev, "buf": self.buf,
                "ke_prev": self.ke_prev, "kd_restart": self.kd_restart,
                "energy": {k: getattr(e, k) for k in ("W_int", "E_hg_stiff", "D_hg", "D_bv", "W_ext",
                                                      "W_ext_pending", "W_int_pending", "D_damp", "E_kin",
                                                      "E_contact", "E0")},
                "per_part_energy": dict(e.per_part_energy)}

    def load(self, arrays: dict[str, np.ndarray], meta: dict) -> None:
        """Set the state from a checkpoint's arrays; a missing array or another shape (the mesh or the
        parts changed since the checkpoint was written) raises CheckpointError before anything is set."""
        for k, a in self.arrays().items():
            if k not in arrays:
                raise CheckpointError(f"the checkpoint has no array {k!r}: it was written for another model")
            if np.shape(arrays[k]) != a.shape:
                raise CheckpointError(f"checkpoint array {k!r} has shape {np.shape(arrays[k])}, this model "
                                      f"{a.shape}: the mesh or the parts changed since it was written")
        for k in ("u", "v", "fint", "fext", "R"):
            getattr(self, k)[...] = arrays[k]
        for i, bs in enumerate(self.blocks):
            for k in bs:
                bs[k][...] = arrays[f"block{i}/{k}"]
        self.t, self.step, self.dt_prev = float(meta["t"]), int(meta["step"]), float(meta["dt_prev"])
        self.buf, self.ke_prev = int(meta["buf"]), float(meta["ke_prev"])
        self.kd_restart = bool(meta.get("kd_restart", False))
        for k, v in meta["energy"].items():
            setattr(self.energy, k, float(v))
        self.energy.per_part_energy = {k: float(v) for k, v in meta["per_part_energy"].items()}

    def copy_from(self, other: "State") -> None:
        self.load(other.arrays(), other.meta())


class Solver:
    """Holds the model, the state and the stage's drive (BCs, loads, terms); ``step()`` advances once."""

    def __init__(self, model: Model, state: State | None = None, *, bulk_viscosity=(0.06, 1.2),
                 safety: float = 0.9):
        self.model = model
        self.state = state or State(model)
        self.b1, self.b2 = bulk_viscosity
        self.safety = safety
        nn = model.nn
        self.mass = model.lumped_mass()
        self.node_out = np.zeros((n_chunks(nn), nk.NODE_OUT_WIDTH))
        self.monitors: list = []  # Monitor (explicit.protocol), e.g. erosion; kept across stages
        self.interactions = None  # contact.interactions.Interactions, set by its attach
        # element health: corner Jacobians of the hexahedra every ``corner_check_every`` steps (0: off)
        self.corner_check_every = 1
        self.stop_on_inverted = True  # False (solver.inverted_corners = "report"): count, do not stop
        self.erode_inverted = {}  # block index -> erode(ids) -> bool: parts whose inverted elements erode
        self._corner = []  # (block index, checked-corner mask, per-chunk output rows)
        u0 = np.zeros((nn, 3))
        for bi, b in enumerate(model.blocks):
            if b.cell_type == "hexahedron":
                mask = np.zeros(b.ne, np.uint8)
                hk.hex8_corner_mask(b.conn, model.X, u0, hk.CORNER_NB, 1e-8, mask)
                self._corner.append((bi, mask, np.zeros((n_chunks(b.ne), hk.CC_WIDTH))))
        # the blocks' optional step hooks (elements.protocol), resolved once
        self._extra_dofs = [bi for bi, b in enumerate(model.blocks) if implements(b, ExtraDofs)]
        self._through_grid = [bi for bi, b in enumerate(model.blocks) if implements(b, ExternalThroughGrid)]
        self.reset_element_health()
        self.clear_drive()

    # --- the drive of a stage and the attached objects -----------------------------------------
    def clear_drive(self) -> None:
        """No drive (nothing prescribed, no loads) and no force terms or constraints attached."""
        self.force_terms: list = []  # ForceTerm (explicit.protocol), in the order add_forces is called
        self.constraints: list = []  # Constraint, in the order apply is called
        self.dt_max = np.inf
        self.mass_scaling = None  # dict(target_dt, blocks (indices), interval) or None
        self.dt_fixed = None
        self.limits_dt = [True] * len(self.model.blocks)  # False: a solid block moved by constraints only
        self.set_drive()

    def set_drive(self, **drive) -> None:
        """A new stage drive (``explicit.drive.Drive``'s keywords: bcs, rotation_bcs, loads, pressures,
        amplitudes, gravity, gravity_amp, alpha, kinetic_damping); the stage time starts now."""
        self.drive = Drive(self.model, **drive)
        self.stage_t0 = self.state.t
        self.reset_element_health()

    def attach(self, *, force_terms=(), constraints=(), monitors=(), first: bool = False) -> None:
        """Attach objects of the step protocol (``explicit.protocol``), after those already attached (before
        them with ``first``); an object already attached stays where it is."""
        for objs, have, proto in ((force_terms, self.force_terms, ForceTerm),
                                  (constraints, self.constraints, Constraint), (monitors, self.monitors, Monitor)):
            new = [o for o in objs if not any(o is h for h in have)]
            for o in new:
                protocol.check(o, proto)
            have[:] = new + have if first else have + new

    # --- element health -------------------------------------------------------------------------
    def reset_element_health(self) -> None:
        """Start a new record of the smallest scaled corner Jacobian (``element_health``)."""
        self.min_corner_sj = np.inf
        self.min_corner_where = None  # (part, element, t, step)
        self.inverted_checks = 0  # checks that found an inverted corner (report mode)
        self.first_inverted = None

    def element_health_state(self) -> dict:
        """The running health record, JSON-serialisable (a checkpoint carries it across a resume)."""
        return {"min_sj": self.min_corner_sj if np.isfinite(self.min_corner_sj) else None,
                "where": list(self.min_corner_where) if self.min_corner_where else None,
                "inverted_checks": self.inverted_checks, "first_inverted": self.first_inverted}

    def restore_element_health(self, d: dict) -> None:
        self.min_corner_sj = np.inf if d["min_sj"] is None else float(d["min_sj"])
        self.min_corner_where = tuple(d["where"]) if d["where"] else None
        self.inverted_checks, self.first_inverted = int(d["inverted_checks"]), d["first_inverted"]

    def check_corners(self) -> None:
        """Corner-Jacobian check of every live hexahedron at x^n (``hex8_kernels.hex8_corner_check``).

        A checked corner with J_a <= 0 (or NaN) is an inverted element: SolverError naming the element,
        its part, the corner, the time and the step. The smallest scaled corner Jacobian is kept as a
        health number (distortion is reported, never fatal)."""
        s, m = self.state, self.model
        for bi, mask, out in self._corner:
            b = m.blocks[bi]
            hk.hex8_corner_check(b.conn, s.blocks[bi]["alive"], m.X, s.u, mask, hk.CORNER_NB, out)
            bad = out[:, hk.CC_BAD_ELEM]
            erode = self.erode_inverted.get(bi)
            while erode is not None and (bad >= 0).any() and np.isfinite(out[bad >= 0, hk.CC_BAD_SJ]).all() \
                    and erode(bad[bad >= 0].astype(np.int64)):
                # an erodible part: its inverted elements leave the mesh (erosion books mass and energy);
                # a NaN is never eroded away
                hk.hex8_corner_check(b.conn, s.blocks[bi]["alive"], m.X, s.u, mask, hk.CORNER_NB, out)
            if (bad >= 0).any():
                c = int(np.nonzero(bad >= 0)[0][0])
                el, a = int(out[c, hk.CC_BAD_ELEM]), int(out[c, hk.CC_BAD_CORNER])
                sj = out[c, hk.CC_BAD_SJ]
                what = "inverted element (J <= 0)" if np.isfinite(sj) else "NaN in the coordinates of"
                msg = (f"{what} in element {el} of part {b.part!r} (block {b.name!r}, nodes {b.conn[el].tolist()}; "
                       f"scaled corner Jacobian {sj:.3g} at local corner {a}, node {int(b.conn[el, a])}) "
                       f"at t = {s.t:.6g} s, step {s.step}")
                if self.stop_on_inverted:
                    raise SolverError(msg)
                self.inverted_checks += 1
                self.first_inverted = self.first_inverted or msg
            c = int(np.argmin(out[:, hk.CC_MIN_SJ]))
            if out[c, hk.CC_MIN_SJ] < self.min_corner_sj:
                self.min_corner_sj = float(out[c, hk.CC_MIN_SJ])
                self.min_corner_where = (b.part, int(out[c, hk.CC_MIN_ELEM]), float(s.t), int(s.step))

    def element_health(self) -> dict:
        """Distortion health number since the last reset: min over corners of J_a/(|e1||e2||e3|)."""
        if self.min_corner_where is None:
            return {}
        part, el, t, step = self.min_corner_where
        h = {"min_scaled_corner_jacobian": self.min_corner_sj, "min_corner_jacobian_part": part,
             "min_corner_jacobian_element": el, "min_corner_jacobian_time": t}
        if self.inverted_checks:
            h.update(inverted_corner_checks=self.inverted_checks, first_inverted=self.first_inverted)
        return h

    # --- the step -----------------------------------------------------------------------------
    def internal_forces(self) -> float:
        s = self.state
        m = self.model
        if self.corner_check_every and s.step % self.corner_check_every == 0:
            self.check_corners()
        nk.fill_zero(s.fint)
        dtc = np.inf
        e = s.energy
        ehg = 0.0
        for b, bs, lim in zip(m.blocks, s.blocks, self.limits_dt):
            b.compute(bs, m.X, s.u, s.v, s.buf, s.dt_prev, self.b1, self.b2)
            out = b.out
            codes = out[:, hk.OUT_ERR_CODE]
            if codes.any():
                c = int(np.nonzero(codes)[0][0])
                el = int(out[c, hk.OUT_ERR_ELEM])
                what = {hk.ERR_INVERTED: "inverted element (J <= 0)",
                        hk.ERR_NAN: "NaN or Inf (stress, displacement or velocity)",
                        hk.ERR_MATERIAL: "material update failed",
                        hk.ERR_OUTSIDE: "material point outside its grid"}[int(codes[c])]
                raise SolverError(f"{what} in element {el} of part {b.part!r} (block {b.name!r}, "
                                  f"nodes {b.conn[el].tolist()}) at t = {s.t:.6g} s, step {s.step}")
            self.gather_forces(b, bs)
            if lim:
                dtc = min(dtc, out[:, hk.OUT_DT].min())
            e.per_part_energy[b.name] += out[:, hk.OUT_WORK].sum()
            ehg += out[:, hk.OUT_EHG].sum()
            e.D_hg += out[:, hk.OUT_DHG].sum()
            e.D_bv += out[:, hk.OUT_DBV].sum()
        e.E_hg_stiff = ehg
        return dtc

    def gather_forces(self, b, bs: dict) -> None:
        """f_int[node] += sum of the block's element forces at that node (``node_kernels.gather_add``)."""
        nk.gather_add(b.nodes, b.ptr, b.idx_e, b.idx_a, bs["fe"], self.state.fint)

    def _apply_mass_scaling(self) -> None:
        ms = self.mass_scaling
        if ms is None:
            return
        if ms["interval"] == 0 and ms.get("done"):
            return
        if ms.get("done") and (self.state.step - ms["last"]) < ms["interval"]:
            return
        changed = False
        for bi in ms["blocks"]:
            if not self.limits_dt[bi]:
                continue
            b = self.model.blocks[bi]
            dte = self.state.blocks[bi]["dte"]
            phys = dte * np.sqrt(b.mass_scale)
            want = np.maximum(b.mass_scale, (ms["target_dt"] / (self.safety * phys)) ** 2)
            if np.any(want > b.mass_scale * (1 + 1e-12)):
                dte *= np.sqrt(want / b.mass_scale)
                b.mass_scale[:] = want
                changed = True
        if changed:
            self.mass[:] = self.model.lumped_mass()
        ms["done"], ms["last"] = True, self.state.step

    def nodal_kinetic_energy(self) -> float:
        """1/2 sum m v^2 of the nodes (translations) at the current velocities."""
        return 0.5 * float((self.mass[:, None] * self.state.v ** 2).sum())

    def update_limiting_blocks(self) -> None:
        """A solid block all of whose nodes' dofs are prescribed (a part made rigid, a fixed part) moves
        with its constraints: it does not limit the stable step and is not mass-scaled. Call after
        every change of the prescribed dofs (``stage_drive``)."""
        self.limits_dt = [b.cell_type != "hexahedron" or not bool((self.drive.u.map[np.unique(b.conn)] >= 0).all())
                          for b in self.model.blocks]

    def _dt_blocks(self) -> float:
        return min([float(bs["dte"].min()) for bs, lim in zip(self.state.blocks, self.limits_dt) if lim]
                   + [np.inf])

    def added_mass(self) -> dict[str, float]:
        return {b.name: float((b.element_mass() * (b.mass_scale - 1.0)).sum()) for b in self.model.blocks}

    def constraints_dt(self) -> float:
        """The smallest stable step the constraints ask for (e.g. a light rigid body on rubber:
        dt <= 2 sqrt(m/k)), before the safety factor; inf if none does."""
        dt = np.inf
        for con in self.constraints:
            dt = min(dt, con.stable_dt(self))
        return dt

    def stable_dt(self) -> float:
        return min(self._dt_blocks(), self.constraints_dt()) * self.safety

    def _kinetic_restart(self, dt: float) -> None:
        """Kinetic damping: restart the free dofs from rest at t^n after a peak of E_kin was detected.

        v^(n-1/2) := -dt_prev/2 a^n, so that the update gives v^(n+1/2) = dt/2 a^n (at rest at t^n).
        Zeroing v^(n-1/2) instead starts a full step from rest half a step earlier: a mode with
        omega dt > sqrt(2) then overshoots by |1 - (omega dt)^2| > 1 at every restart, and repeated
        restarts pump energy into it (the relaxation diverges). The kinetic energy the restart removes is
        booked in E_damp, and the work of the last interval, which the update evaluates with v^(n-1/2),
        is corrected to the velocity that actually moved the nodes."""
        s, e = self.state, self.state.energy
        free = self.drive.u.map < 0
        m = self.mass[:, None]
        fx = s.fext + m * self.drive.g_now
        a = np.divide(fx - s.fint, m, out=np.zeros_like(fx), where=m > 0)  # massless nodes are constrained
        v_old = s.v.copy()
        v_new = np.where(free, -0.5 * s.dt_prev * a, v_old)
        v_would = v_old + 0.5 * (s.dt_prev + dt) * a
        e.D_damp += 0.5 * float((m * (0.5 * (v_old + v_would)) ** 2 * free).sum())
        dv = (v_old - v_new) * (0.5 * s.dt_prev)
        e.W_ext += float((fx * dv).sum())
        e.W_int += float((s.fint * dv).sum())
        s.v[...] = v_new

    def external_forces(self) -> None:
        """f_ext at t^n from the drive (``Drive.external_forces``)."""
        self.drive.external_forces(self.model.X, self.state.u, self.state.fext)

    def central_difference(self, dt: float) -> None:
        """v^(n+1/2) = v^(n-1/2) + dt_avg M^-1 (f_ext - f_int) (+ damping), u^(n+1) = u^n + dt v^(n+1/2);
        the prescribed dofs take their velocities, their reactions go to R (``node_kernels``)."""
        s, d = self.state, self.drive
        nk.central_difference(self.mass, s.u, s.v, s.fint, s.fext, d.u.map, d.u.vel, d.g_now, d.alpha, s.dt_prev,
                              dt, s.R, self.node_out)

    def book_energies(self) -> None:
        """E_kin at t^(n+1/2), the external and internal work of the update, damping, the force terms'
        energy (contact work is not external work); kinetic damping's peak test."""
        s = self.state
        e = s.energy
        no = self.node_out
        ke = no[:, nk.OUT_KE].sum()
        for bi in self._extra_dofs:  # e.g. shell rotations
            ke += self.model.blocks[bi].extra_kinetic_energy(self, s.blocks[bi])
        e.W_ext += e.W_ext_pending + no[:, nk.OUT_WEXT_OLD].sum()
        e.W_ext_pending = no[:, nk.OUT_WEXT_NEW].sum()
        for term in self.force_terms:  # contact work is booked above but is not external work
            e.W_ext -= term.take_fext_work()
        e.W_int += e.W_int_pending + no[:, nk.OUT_WINT_OLD].sum()
        e.W_int_pending = no[:, nk.OUT_WINT_NEW].sum()
        e.D_damp += no[:, nk.OUT_DAMP].sum()
        e.E_kin = ke
        e.E_contact = sum(term.energy() for term in self.force_terms)
        if s.step == 0:
            e.E0 = e.E_kin + e.W_int
        if self.drive.kinetic_damping and ke < s.ke_prev:
            # kinetic-energy damping (Cundall): at a peak of E_kin, the free dofs restart from rest at
            # t^(n+1) (see _kinetic_restart, applied at the next update)
            s.kd_restart = True
            for bi in self._extra_dofs:  # e.g. shell rotations
                e.D_damp += self.model.blocks[bi].zero_extra_velocity(self, s.blocks[bi])
            ke = 0.0
        s.ke_prev = ke

    def profile_targets(self):
        """(object, method, label) of the step's components, for ``explicit.profile.StepProfile``."""
        yield self, "step", "step, rest (dt, amplitudes, prescribed velocities)"
        yield self, "internal_forces", "element forces: error codes, sums"
        yield self, "check_corners", "element health (corner check)"
        yield self, "_apply_mass_scaling", "mass scaling"
        yield self, "constraints_dt", "constraints' stable step"
        for bi, b in enumerate(self.model.blocks):
            yield b, "compute", f"element {b.name}"
            if bi in self._extra_dofs:
                yield b, "update_extra_dofs", f"element {b.name} (rotations update)"
            if bi in self._through_grid:
                yield b, "distribute_external", f"element {b.name} (external forces through the grid)"
        yield self, "gather_forces", "gather into f_int"
        yield self, "external_forces", "external forces, pressures, gravity"
        for term in self.force_terms:
            both = any(term is c for c in self.constraints)  # a tie: forces and a constraint
            yield term, "add_forces", component_label(term, "forces" if both else "")
        for con in self.constraints:
            both = any(con is t for t in self.force_terms)
            yield con, "apply", component_label(con, "constraint" if both else "")
        yield self, "central_difference", "central difference"
        yield self, "book_energies", "energies"
        for mon in self.monitors:
            yield mon, "after_step", component_label(mon, "monitor")

    def step(self, t_end: float = np.inf) -> float:
        s = self.state
        dtc = self.internal_forces()
        self._apply_mass_scaling()
        if self.mass_scaling is not None:
            dtc = self._dt_blocks()
        dtc = min(dtc, self.constraints_dt())
        dt = self.dt_fixed if self.dt_fixed is not None else min(self.safety * dtc, self.dt_max)
        if s.t + dt > t_end - 1e-3 * dt:  # the stage's last step: to t_end, and no sliver step after it
            dt = max(t_end - s.t, 0.0)  # (at most 0.1 % over the step, inside the safety factor)
        self.drive.evaluate_amplitudes(s.t - self.stage_t0, dt)
        self.external_forces()
        for term in self.force_terms:
            term.add_forces(self, dt)
        for bi in self._through_grid:  # material points: external forces through the grid
            self.model.blocks[bi].distribute_external(self, s.blocks[bi], dt)
        self.drive.fill_velocities()  # prescribed velocities at t^(n+1/2), then the constraints' own
        for con in self.constraints:
            con.apply(self, dt)
        if s.kd_restart:
            if self.drive.kinetic_damping:
                self._kinetic_restart(dt)
            s.kd_restart = False
        self.central_difference(dt)
        for bi in self._extra_dofs:  # e.g. shell rotations
            self.model.blocks[bi].update_extra_dofs(self, s.blocks[bi], dt)
        self.book_energies()
        # commit
        s.t += dt
        s.dt_prev = dt
        s.buf = 1 - s.buf
        s.step += 1
        for mon in self.monitors:
            mon.after_step(self)
        return dt
