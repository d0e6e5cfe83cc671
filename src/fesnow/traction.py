"""Slip ratio and the wheel force channels from a run's contact data (docs/tire_on_snow.md, "Channels").

Conventions
-----------
* Wheel frame: x along travel, y the axle, z up; a positive omega (about +y) rolls the wheel forward.
  Contact forces are those of the **ground on the tire**, in the wheel frame (pass ``rotation``, the
  3x3 matrix whose rows are the wheel axes in global coordinates, when the global frame differs).
* Slip ratio on -1..1: ``s = (omega r_e - V) / max(|omega r_e|, |V|)`` (0 when both vanish): -1 locked
  wheel (skid), +1 spinning, 0 free rolling. For V >= 0 this is thesis Eq. 3.22 with the skid branch
  negative, (omega r_e - V)/V when omega r_e <= V, and Eq. 3.23, (omega r_e - V)/(omega r_e), when
  omega r_e >= V.
* Channels (the terramechanics definitions, Wong, *Theory of Ground Vehicles*, ch. 4; thesis Eqs.
  3.17-3.21 with sigma radial and tau circumferential to the wheel):

  - ``M_c = sum (x_r f_z - z_r f_x)``: the moment of all ground contact forces about the axle, positive
    in the sense of positive omega (driving); ``My_Nm = M_c``;
  - gross traction (tractive effort) ``H = M_c / r_e`` (column ``Fx_N``): it counts the push of snow on
    stud faces, block edges and groove walls, which are facet-normal forces, so H/Fz is not capped by mu;
  - drawbar pull ``DP = sum f_x`` of all ground forces; rolling (motion) resistance ``RR = H - DP``;
    ``Fz = sum f_z`` (positive when the ground carries the wheel); coefficients are divided by Fz;
  - beside them: ``Fx_friction_N = sum f_t,x`` (the friction part alone, bounded by mu sum|f_n|),
    ``normal_abs_N = sum |f_n|``, the axle torque ``axle_torque_Nm`` (the drive's reaction), and the checks.

  In steady free rolling (torque free, omega constant) M_c = 0, so H = 0 and RR = -DP.
* Forces are **interval averages**: the impulse of the contact forces over the sampling interval divided
  by its length (:class:`ContactImpulse`), not a snapshot of the last step, so penalty chatter does not
  alias into the curves. V and omega are averaged the same way.
* Check columns, each equal to the channel it checks when the ground is the only other load on the wheel:
  ``axle_check_N = dP_x/dt - axle_force_x`` (the wheel's momentum rate minus the axle's x force) equals
  ``DP_N``; ``axle_check_My_Nm = axle_torque - dL_y/dt`` (L the wheel's angular momentum about the axle)
  equals ``My_Nm``. In a fast sweep the tire's own inertia (m a, I omega_dot) is of the order of the
  traction, so neither the raw axle reaction nor the axle torque is the traction.
* Contact area: the area where the contact pressure exceeds 1 kPa (nodal areas of slave nodes).
* Sinkage: undisturbed snow surface height minus the lowest tire point (``tire_z_min``); or, failing
  that, from the wheel centre, ``z_surface - (z_centre - r_ref)`` with ``r_ref`` the centre height
  above a rigid road at the same load (loaded radius). Both are written when both can be formed.

The first columns of every row are exactly :data:`TRACTION_COLUMNS`, then ``axle_check_N``, then the
fixed optional columns :data:`OPTIONAL_COLUMNS` (NaN when they cannot be formed), then extras (per
ground pair: ``<pair>_Fx_N``, ``<pair>_Fz_N``, ``<pair>_H_N``).
"""
from __future__ import annotations

import math
import warnings
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np

__all__ = [
    "TRACTION_COLUMNS", "OPTIONAL_COLUMNS", "CONTACT_PRESSURE_THRESHOLD_PA", "Resultants", "slip_ratio",
    "contact_resultants", "contact_area", "traction_row", "effective_rolling_radius", "window_trend",
    "FootprintAccumulator", "TractionRecorder",
]

TRACTION_COLUMNS = ("time_s", "slip", "V_mps", "omega_radps", "r_e_m", "Fx_N", "Fz_N", "DP_N", "RR_N",
                    "My_Nm", "sinkage_m", "contact_area_m2", "Fx_Fz", "DP_Fz", "RR_Fz")
OPTIONAL_COLUMNS = ("Fx_friction_N", "Fx_friction_Fz", "normal_abs_N", "axle_torque_Nm", "axle_check_My_Nm",
                    "sinkage_centre_m")
CONTACT_PRESSURE_THRESHOLD_PA = 1.0e3
NAN = float("nan")


@dataclass(frozen=True)
class Resultants:
    """Ground forces on the tire, wheel frame: total force ``F`` (3,), its friction part ``F_friction``
    (3,), the moment ``M_c`` about the axle (positive driving) and ``normal_abs`` = sum |f_n|."""

    F: np.ndarray
    F_friction: np.ndarray
    M_c: float
    normal_abs: float


def slip_ratio(V, omega, r_e):
    """Slip ratio s = (omega r_e - V) / max(|omega r_e|, |V|) on -1..1 (0 where both are 0);
    scalars or arrays."""
    V = np.asarray(V, float)
    w = np.asarray(omega, float) * np.asarray(r_e, float)
    den = np.maximum(np.abs(w), np.abs(V))
    with np.errstate(invalid="ignore", divide="ignore"):
        s = np.where(den > 0, (w - V) / np.where(den > 0, den, 1.0), 0.0)
    return float(s) if s.ndim == 0 else s


def _rot(a, rotation):
    a = np.asarray(a, float)
    return a if rotation is None else a @ np.asarray(rotation, float).T


def _div(a, b):
    return a / b if (b != 0 and math.isfinite(b)) else NAN


def contact_resultants(positions, f_normal, f_tangential, wheel_centre, rotation=None) -> Resultants:
    """Resultants of per-node ground forces on the tire: ``positions`` (n, 3) of the points where the forces
    act, their normal and tangential (friction) parts (n, 3), the wheel centre (3,); global coordinates,
    turned into the wheel frame by ``rotation``. M_c = -sum((x - c) x f)_y = sum(x_r f_z - z_r f_x)."""
    fn = _rot(np.asarray(f_normal, float).reshape(-1, 3), rotation)
    ft = _rot(np.zeros_like(fn) if f_tangential is None else np.asarray(f_tangential, float).reshape(-1, 3),
              rotation)
    r = _rot(np.asarray(positions, float).reshape(-1, 3) - np.asarray(wheel_centre, float), rotation)
    f = fn + ft
    M_c = float((r[:, 0] * f[:, 2] - r[:, 2] * f[:, 0]).sum())
    return Resultants(f.sum(axis=0), ft.sum(axis=0), M_c, float(np.linalg.norm(fn, axis=1).sum()))


def contact_area(nodal_area, pressure, threshold_pa: float = CONTACT_PRESSURE_THRESHOLD_PA) -> float:
    """Sum of the nodal areas whose contact pressure exceeds ``threshold_pa``."""
    A = np.asarray(nodal_area, float).reshape(-1)
    return float(A[np.asarray(pressure, float).reshape(-1) > threshold_pa].sum())


def traction_row(time_s: float, res: Resultants, *, V: float, omega: float, r_e: float,
                 contact_area_m2: float = NAN, axle_torque_Nm: float | None = None,
                 z_surface: float | None = None, tire_z_min: float | None = None,
                 wheel_centre_z: float | None = None, r_ref: float | None = None,
                 axle_force=None, momentum_rate=None, angular_momentum_rate: float | None = None,
                 extras: Mapping[str, float] | None = None) -> dict[str, float]:
    """One row of the traction channels from the ground-force resultants ``res`` (wheel frame; interval
    averages in a run).

    V, omega, r_e: wheel-centre speed along x, angular velocity about +y, effective rolling radius.
    axle_torque_Nm: torque the axle drive applies to the wheel about +y. z_surface, tire_z_min,
    wheel_centre_z, r_ref: undisturbed snow surface height, lowest tire point, centre height and loaded
    radius (sinkage). axle_force (3,), momentum_rate (3,), angular_momentum_rate (about +y): the checks.
    extras: further columns appended after the fixed ones.
    """
    F, Ff = np.asarray(res.F, float), np.asarray(res.F_friction, float)
    DP, Fz = float(F[0]), float(F[2])
    H = _div(res.M_c, r_e)
    RR = H - DP
    sink_low = sink_centre = NAN
    if z_surface is not None and tire_z_min is not None:
        sink_low = float(z_surface) - float(tire_z_min)
    if z_surface is not None and wheel_centre_z is not None and r_ref is not None:
        sink_centre = float(z_surface) - (float(wheel_centre_z) - float(r_ref))
    sinkage = sink_low if math.isfinite(sink_low) else sink_centre
    check = NAN
    if momentum_rate is not None and axle_force is not None:
        check = float(np.asarray(momentum_rate, float)[0] - np.asarray(axle_force, float)[0])
    torque = NAN if axle_torque_Nm is None else float(axle_torque_Nm)
    check_my = (torque - float(angular_momentum_rate)
                if angular_momentum_rate is not None and math.isfinite(torque) else NAN)
    row = {"time_s": float(time_s), "slip": slip_ratio(V, omega, r_e), "V_mps": float(V),
           "omega_radps": float(omega), "r_e_m": float(r_e), "Fx_N": H, "Fz_N": Fz, "DP_N": DP,
           "RR_N": RR, "My_Nm": float(res.M_c), "sinkage_m": sinkage, "contact_area_m2": float(contact_area_m2),
           "Fx_Fz": _div(H, Fz), "DP_Fz": _div(DP, Fz), "RR_Fz": _div(RR, Fz), "axle_check_N": check,
           "Fx_friction_N": float(Ff[0]), "Fx_friction_Fz": _div(float(Ff[0]), Fz),
           "normal_abs_N": float(res.normal_abs), "axle_torque_Nm": torque, "axle_check_My_Nm": check_my,
           "sinkage_centre_m": sink_centre}
    if extras:
        for k, v in extras.items():
            if k in row:
                raise KeyError(f"extra column {k!r} clashes with a traction column")
            row[k] = float(v)
    return row


def window_trend(t: np.ndarray, y: np.ndarray) -> float | None:
    """The change of ``y`` over a measuring window: the slope of its least-squares straight line times
    the window's length (None with fewer than 3 finite samples or no time span)."""
    t, y = np.asarray(t, float), np.asarray(y, float)
    ok = np.isfinite(t) & np.isfinite(y)
    if ok.sum() < 3 or np.ptp(t[ok]) <= 0:
        return None
    return float(np.polyfit(t[ok], y[ok], 1)[0] * np.ptp(t[ok]))


def effective_rolling_radius(history: Mapping[str, np.ndarray], window: tuple[float, float] | None = None,
                             *, time_key: str | None = None, V_key: str = "V_mps",
                             omega_key: str = "omega_radps", tol: float = 0.02,
                             return_details: bool = False):
    """Effective rolling radius r_e = V / omega of a torque-free free-rolling stage: the ratio of the
    time-averaged V and omega over a steady ``window`` (t0, t1) (default: the second half of the
    record). Warns when V/omega varies by more than ``tol`` (relative) over the window (not steady).
    ``return_details`` returns a dict (r_e_m, t0, t1, n, spread, steady) instead of the float."""
    tk = time_key or ("time_s" if "time_s" in history else "time")
    t = np.asarray(history[tk], float)
    V = np.asarray(history[V_key], float)
    w = np.asarray(history[omega_key], float)
    if t.size < 2:
        raise ValueError("effective_rolling_radius: need at least two samples")
    t0, t1 = window if window is not None else (t[0] + 0.5 * (t[-1] - t[0]), t[-1])
    sel = (t >= t0 - 1e-15) & (t <= t1 + 1e-15)
    if sel.sum() < 2:
        raise ValueError(f"effective_rolling_radius: fewer than two samples in the window {t0}..{t1}")
    ts, Vs, ws = t[sel], V[sel], w[sel]
    Vm = np.trapezoid(Vs, ts) / (ts[-1] - ts[0])
    wm = np.trapezoid(ws, ts) / (ts[-1] - ts[0])
    if not abs(wm) > 0:
        raise ValueError("effective_rolling_radius: omega is zero over the window (not rolling)")
    r_e = float(Vm / wm)
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = Vs / ws
    finite = np.isfinite(ratio)
    spread = float((ratio[finite].max() - ratio[finite].min()) / abs(r_e)) if finite.any() else math.inf
    steady = spread <= tol
    if not steady:
        warnings.warn(f"effective_rolling_radius: V/omega varies by {spread:.1%} over the window "
                      f"{t0:.4g}..{t1:.4g} s (tolerance {tol:.1%}): the free rolling is not steady",
                      stacklevel=2)
    if return_details:
        return {"r_e_m": r_e, "t0": float(ts[0]), "t1": float(ts[-1]), "n": int(sel.sum()),
                "spread": spread, "steady": bool(steady)}
    return r_e


class FootprintAccumulator:
    """Time-averaged footprint in the wheel frame: contact pressure and shear maps on a grid over
    the patch.

    The grid spans ``x_range`` (along travel) x ``y_range`` (lateral), relative to the wheel centre,
    with ``nx`` x ``ny`` cells. Each :meth:`add` deposits the nodal contact forces of one output step
    (nearest cell) with weight ``dt``; the maps are force per cell area averaged over the accumulated
    time, so sum(map) x cell area is the time-averaged force: ``pressure_pa`` from the normal forces'
    magnitudes (compression positive), ``shear_x_pa``/``shear_y_pa`` from the tangential forces' x/y
    (ground on tire, wheel frame), ``contact_fraction`` the fraction of time a cell's pressure
    exceeded the threshold. Forces of nodes outside the grid are summed in ``outside_force_N`` (time
    average), so a clipped patch is visible.
    """

    def __init__(self, x_range=(-0.2, 0.2), y_range=(-0.12, 0.12), nx: int = 80, ny: int = 48,
                 threshold_pa: float = CONTACT_PRESSURE_THRESHOLD_PA):
        self.x_edges = np.linspace(x_range[0], x_range[1], nx + 1)
        self.y_edges = np.linspace(y_range[0], y_range[1], ny + 1)
        self.nx, self.ny = nx, ny
        self.cell_area = (self.x_edges[1] - self.x_edges[0]) * (self.y_edges[1] - self.y_edges[0])
        self.threshold_pa = threshold_pa
        self._fn = np.zeros((nx, ny))
        self._fx = np.zeros((nx, ny))
        self._fy = np.zeros((nx, ny))
        self._tc = np.zeros((nx, ny))
        self.total_time = 0.0
        self.n_samples = 0
        self._outside = 0.0

    def add(self, dt: float, positions, wheel_centre, f_normal, f_tangential=None, rotation=None) -> None:
        """Deposit one step: slave node positions (n, 3), wheel-centre position (3,), the nodal normal
        and tangential contact forces (n, 3) of the ground on the tire, global unless ``rotation``."""
        dt = float(dt)
        if dt <= 0:
            raise ValueError("FootprintAccumulator.add: dt must be positive")
        x = _rot(np.asarray(positions, float) - np.asarray(wheel_centre, float), rotation)
        fn = np.linalg.norm(np.asarray(f_normal, float), axis=1)
        ft = _rot(np.asarray(f_tangential, float), rotation) if f_tangential is not None else np.zeros((len(x), 3))
        i = np.floor((x[:, 0] - self.x_edges[0]) / (self.x_edges[1] - self.x_edges[0])).astype(np.int64)
        j = np.floor((x[:, 1] - self.y_edges[0]) / (self.y_edges[1] - self.y_edges[0])).astype(np.int64)
        inside = (i >= 0) & (i < self.nx) & (j >= 0) & (j < self.ny)
        self._outside += dt * float(fn[~inside].sum())
        i, j = i[inside], j[inside]
        step = np.zeros((self.nx, self.ny))
        np.add.at(step, (i, j), fn[inside])
        self._fn += dt * step
        np.add.at(self._fx, (i, j), dt * ft[inside, 0])
        np.add.at(self._fy, (i, j), dt * ft[inside, 1])
        self._tc += dt * (step / self.cell_area > self.threshold_pa)
        self.total_time += dt
        self.n_samples += 1

    def result(self) -> dict[str, np.ndarray]:
        T = max(self.total_time, 1e-300)
        k = 1.0 / (T * self.cell_area)
        return {"x_edges": self.x_edges.copy(), "y_edges": self.y_edges.copy(),
                "pressure_pa": self._fn * k, "shear_x_pa": self._fx * k, "shear_y_pa": self._fy * k,
                "contact_fraction": self._tc / T, "total_time_s": np.float64(self.total_time),
                "n_samples": np.int64(self.n_samples), "outside_force_N": np.float64(self._outside / T),
                "threshold_pa": np.float64(self.threshold_pa)}

    def save(self, path: str | Path) -> Path:
        """Write :meth:`result` as ``.npz`` (atomically); the report reads ``footprint.npz``."""
        from fesnow.io.atomic import atomic_path
        p = Path(path)
        with atomic_path(p) as tmp:
            with open(tmp, "wb") as f:
                np.savez(f, **self.result())
        return p

    @staticmethod
    def load(path: str | Path) -> dict[str, np.ndarray]:
        with np.load(path) as z:
            return {k: z[k] for k in z.files}


class TractionRecorder:
    """Rows of :func:`traction_row` into ``<dir>/traction.csv`` and ``traction.h5`` (through
    :class:`fesnow.io.history.HistoryWriter`, time column ``time_s``)."""

    def __init__(self, stage_dir: str | Path, *, mode: str = "w", flush_every: int | None = 50):
        from fesnow.io.history import HistoryWriter
        d = Path(stage_dir)
        d.mkdir(parents=True, exist_ok=True)
        self.writer = HistoryWriter(d / "traction.h5", d / "traction.csv", time_key="time_s", mode=mode,
                                    flush_every=flush_every)

    def add(self, row: Mapping[str, float]) -> None:
        self.writer.append(dict(row))

    def close(self) -> None:
        self.writer.close()
