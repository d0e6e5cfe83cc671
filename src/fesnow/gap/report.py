"""DIR/report.html of `fesnow gap` (docs/gap.md): the gap map, the ranking with its evidence, the
before/after curves and what cannot be told apart; matplotlib figures embedded as PNG."""
from __future__ import annotations

import base64
import html
import io

import numpy as np

from fesnow.io.atomic import atomic_write_text


def _png(fig) -> str:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=90, bbox_inches="tight")
    import matplotlib.pyplot as plt
    plt.close(fig)
    return f'<img src="data:image/png;base64,{base64.b64encode(buf.getvalue()).decode()}">'


def _gap_map(res) -> str:
    import matplotlib.pyplot as plt
    rows = res["regions"]
    cells = sorted({(r["channel"], r["region"]) for r in rows})
    conds = list(dict.fromkeys(r["condition"] for r in rows))
    z = np.full((len(cells), len(conds)), np.nan)
    for r in rows:
        z[cells.index((r["channel"], r["region"])), conds.index(r["condition"])] = r["z"]
    fig, ax = plt.subplots(figsize=(1.8 + 1.6 * len(conds), 0.9 + 0.35 * len(cells)))
    lim = max(3.0, float(np.nanmax(np.abs(z)))) if np.isfinite(z).any() else 3.0
    im = ax.imshow(z, cmap="coolwarm", vmin=-lim, vmax=lim, aspect="auto")
    ax.set_yticks(range(len(cells)), [f"{c} / {g}" for c, g in cells], fontsize=7)
    ax.set_xticks(range(len(conds)), conds, fontsize=7, rotation=20)
    for i in range(len(cells)):
        for j in range(len(conds)):
            if np.isfinite(z[i, j]):
                ax.text(j, i, f"{z[i, j]:.1f}", ha="center", va="center", fontsize=7)
    fig.colorbar(im, label="gap / uncertainty (|z| > 2 significant)")
    ax.set_title("gap map: (measured - model) / u_val")
    return _png(fig)


def _curves(res) -> str:
    import matplotlib.pyplot as plt
    p = res["points"]
    ch = np.array(p["channel"])
    chans = list(dict.fromkeys(p["channel"]))
    groups = sorted(set(p["group"]))
    fig, axes = plt.subplots(len(chans), 1, figsize=(7, 2.4 * len(chans)), squeeze=False)
    x, g = np.array(p["x"]), np.array(p["group"])
    for a, c in zip(axes[:, 0], chans):
        for k in groups:
            s = (ch == c) & (g == k)
            o = np.argsort(x[s])
            col = f"C{k % 10}"
            a.errorbar(x[s][o], np.array(p["measured"])[s][o], yerr=np.array(p["sigma"])[s][o], fmt="o", ms=3,
                       color=col, label=f"measured {res['conditions'][k]}")
            a.plot(x[s][o], np.array(p["model"])[s][o], "-", color=col, lw=1, label="model")
            held = s & ~np.array(p["calibration"], bool)
            if "rerun" in p and held.any():  # the re-run is made at the held-out split only
                oh = np.argsort(x[held])
                a.plot(x[held][oh], np.array(p["rerun"])[held][oh], "--", color=col, lw=1.5,
                       label="re-run, top candidate (held out)")
        a.set_ylabel(c)
        a.set_xlabel(p["x_name"][list(ch).index(c)])
    axes[0, 0].legend(fontsize=6)
    return _png(fig)


def _table(rows, cols) -> str:
    h = "".join(f"<th>{html.escape(c)}</th>" for c in cols)
    body = ""
    for r in rows:
        body += "<tr>" + "".join(f"<td>{html.escape(_fmt(r.get(c)))}</td>" for c in cols) + "</tr>"
    return f"<table border=1 cellspacing=0 cellpadding=3><tr>{h}</tr>{body}</table>"


def _fmt(v) -> str:
    if isinstance(v, float):
        return f"{v:.4g}"
    return "" if v is None else str(v)


def write_report(path, res: dict) -> None:
    s = res["shrinkage"]
    parts = ["<html><head><meta charset='utf-8'><title>fesnow gap</title></head><body>",
             f"<h1>Sim-to-real gap: verdict <code>{html.escape(res['verdict'])}</code></h1>",
             f"<p>measured: {html.escape(res['measured'])}; model: {html.escape(res['model'])}; "
             f"solver runs used: {res.get('runs_used')}; significant gap: {res['significant_gap']}; "
             f"calibration points: {res.get('calibration_points')}"
             + ("; <b>underdetermined</b>: the top candidate has as many parameters as calibration points, "
                "so the data cannot tell the causes apart" if res.get("underdetermined") else "") + "</p>",
             "<h2>Where</h2>", _gap_map(res),
             _table(res["regions"], ["channel", "region", "condition", "gap", "uncertainty", "u_numerical",
                                     "unscreened", "area_relative", "z", "significant"]),
             "<h2>Which (evidence: BIC, probabilities exp(-BIC/2) normalized)</h2>",
             _table(res["ranking"], ["candidate", "probability", "bic", "chi2", "k", "p_value", "determined"]),
             "<h3>Indistinguishable signatures</h3>",
             _table(res["indistinguishable"], ["a", "b", "cosine"]) if res["indistinguishable"] else "<p>none</p>",
             "<h3>Fitted (top candidate)</h3>",
             _table([{"parameter": k, "value": v} for k, v in res["fitted"].get(res["verdict"], {}).items()],
                    ["parameter", "value"]),
             f"<h2>How far (held out: {html.escape(str(s.get('held_out')))})</h2>",
             _table([s], ["before", "predicted", "predicted_low", "predicted_high", "realized", "fraction_closed"]),
             _curves(res),
             f"<p>effects not applicable to this model: {html.escape(str(res['effects_not_applicable']))}</p>",
             "<h3>Model runs that failed (left out of the screen and the candidates)</h3>",
             _table([{"run": k, "error": v} for k, v in res.get("failed_runs", {}).items()], ["run", "error"])
             if res.get("failed_runs") else "<p>none</p>",
             "</body></html>"]
    atomic_write_text(path, "\n".join(parts))
