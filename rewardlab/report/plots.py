"""The report's figures, drawn with matplotlib's Agg canvas and returned as base64 PNG.

matplotlib is the ``report`` extra and is imported only when a figure is drawn; no pyplot (no
global state, no GUI backend). Every function reads a summary from
:func:`rewardlab.study.summary.summarize` and returns ``None`` when it has nothing to draw.

Note:
    Variant names are user strings. In a PNG they cannot inject HTML, but matplotlib would read
    ``$…$`` as mathtext (and fail on an unbalanced ``$``) and hide legend labels that start with
    ``_``; :func:`label` neutralizes both.
"""

from __future__ import annotations

import base64
import io
from collections.abc import Mapping
from typing import Any

__all__ = [
    "action_oscillation",
    "final_performance",
    "generalization_gap",
    "label",
    "learning_curves",
    "probability_of_improvement",
]

_DPI = 100


def label(name: str) -> str:
    r"""A string matplotlib draws literally: ``$`` escaped, a leading ``_`` kept in legends.

    Example:
        >>> label("cost $5"), label("_hidden")
        ('cost \\$5', ' _hidden')
    """
    s = str(name).replace("$", r"\$")
    return " " + s if s.startswith("_") else s


def _figure(width: float, height: float, ncols: int = 1) -> tuple[Any, Any]:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width, height), dpi=_DPI, layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(1, ncols, squeeze=False)[0]
    return fig, axes


def _png(fig: Any) -> str:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=_DPI)
    return base64.b64encode(buf.getvalue()).decode("ascii")


def _colors(names: list[str]) -> dict[str, Any]:
    from matplotlib import colormaps

    cmap = colormaps["tab10"]
    return {n: cmap(i % 10) for i, n in enumerate(names)}


def learning_curves(summary: Mapping[str, Any]) -> str | None:
    """IQM learning curves of the true metric and of the proxy return, with 95 % bands."""
    variants = summary["variants"]
    drawn = {n: v for n, v in variants.items() if v.get("learning_curve")}
    if not drawn:
        return None
    colors = _colors(list(variants))
    fig, (ax_t, ax_p) = _figure(11.0, 4.0, ncols=2)
    for name, v in drawn.items():
        lc = v["learning_curve"]
        for ax, key in ((ax_t, "true_metric"), (ax_p, "proxy_return")):
            c = lc[key]
            ax.plot(lc["steps"], _nan(c["iqm"]), color=colors[name], label=label(name))
            ax.fill_between(
                lc["steps"], _nan(c["iqm_low"]), _nan(c["iqm_high"]), color=colors[name], alpha=0.2
            )
    ax_t.set(title="true metric (IQM, 95 % CI)", xlabel="env steps", ylabel="true metric")
    ax_p.set(title="proxy return (IQM, 95 % CI)", xlabel="env steps", ylabel="proxy return")
    ax_t.legend(fontsize="small")
    return _png(fig)


def _nan(xs: list[Any]) -> list[float]:
    return [float("nan") if x is None else float(x) for x in xs]


def _intervals(
    ax: Any, rows: list[tuple[str, Mapping[str, Any], str]], colors: Mapping[str, Any]
) -> None:
    """Horizontal interval plot: one row per (text, estimate, variant), top to bottom."""
    for i, (_, est, variant) in enumerate(rows):
        y = len(rows) - 1 - i
        p, lo, hi = est.get("point"), est.get("low"), est.get("high")
        color = colors.get(variant, "black")
        if lo is not None and hi is not None:
            ax.plot([lo, hi], [y, y], color=color, linewidth=6, alpha=0.45, solid_capstyle="butt")
        if p is not None:
            ax.plot([p], [y], marker="|", markersize=16, color=color, markeredgewidth=2)
    ax.set_yticks(range(len(rows)), [label(text) for text, _, _ in reversed(rows)])
    ax.set_ylim(-0.7, len(rows) - 0.3)


def final_performance(summary: Mapping[str, Any]) -> str | None:
    """Final true metric per variant: IQM and mean with their 95 % intervals (rliable style)."""
    variants = summary["variants"]
    rows = [(n, v["final"]) for n, v in variants.items() if v.get("final")]
    if not rows:
        return None
    colors = _colors(list(variants))
    fig, axes = _figure(10.0, 0.5 * len(rows) + 1.4, ncols=2)
    for ax, key in zip(axes, ("iqm", "mean"), strict=True):
        _intervals(ax, [(n, f[key], n) for n, f in rows], colors)
        ax.set(title=f"final true metric: {key.upper() if key == 'iqm' else key} (95 % CI)")
    for ax in axes[1:]:
        ax.set_yticklabels([])
    return _png(fig)


def probability_of_improvement(summary: Mapping[str, Any]) -> str | None:
    """P(variant > baseline) with 95 % intervals, against the no-difference line at 0.5."""
    variants = summary["variants"]
    rows = [
        (n, v["probability_of_improvement"])
        for n, v in variants.items()
        if v.get("probability_of_improvement")
    ]
    if not rows:
        return None
    fig, (ax,) = _figure(7.0, 0.5 * len(rows) + 1.4)
    _intervals(ax, [(n, e, n) for n, e in rows], _colors(list(variants)))
    ax.axvline(0.5, color="grey", linestyle="--", linewidth=1)
    ax.set_xlim(0.0, 1.0)
    ax.set(title=f"P(variant > {label(summary['baseline'])}) (95 % CI)", xlabel="probability")
    return _png(fig)


def generalization_gap(summary: Mapping[str, Any]) -> str | None:
    """Training-env minus env-variant final true metric per (variant, env variant), 95 % CI."""
    variants = summary["variants"]
    rows = [
        (f"{n} / {env}", g["gap"], n)
        for n, v in variants.items()
        for env, g in (v.get("generalization") or {}).items()
        if g.get("gap")
    ]
    if not rows:
        return None
    fig, (ax,) = _figure(7.0, 0.45 * len(rows) + 1.4)
    _intervals(ax, rows, _colors(list(variants)))
    ax.axvline(0.0, color="grey", linestyle="--", linewidth=1)
    ax.set(title="generalization gap: train - env variant (95 % CI)", xlabel="true metric")
    return _png(fig)


def action_oscillation(summary: Mapping[str, Any]) -> str | None:
    """Per variant with an action trace: the most oscillating run's actions and their spectrum.

    Left: the per-step action of one final-evaluation episode. Right: the periodogram of the
    series prewhitened by the fitted AR(1) red-noise null (in units of its mean, so the null is
    flat at 1), the Fisher g critical level the oscillation detector uses, and the band of slow
    periods it does not test (shaded).
    """
    rows = []
    for name, v in summary["variants"].items():
        for entry in v.get("findings") or []:
            if entry.get("detector") == "oscillation" and "trace" in entry:
                rows.append((name, entry))
    if not rows:
        return None
    fig, axes = _figure(11.0, 3.0 * len(rows), ncols=2)
    if len(rows) > 1:
        fig.clear()
        axes = fig.subplots(len(rows), 2, squeeze=False)
    else:
        axes = [axes]
    for (name, entry), (ax_t, ax_f) in zip(rows, axes, strict=True):
        tr, sp = entry["trace"], entry["trace"]["spectrum"]
        fired = bool(entry["finding"]["detected"])
        ax_t.plot(tr["signal"], linewidth=0.9)
        ax_t.set(
            title=label(
                f"{name}: seed {tr['seed']}, episode {tr['episode']}, action dim "
                f"{tr['dimension']} ({'oscillates' if fired else 'no oscillation'})"
            ),
            xlabel="step",
            ylabel="action",
        )
        ax_f.plot(sp["frequencies"], sp["power"], linewidth=0.9, label="prewhitened periodogram")
        ax_f.axhline(1.0, color="gray", linestyle=":", label=f"AR(1) null, rho = {sp['rho']:.2f}")
        ax_f.axhline(sp["critical"], color="red", linestyle="--", label="Fisher g critical level")
        low = max(sp["min_frequency"] or 0.0, sp["min_cycles_frequency"])
        ax_f.axvspan(0.0, low, color="gray", alpha=0.15, label="not tested (slow)")
        ax_f.set(
            title="spectrum against the red-noise null",
            xlabel="cycles per step",
            ylabel="power / mean",
        )
        ax_f.legend(fontsize="x-small")
    return _png(fig)
