"""Finite-strain viscoelasticity on the hyperelastic laws: a Prony series on the isochoric stress
(Simo 1987, Comput. Methods Appl. Mech. Eng. 60, 153-173; the Abaqus form, Theory Manual 4.8.2).

The given law (C10, C01, ... : the instantaneous response) gives the isochoric second Piola-Kirchhoff
stress S0_iso = F^-1 (J sigma0_dev) F^-T; with up to three terms (g_i, tau_i), sum g_i < 1,

    S = S0_vol + (1 - sum g_i) S0_iso + sum_i h_i,
    h_i^(n+1) = exp(-dt/tau_i) h_i^n + g_i (1 - exp(-dt/tau_i)) / (dt/tau_i) (S0_iso^(n+1) - S0_iso^n),

exact for S0_iso linear in time over the step; sigma = S0_vol part + (1/J) F (S - S0_vol) F^T. Small
strain relaxation modulus G(t) = G0 (1 - sum g_i (1 - exp(-t/tau_i))). The laws ``<law>_prony`` are the
rubber laws plus the keys ``prony_g``, ``prony_tau_s`` (term 1), ``prony_g2``, ``prony_tau2_s``,
``prony_g3``, ``prony_tau3_s`` (g = 0: no term); history per point: h_1..h_3 (Voigt 6 each) and
S0_iso^n (6), 24 floats. A separate law because the per-point history of a block is fixed by its law
(model.ElementBlock): the elastic laws keep no history and no stored F. Shell sections use it too (their
thickness points keep the history; elements/shell4.py). The wave speed is the instantaneous one
(unchanged).
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from . import hyperelastic as he
from .base import Law, Param

NTERMS = 3
NBASE = 8  #: props of the elastic law (hyperelastic._pack)
ID_OFFSET = 5  #: law id = elastic law id + 5 (6, 7, 8)
HISTORY = tuple(f"prony_h{i + 1}_{c}" for i in range(NTERMS) for c in ("11", "22", "33", "12", "23", "13")) + \
    tuple(f"prony_s0_{c}" for c in ("11", "22", "33", "12", "23", "13"))
KEYS = (("prony_g", "prony_tau_s"), ("prony_g2", "prony_tau2_s"), ("prony_g3", "prony_tau3_s"))
_VI = ((0, 3, 5), (3, 1, 4), (5, 4, 2))  # Voigt index of (i, j)


@njit(cache=True, error_model="numpy")
def update(props, F0, F1, dt, h_old, h_new, sig, work):
    c = he.update(props, F0, F1, dt, h_old, h_new, sig, work)
    gsum = props[NBASE] + props[NBASE + 2] + props[NBASE + 4]
    if gsum == 0.0:  # no series: the elastic law, bitwise
        return c
    F = F1
    J = (F[0, 0] * (F[1, 1] * F[2, 2] - F[1, 2] * F[2, 1])
         - F[0, 1] * (F[1, 0] * F[2, 2] - F[1, 2] * F[2, 0])
         + F[0, 2] * (F[1, 0] * F[2, 1] - F[1, 1] * F[2, 0]))
    r = 1.0 / J
    Fi = work[0:9]  # F^-1, row major
    Fi[0] = (F[1, 1] * F[2, 2] - F[1, 2] * F[2, 1]) * r
    Fi[1] = (F[0, 2] * F[2, 1] - F[0, 1] * F[2, 2]) * r
    Fi[2] = (F[0, 1] * F[1, 2] - F[0, 2] * F[1, 1]) * r
    Fi[3] = (F[1, 2] * F[2, 0] - F[1, 0] * F[2, 2]) * r
    Fi[4] = (F[0, 0] * F[2, 2] - F[0, 2] * F[2, 0]) * r
    Fi[5] = (F[0, 2] * F[1, 0] - F[0, 0] * F[1, 2]) * r
    Fi[6] = (F[1, 0] * F[2, 1] - F[1, 1] * F[2, 0]) * r
    Fi[7] = (F[0, 1] * F[2, 0] - F[0, 0] * F[2, 1]) * r
    Fi[8] = (F[0, 0] * F[1, 1] - F[0, 1] * F[1, 0]) * r
    p = (sig[0] + sig[1] + sig[2]) / 3.0
    T = work[9:18]  # Kirchhoff deviator J sigma_dev, full 3x3
    for i in range(3):
        for j in range(3):
            T[3 * i + j] = J * (sig[_VI[i][j]] - (p if i == j else 0.0))
    S = work[18:24]  # S0_iso = F^-1 T F^-T (Voigt)
    for v in range(6):
        a, b = (0, 1, 2, 0, 1, 0)[v], (0, 1, 2, 1, 2, 2)[v]
        acc = 0.0
        for k in range(3):
            for m in range(3):
                acc += Fi[3 * a + k] * T[3 * k + m] * Fi[3 * b + m]
        S[v] = acc
    Q = work[24:30]  # sum h_i - gsum S0_iso: the viscous part of S
    for v in range(6):
        Q[v] = -gsum * S[v]
    for i in range(NTERMS):
        g = props[NBASE + 2 * i]
        if g == 0.0:
            for v in range(6):
                h_new[6 * i + v] = 0.0
            continue
        x = dt / props[NBASE + 2 * i + 1]
        e = math.exp(-x)
        fac = (1.0 - e) / x if x > 1e-8 else 1.0 - 0.5 * x
        for v in range(6):
            hv = e * h_old[6 * i + v] + g * fac * (S[v] - h_old[6 * NTERMS + v])
            h_new[6 * i + v] = hv
            Q[v] += hv
    for v in range(6):
        h_new[6 * NTERMS + v] = S[v]
    # sigma += (1/J) F Q F^T
    for v in range(6):
        a, b = (0, 1, 2, 0, 1, 0)[v], (0, 1, 2, 1, 2, 2)[v]
        acc = 0.0
        for k in range(3):
            for m in range(3):
                acc += F[a, k] * Q[_VI[k][m]] * F[b, m]
        sig[v] += acc * r
    return c


def _pack(p: dict) -> np.ndarray:
    terms = []
    for g, t in KEYS:
        terms += [float(p[g]), float(p[t]) if float(p[g]) > 0.0 else 1.0]
    return np.concatenate([he._pack(p), np.array(terms)])


def _check_series(base_check):
    def check(p: dict):
        if base_check is not None:
            msg = base_check(p)
            if msg:
                return msg
        for g, t in KEYS:
            if p[g] > 0.0 and not p[t] > 0.0:
                return f"{t} = {p[t]!r}: the relaxation time of a term with {g} = {p[g]!r} > 0 must be > 0"
        s = sum(p[g] for g, _ in KEYS)
        if not s < 1.0:
            return (f"prony_g + prony_g2 + prony_g3 = {s!r}: the relaxation fractions must sum to < 1 "
                    "(the long-term modulus (1 - sum g) G0 > 0)")
        return None
    return check


def _g(v):
    return None if isinstance(v, (int, float)) and not isinstance(v, bool) and 0.0 <= v < 1.0 else \
        "a relaxation fraction must lie in [0, 1)"


def _tau(v):
    return None if isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) and v >= 0.0 \
        else "a relaxation time must be a number >= 0 (s)"


def _twin(law: Law) -> Law:
    params = dict(law.params)
    for i, (g, t) in enumerate(KEYS):
        params[g] = Param(f"Prony term {i + 1}: relaxation fraction g (0 = none)", default=0.0, check=_g)
        params[t] = Param(f"Prony term {i + 1}: relaxation time tau (s)", default=0.0, check=_tau)
    return Law(name=f"{law.name}_prony", law_id=law.law_id + ID_OFFSET, params=params, pack=_pack,
               moduli=law.moduli, history=HISTORY, presets=law.presets, check=_check_series(law.check),
               description=f"{law.description}, with a Prony series on the isochoric stress (Simo 1987)")


NEO_HOOKEAN_PRONY = _twin(he.NEO_HOOKEAN)
MOONEY_RIVLIN_PRONY = _twin(he.MOONEY_RIVLIN)
YEOH_PRONY = _twin(he.YEOH)
RUBBER_LAWS = ("neo_hookean", "mooney_rivlin", "yeoh")  #: the elastic laws that have a Prony twin
