"""Compressible isotropic hyperelasticity in deviatoric invariants (Abaqus Theory Manual 4.6.1):

    W = C10 (I1b - 3) + C20 (I1b - 3)^2 + C30 (I1b - 3)^3 + C01 (I2b - 3) + sum_i (J - 1)^(2i) / Di

with bbar = J^(-2/3) F F^T, I1b = tr bbar, I2b = (I1b^2 - tr bbar^2) / 2, and Cauchy stress

    sigma = (2/J) dev[(W1 + I1b W2) bbar - W2 bbar^2] + (dW/dJ) I.

Neo-Hookean (thesis Eqs. 3.4-3.8) keeps C10 and D1; Mooney-Rivlin (Eq. 3.9) adds C01; Yeoh keeps
C10, C20, C30 and D1..D3. One kernel serves all three; props = [rho0, C10, C01, C20, C30, 1/D1, 1/D2, 1/D3].
Wave speed from the initial moduli mu0 = 2 (C10 + C01), K0 = 2/D1 and the current density.
"""
from __future__ import annotations

import numpy as np
from numba import njit

from .base import Law, Param, non_negative, number, positive

NEO_HOOKEAN_ID, MOONEY_RIVLIN_ID, YEOH_ID = 1, 2, 3


@njit(cache=True, error_model="numpy")
def update(props, F0, F1, dt, h_old, h_new, sig, work):
    F = F1
    c10, c01, c20, c30 = props[1], props[2], props[3], props[4]
    k1, k2, k3 = props[5], props[6], props[7]
    J = (F[0, 0] * (F[1, 1] * F[2, 2] - F[1, 2] * F[2, 1])
         - F[0, 1] * (F[1, 0] * F[2, 2] - F[1, 2] * F[2, 0])
         + F[0, 2] * (F[1, 0] * F[2, 1] - F[1, 1] * F[2, 0]))
    cr = np.cbrt(J)
    s = 1.0 / (cr * cr)  # J^(-2/3)
    # bbar = J^-2/3 F F^T (Voigt)
    b0 = s * (F[0, 0] * F[0, 0] + F[0, 1] * F[0, 1] + F[0, 2] * F[0, 2])
    b1 = s * (F[1, 0] * F[1, 0] + F[1, 1] * F[1, 1] + F[1, 2] * F[1, 2])
    b2 = s * (F[2, 0] * F[2, 0] + F[2, 1] * F[2, 1] + F[2, 2] * F[2, 2])
    b3 = s * (F[0, 0] * F[1, 0] + F[0, 1] * F[1, 1] + F[0, 2] * F[1, 2])
    b4 = s * (F[1, 0] * F[2, 0] + F[1, 1] * F[2, 1] + F[1, 2] * F[2, 2])
    b5 = s * (F[0, 0] * F[2, 0] + F[0, 1] * F[2, 1] + F[0, 2] * F[2, 2])
    # bbar^2 (Voigt)
    q0 = b0 * b0 + b3 * b3 + b5 * b5
    q1 = b3 * b3 + b1 * b1 + b4 * b4
    q2 = b5 * b5 + b4 * b4 + b2 * b2
    q3 = b0 * b3 + b3 * b1 + b5 * b4
    q4 = b3 * b5 + b1 * b4 + b4 * b2
    q5 = b0 * b5 + b3 * b4 + b5 * b2
    i1 = b0 + b1 + b2
    x = i1 - 3.0
    w1 = c10 + 2.0 * c20 * x + 3.0 * c30 * x * x
    w2 = c01
    a = w1 + i1 * w2
    t0 = a * b0 - w2 * q0
    t1 = a * b1 - w2 * q1
    t2 = a * b2 - w2 * q2
    trt = (t0 + t1 + t2) / 3.0
    jm = J - 1.0
    jm2 = jm * jm
    dwdj = 2.0 * k1 * jm + 4.0 * k2 * jm2 * jm + 6.0 * k3 * jm2 * jm2 * jm
    f = 2.0 / J
    sig[0] = f * (t0 - trt) + dwdj
    sig[1] = f * (t1 - trt) + dwdj
    sig[2] = f * (t2 - trt) + dwdj
    sig[3] = f * (a * b3 - w2 * q3)
    sig[4] = f * (a * b4 - w2 * q4)
    sig[5] = f * (a * b5 - w2 * q5)
    mu0 = 2.0 * (c10 + c01)
    k0 = 2.0 * k1
    return np.sqrt((k0 + 4.0 * mu0 / 3.0) * J / props[0])


@njit(cache=True)
def energy(props, F):
    c10, c01, c20, c30 = props[1], props[2], props[3], props[4]
    k1, k2, k3 = props[5], props[6], props[7]
    J = np.linalg.det(F)
    bb = J ** (-2.0 / 3.0) * (F @ F.T)
    i1 = np.trace(bb)
    i2 = 0.5 * (i1 * i1 - np.trace(bb @ bb))
    x = i1 - 3.0
    jm2 = (J - 1.0) ** 2
    return (c10 * x + c20 * x * x + c30 * x ** 3 + c01 * (i2 - 3.0)
            + k1 * jm2 + k2 * jm2 ** 2 + k3 * jm2 ** 3)


def _inv(d) -> float:
    return 0.0 if d is None or d == 0 else 1.0 / float(d)


def _pack(p: dict) -> np.ndarray:
    return np.array([float(p["density"]), float(p.get("C10", 0.0)), float(p.get("C01", 0.0)),
                     float(p.get("C20", 0.0)), float(p.get("C30", 0.0)),
                     _inv(p.get("D1")), _inv(p.get("D2")), _inv(p.get("D3"))])


def _moduli(p: dict) -> tuple[float, float]:
    return 2.0 / float(p["D1"]), 2.0 * (float(p.get("C10", 0.0)) + float(p.get("C01", 0.0)))


# Thesis Table 3.2 (density kg/m^3, C10 Pa, C01 Pa, D1 1/Pa)
_TABLE_3_2 = {
    "belt": (1100.0, 1_010_300.0, 75_320.0, 4e-8),
    "side_wall": (890.0, 23_720.0, 297_650.0, 1e-7),
    "tread": (850.0, 406_962.0, 34_680.0, 3e-8),
    "rim_strip": (1100.0, 2_637_214.0, 50_053.5, 1.4804e-9),
}
_MR_PRESETS = {k: {"density": r, "C10": a, "C01": b, "D1": d} for k, (r, a, b, d) in _TABLE_3_2.items()}
# Neo-Hookean presets keep the initial shear modulus of each set: C10 = C10 + C01.
_NH_PRESETS = {k: {"density": r, "C10": a + b, "D1": d} for k, (r, a, b, d) in _TABLE_3_2.items()}

_rho = Param("reference density rho0 (kg/m^3)", check=positive)
_D1 = Param("volumetric compliance D1 = 2/K0 (1/Pa)", check=positive)
_Dk = Param("higher volumetric compliance (1/Pa), 0 for none", default=0.0, check=non_negative)

NEO_HOOKEAN = Law(
    name="neo_hookean", law_id=NEO_HOOKEAN_ID,
    params={"density": _rho, "C10": Param("C10 = mu0/2 (Pa)", check=positive), "D1": _D1},
    pack=_pack, moduli=_moduli, presets=_NH_PRESETS, energy=energy,
    description="compressible Neo-Hookean, W = C10 (I1b - 3) + (J - 1)^2 / D1 (thesis Eq. 3.4)",
)
MOONEY_RIVLIN = Law(
    name="mooney_rivlin", law_id=MOONEY_RIVLIN_ID,
    params={"density": _rho, "C10": Param("C10 (Pa)", check=number),
            "C01": Param("C01 (Pa)", check=number), "D1": _D1},
    pack=_pack, moduli=_moduli, presets=_MR_PRESETS, energy=energy,
    check=lambda p: None if p["C10"] + p["C01"] > 0 else
    f"C10 + C01 = {p['C10'] + p['C01']!r}: the initial shear modulus 2 (C10 + C01) must be > 0",
    description="compressible Mooney-Rivlin, W = C10 (I1b-3) + C01 (I2b-3) + (J-1)^2/D1 (thesis Eq. 3.9)",
)
YEOH = Law(
    name="yeoh", law_id=YEOH_ID,
    params={"density": _rho, "C10": Param("C10 (Pa)", check=positive),
            "C20": Param("C20 (Pa)", default=0.0, check=number),
            "C30": Param("C30 (Pa)", default=0.0, check=number),
            "D1": _D1, "D2": _Dk, "D3": _Dk},
    pack=_pack, moduli=_moduli, energy=energy,
    description="Yeoh, W = sum Ci0 (I1b-3)^i + sum (J-1)^(2i)/Di",
)

