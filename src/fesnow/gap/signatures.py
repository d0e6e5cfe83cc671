"""``fesnow effects signatures``: the signature of every registry effect on a tread-block drag, measured
(docs/effects.md, "Signatures"). The base case and each effect that the case accepts (its real solver
switch, :func:`fesnow.gap.plan.applicable_effects`) at two strengths run through the sweep runner; each
run's block.csv is reduced to the window mean of every channel over the drag's ``onset`` and ``steady``
regions (:mod:`fesnow.gap.regions`, the same regions as the diagnosis). The signature of an effect on a
channel and region is Δ = mean(effect) − mean(base), with the standard error of the difference of two
independent window means, se_Δ = √(se_e² + se_b²), each window's se from its serially correlated samples
(AR(1), :func:`fesnow.report.points.mean_se`); Δ counts as a move where |Δ| > 2 se_Δ.

Two effects are **alike** on a set of channels when their signature vectors (Δ/se_Δ at the reference
strength over those channel × region cells) have cosine > :data:`ALIKE_COS`: a measured gap along one
of them cannot tell the two apart there (the diagnosis reports such pairs as indistinguishable,
docs/gap.md). ``linearity`` = (Δ(f1 s) / Δ(f0 s)) (f0 / f1) per cell, for the two strength factors
f0 < f1 (default 0.5 and 1 of the reference strength s): 1 for a response linear in the strength.
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from fesnow.errors import CaseError
from fesnow.io.atomic import atomic_path, atomic_write_json, atomic_write_text
from fesnow.report.points import mean_se

from . import plan as pl
from .model import Runner, block_curves
from .regions import ONSET_FRACTION

#: block.csv channels a signature is taken on (docs/effects.md, "Sub-model: tread block on snow")
CHANNELS = ("Fx_N", "Fz_N", "mu_apparent", "drive_Fx_N", "sinkage_m", "contact_area_m2")
REGIONS = ("onset", "steady")
#: cosine above which two signatures are alike (the diagnosis's indistinguishability threshold)
ALIKE_COS = 0.95
#: |Δ| / se_Δ above which an effect moves a channel
Z_MOVE = 2.0
#: channel groups on which alikeness is reported: forces, the snow's response, all together
GROUPS = {"forces": ("Fx_N", "mu_apparent", "drive_Fx_N"), "snow": ("sinkage_m", "contact_area_m2"),
          "all": CHANNELS}


def window_means(curves: dict, x_split: float) -> dict:
    """{(channel, region): (mean, se)} of one drag run; ``onset`` is x <= x_split, ``steady`` beyond."""
    out = {}
    for ch in CHANNELS:
        if ch not in curves:
            continue
        x, y = curves[ch]
        for reg, sel in (("onset", np.abs(x) <= x_split), ("steady", np.abs(x) > x_split)):
            if sel.sum() >= 3:
                out[(ch, reg)] = mean_se(y[sel])[:2]
    return out


def signature_rows(base: dict, runs: dict) -> list[dict]:
    """One row per effect, strength, channel and region: base and effect means, Δ, se_Δ, z, moves."""
    rows = []
    for (name, strength, factor), w in runs.items():
        for cell, (mb, sb) in base.items():
            if cell not in w:
                continue
            me, se = w[cell]
            d = me - mb
            sd = math.hypot(se, sb)
            z = d / sd if sd > 0 else (0.0 if d == 0 else math.copysign(math.inf, d))
            rows.append({"effect": name, "strength": strength, "factor": factor, "channel": cell[0], "region": cell[1],
                         "base": mb, "value": me, "delta": d, "delta_rel": d / abs(mb) if mb else math.nan,
                         "se_delta": sd, "z": z, "moves": bool(abs(z) > Z_MOVE)})
    return rows


def alike_pairs(rows: list[dict], factor: float) -> list[dict]:
    """Pairs of effects whose z vectors at ``factor`` (the reference strength) have cosine > ALIKE_COS, per
    group of channels (both must move at least one cell of the group)."""
    z = {}
    for r in rows:
        if r["factor"] == factor:
            z.setdefault(r["effect"], {})[(r["channel"], r["region"])] = r["z"]
    names = sorted(z)
    out = []
    for g, chans in GROUPS.items():
        cells = [(c, reg) for c in chans for reg in REGIONS]
        vec = {n: np.array([z[n].get(c, 0.0) for c in cells]) for n in names}
        for i, a in enumerate(names):
            for b in names[i + 1:]:
                va, vb = vec[a], vec[b]
                if not (np.abs(va) > Z_MOVE).any() or not (np.abs(vb) > Z_MOVE).any():
                    continue
                cos = float(va @ vb / (np.linalg.norm(va) * np.linalg.norm(vb)))
                if cos > ALIKE_COS:
                    out.append({"group": g, "a": a, "b": b, "cosine": cos})
    return out


def linearity(rows: list[dict], factors: tuple[float, float]) -> dict:
    """effect -> {channel/region: (Δ(f1) / Δ(f0)) (f0 / f1)} on the cells the effect moves at f1: 1 for a
    response linear in the strength."""
    lo, hi = factors
    low = {(r["effect"], r["channel"], r["region"]): r["delta"] for r in rows if r["factor"] == lo}
    out = {}
    for r in rows:
        if r["factor"] == hi and r["moves"]:
            h = low.get((r["effect"], r["channel"], r["region"]))
            if h:
                out.setdefault(r["effect"], {})[f"{r['channel']}/{r['region']}"] = r["delta"] / h * lo / hi
    return out


def _plot(path: Path, base: dict, curves: dict, top: float) -> None:
    """The four main channels against the drag displacement: the base (``base``, block curves) and each
    effect at the reference factor ``top`` (``curves``: (name, strength, factor) -> block curves)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    chans = ("mu_apparent", "Fx_N", "sinkage_m", "contact_area_m2")
    fig, axs = plt.subplots(2, 2, figsize=(11, 7.5), sharex=True)
    for ax, ch in zip(axs.flat, chans):
        x, y = base[ch]
        ax.plot(1e3 * x, y, "k-", lw=2, label="base")
        for (name, s, f), c in curves.items():
            if f == top:
                cx, cy = c[ch]
                ax.plot(1e3 * cx, cy, lw=1, label=f"{name} {s:g}")
        ax.set_title(ch)
        ax.grid(alpha=0.3)
    for ax in axs[1]:
        ax.set_xlabel("drag displacement (mm)")
    axs[0, 0].legend(fontsize=7, ncol=2)
    fig.suptitle("Effect signatures on the tread-block drag (each effect at its reference strength)")
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110, format="png")
    plt.close(fig)


def _csv(rows: list[dict]) -> str:
    cols = ["effect", "strength", "factor", "channel", "region", "base", "value", "delta", "delta_rel", "se_delta", "z",
            "moves"]
    lines = [",".join(cols)]
    for r in rows:
        lines.append(",".join(f"{r[c]:.6g}" if isinstance(r[c], float) else str(r[c]) for c in cols))
    return "\n".join(lines) + "\n"


def signature_study(case_path, out, effects="all", factors=(0.5, 1.0), budget: int = 40, workers: int = 1,
                    progress: bool = True) -> dict:
    """Run the study into ``out`` (runs cached under out/runs by resolved case); write signatures.csv,
    signatures.json and signatures.png. Returns the JSON's content."""
    from fesnow.build import load_case
    from fesnow.sweep.resolve import read_base_case
    case_path = Path(case_path)
    if not case_path.is_file():
        raise CaseError(f"{case_path}: no such case file")
    load_case(case_path)
    raw, _ = read_base_case(case_path)
    if "drag" not in {s.get("name") for s in raw.get("stage", [])} or raw.get("wheel"):
        raise CaseError(f"{case_path}: signatures are measured on tread-block drag runs (a 'drag' stage, "
                        "block.csv); a tire case is not supported yet (docs/effects.md)")
    factors = sorted(float(f) for f in factors)
    if len(factors) != 2 or not 0.0 < factors[0] < factors[1]:
        raise CaseError(f"--factors {factors}: expected two positive factors of the reference strength")
    ok, no = pl.applicable_effects(raw, case_path, effects)
    from fesnow.effects.registry import effects as registry
    reg = registry()
    labels, points = ["base"], [{}]
    ref = {}
    for name, s in ok.items():
        hi = reg[name].strength.hi
        ref[name] = min(s * factors[1], hi)
        for f in factors:
            labels.append((name, min(s * f, hi), f))
            points.append({pl.effect_key(raw, name): min(s * f, hi)})
    out = Path(out)
    runner = Runner(case_path, raw, budget, cache_root=out / "runs", workers=workers)
    runner.show = progress
    dirs, errors = runner.run_all(points, "signature runs")
    if 0 in errors:
        raise CaseError(f"signature runs: the base run failed ({dirs[0]}): {errors[0]}")
    base_curves = block_curves(dirs[0])
    x_split = ONSET_FRACTION * float(np.max(np.abs(base_curves["mu_apparent"][0])))
    base = window_means(base_curves, x_split)
    curves = {lab: block_curves(d) for i, (lab, d) in enumerate(zip(labels, dirs)) if i > 0 and i not in errors}
    runs = {lab: window_means(c, x_split) for lab, c in curves.items()}
    failed = [{"effect": labels[i][0], "strength": labels[i][1], "error": e, "run_dir": str(dirs[i])}
              for i, e in errors.items()]
    rows = signature_rows(base, runs)
    res = {"case": str(case_path), "factors": factors, "reference_strength": ref, "x_split_m": x_split,
           "effects_not_applicable": no, "failed": failed, "rows": rows, "alike": alike_pairs(rows, factors[1]),
           "linearity": linearity(rows, factors), "runs_used": runner.runs_used,
           "run_dirs": {("base" if lab == "base" else f"{lab[0]}@{lab[1]:g}"): str(d) for lab, d in zip(labels, dirs)}}
    out.mkdir(parents=True, exist_ok=True)
    atomic_write_text(out / "signatures.csv", _csv(rows))
    atomic_write_json(out / "signatures.json", res)
    _plot(out / "signatures.png", base_curves, curves, factors[1])
    return res
