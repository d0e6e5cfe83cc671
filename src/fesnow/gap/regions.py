"""Regions of a measured curve (docs/gap.md, "Where"): the slip bands of a tire curve, the phases of a
tread-block drag, ``compaction`` along a plate's pressure and ``value`` for single values. Pure functions."""
from __future__ import annotations

import numpy as np

#: slip bands (upper edges; slip = 1 - V/(omega r_e) convention of docs/tire_on_snow.md, braking < 0)
SLIP_BANDS = (
    ("locked", -0.9), ("post-peak braking", -0.3), ("peak braking", -0.1), ("linear braking", -0.02),
    ("free rolling", 0.02), ("linear driving", 0.1), ("peak driving", 0.3), ("post-peak driving", 0.9),
    ("spinning", np.inf),
)
#: tread-block drag: the onset (block sinking in and building the bulge) and the steady drag
ONSET_FRACTION = 0.35


def slip_band(s: float) -> str:
    for name, hi in SLIP_BANDS:
        if s < hi:
            return name
    return SLIP_BANDS[-1][0]


def regions(x_name: list[str], x: np.ndarray) -> list[str]:
    """The region of every point: a slip band, ``onset``/``steady`` along a drag (fraction of the largest
    measured displacement or slip speed), ``loading`` against the load, ``compaction`` against the contact
    pressure, ``value`` for single values."""
    x = np.asarray(x, float)
    out = []
    xmax = {}
    for n, v in zip(x_name, x):
        xmax[n] = max(xmax.get(n, 0.0), abs(v))
    for n, v in zip(x_name, x):
        if n == "slip":
            out.append(slip_band(v))
        elif n in ("displacement_m", "slip_speed_mps"):
            out.append("onset" if abs(v) <= ONSET_FRACTION * xmax[n] else "steady")
        elif n == "load_N":
            out.append("loading")
        elif n == "contact_pressure_pa":
            out.append("compaction")
        else:
            out.append("value")
    return out


def condition_label(cond: dict) -> str:
    """A short label of a condition group, e.g. ``load_N=20,speed_mps=1``."""
    return ",".join(f"{k}={v:g}" if isinstance(v, float) else f"{k}={v}" for k, v in cond.items())
