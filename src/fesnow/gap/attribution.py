"""Which cause explains a gap (pure functions; docs/gap.md, "Which").

Each candidate is a linear model of the residual r = measured - base model, r ~ J theta, with columns J
(signatures) from solver runs: a registry effect's column is (model with the effect at its reference
strength - base model), recalibration's columns the responses to each calibration parameter moved, the
numerical column the refinement runs' difference, measurement columns a slip-axis shift (dm/dx), a gain
and an offset, and ``unexplained`` a free discrepancy per channel x region cell (Kennedy & O'Hagan 2001).
Every candidate but ``none`` includes the recalibration columns (strengths fitted together with the
parameters; Brynjarsdottir & O'Hagan 2014 on the confounding this avoids). Bounded weighted least
squares (scipy.optimize.lsq_linear); evidence by BIC = chi^2/c + k ln n (Schwarz 1978; c the
overdispersion, :func:`dispersion`) turned into probabilities exp(-BIC/2) normalized
(scipy.special.softmax); near-collinear signatures (|cos| of the
weighted columns, after projecting out recalibration, above :data:`COLLINEAR`) are indistinguishable.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import linalg, optimize, special, stats

COLLINEAR = 0.95


@dataclass
class Candidate:
    """r ~ J theta + Q theta[:q]^2 + f(theta): signature columns J; for the first q parameters
    (recalibration, from central differences) their second-order terms Q; and an optional nonlinear part
    f(theta, rows) (the measurement model's shift of the x axis, evaluated on the model's own curves)."""

    name: str
    J: np.ndarray  # (n, k) signature columns
    lo: np.ndarray  # bounds of theta
    hi: np.ndarray
    params: list[str]  # names of the columns
    Q: np.ndarray | None = None  # (n, q) second-order coefficients of the first q parameters
    f: object = None  # callable (theta, row indices) -> (len(rows),) or None
    idx: np.ndarray | None = None  # the rows of the full data this candidate holds (subset)
    starts: tuple = ()  # extra starting points of a nonlinear fit: ({parameter index: value}, ...)

    def _rows(self, rows):
        base = np.arange(self.J.shape[0]) if rows is None else np.arange(self.J.shape[0])[rows]
        return base

    def predict(self, theta: np.ndarray, rows=None) -> np.ndarray:
        J = self.J if rows is None else self.J[rows]
        out = J @ theta
        if self.Q is not None and self.Q.shape[1]:
            Q = self.Q if rows is None else self.Q[rows]
            out = out + Q @ (theta[:Q.shape[1]] ** 2)
        if self.f is not None:
            local = self._rows(rows)
            full = local if self.idx is None else self.idx[local]
            out = out + self.f(theta, full)
        return out

    def subset(self, rows) -> "Candidate":
        local = np.arange(self.J.shape[0])[rows]
        idx = local if self.idx is None else self.idx[local]
        return Candidate(self.name, self.J[rows], self.lo, self.hi, self.params,
                         None if self.Q is None else self.Q[rows], self.f, idx, self.starts)


@dataclass
class Fit:
    name: str
    theta: np.ndarray
    cov: np.ndarray
    chi2: float
    k: int
    n: int
    params: list[str]

    @property
    def p_value(self) -> float:
        """Goodness of fit: P(chi^2_{n-k} >= chi2)."""
        return float(stats.chi2.sf(self.chi2, max(self.n - self.k, 1)))


def fit(c: Candidate, r: np.ndarray, w: np.ndarray) -> Fit:
    """Bounded weighted least squares of r ~ J theta (+ Q theta_q^2) with weights w = 1/sigma: linear
    (scipy.optimize.lsq_linear) and, with second-order terms, refined by scipy.optimize.least_squares
    from the linear solution; the covariance is (A^T A)^-1 of the weighted Jacobian at the solution."""
    n = len(r)
    if c.J.shape[1] == 0:
        return Fit(c.name, np.zeros(0), np.zeros((0, 0)), float(np.sum((r * w) ** 2)), 0, n, [])
    A = c.J * w[:, None]
    b = r * w
    th = optimize.lsq_linear(A, b, bounds=(c.lo, c.hi), method="bvls").x
    if c.f is not None:  # nonlinear: trust-region least squares from the linear solution, numerical Jacobian
        lo = np.where(np.isfinite(c.lo), c.lo, -np.inf)
        hi = np.where(np.isfinite(c.hi), c.hi, np.inf)
        best = None
        for st in ({},) + tuple(c.starts):  # multi-start: the shift's misfit has local minima
            x0 = np.clip(th, lo, hi)
            for i, v in st.items():
                x0[i] = v
            sol = optimize.least_squares(lambda t: (c.predict(t) - r) * w, x0, bounds=(lo, hi), method="trf",
                                         x_scale="jac")
            if best is None or sol.cost < best.cost:
                best = sol
        sol = best
        th = sol.x
        A = sol.jac
    elif c.Q is not None and c.Q.shape[1]:
        q = c.Q.shape[1]

        def res(t):
            return (c.predict(t) - r) * w

        def jac(t):
            Jt = c.J.copy()
            Jt[:, :q] += 2.0 * c.Q * t[:q]
            return Jt * w[:, None]
        lo = np.where(np.isfinite(c.lo), c.lo, -np.inf)
        hi = np.where(np.isfinite(c.hi), c.hi, np.inf)
        x0 = np.clip(th, lo, hi)
        sol = optimize.least_squares(res, x0, jac=jac, bounds=(lo, hi), method="trf")
        th = sol.x
        A = jac(th)
    chi2 = float(np.sum(((c.predict(th) - r) * w) ** 2))
    cov = linalg.pinv(A.T @ A)
    return Fit(c.name, th, cov, chi2, A.shape[1], n, list(c.params))


def dispersion(fits: list[Fit], general: str = "unexplained") -> float:
    """Overdispersion c = chi^2 / (n - k) of the most general candidate (at least 1): the residual scatter
    that no candidate explains, in units of the stated uncertainties (Burnham & Anderson 2002, §6.2)."""
    g = next((f for f in fits if f.name == general), None)
    if g is None or g.n <= g.k:
        return 1.0
    return max(1.0, g.chi2 / (g.n - g.k))


def rank(fits: list[Fit]) -> list[dict]:
    """[{candidate, probability, bic, chi2, k, p_value, dispersion}] best first: the quasi-likelihood BIC
    chi^2/c + k ln n with c the overdispersion (:func:`dispersion`; c = 1 is the BIC), probabilities
    exp(-BIC/2) normalized. Without the correction, a scatter the uncertainties understate lets every
    extra parameter buy a chi^2 drop worth more than its k ln n."""
    c = dispersion(fits)
    b = np.array([f.chi2 / c + f.k * np.log(f.n) for f in fits])
    p = special.softmax(-0.5 * b)
    order = np.argsort(-p, kind="stable")
    return [{"candidate": fits[i].name, "probability": float(p[i]), "bic": float(b[i]), "chi2": fits[i].chi2,
             "k": fits[i].k, "p_value": fits[i].p_value, "dispersion": c} for i in order]


def _project_out(v: np.ndarray, B: np.ndarray) -> np.ndarray:
    if B.shape[1] == 0:
        return v
    q, _ = np.linalg.qr(B)
    return v - q @ (q.T @ v)


def indistinguishable(cols: dict, base: np.ndarray, w: np.ndarray, threshold: float = COLLINEAR) -> list[dict]:
    """Pairs of single-column signatures whose weighted columns, with the ``base`` (recalibration)
    columns projected out, are near-collinear: |cos| > threshold. A signature that recalibration alone
    reproduces (its projected norm under 5 % of its norm) is paired with ``recalibration``."""
    B = base * w[:, None]
    proj = {}
    out = []
    for name, v in cols.items():
        vw = v * w
        pv = _project_out(vw, B)
        nv = np.linalg.norm(vw)
        if nv == 0:
            continue
        if np.linalg.norm(pv) < 0.05 * nv and B.shape[1]:
            out.append({"a": name, "b": "recalibration", "cosine": 1.0})
            continue
        proj[name] = pv / np.linalg.norm(pv)
    names = list(proj)
    for i, a in enumerate(names):
        for b in names[i + 1:]:
            c = float(proj[a] @ proj[b])
            if abs(c) > threshold:
                out.append({"a": a, "b": b, "cosine": c})
    return out


def predict_interval(c: Candidate, rows, theta: np.ndarray, cov: np.ndarray, gap_fn, draws: int = 400,
                     seed: int = 0, q=(0.05, 0.95)) -> tuple[float, float, float]:
    """(prediction, low, high) of ``gap_fn(model change at rows)`` with theta drawn from N(theta, cov)
    clipped to the bounds (parametric bootstrap, numpy PCG64)."""
    mid = gap_fn(c.predict(theta, rows))
    if len(theta) == 0:
        return mid, mid, mid
    rng = np.random.default_rng(seed)
    cov = 0.5 * (cov + cov.T)
    th = rng.multivariate_normal(theta, cov, size=draws, check_valid="ignore", method="eigh")
    th = np.clip(th, c.lo, c.hi)
    g = np.array([gap_fn(c.predict(t, rows)) for t in th])
    return mid, float(np.quantile(g, q[0])), float(np.quantile(g, q[1]))
