"""One self-contained ``report.html`` (and ``summary.json``) from a study summary.

The page has inline CSS, no scripts, no external resources: plots are base64 PNG ``<img>`` tags,
so it opens offline. Every string from the user (study and variant names, spec values, errors,
detector explanations) goes through :func:`html.escape`. Without matplotlib (the ``report``
extra) the page is still written, with tables only and a note naming the extra.
"""

from __future__ import annotations

import html
import json
import os
import uuid
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import rewardlab.report.formatting as fmt
from rewardlab.jsonable import to_jsonable
from rewardlab.report.bottleneck_section import bottleneck_html

__all__ = ["REPORT_NAME", "SECTIONS", "SUMMARY_NAME", "render_html", "write_report"]

REPORT_NAME = "report.html"
SUMMARY_NAME = "summary.json"
#: The page's sections: element id -> heading.
SECTIONS: dict[str, str] = {
    "overview": "Overview",
    "results": "Results",
    "bottleneck": "Reward or algorithm?",
    "learning-curves": "Learning curves",
    "final-performance": "Final performance",
    "probability-of-improvement": "Probability of improvement",
    "generalization-gap": "Generalization gap",
    "red-flags": "Red flags",
    "oscillation": "Action oscillation",
    "videos": "Show the agent",
    "findings": "Detector findings",
    "diagnostics": "Diagnostics",
    "failed-runs": "Failed runs",
    "spec": "Study spec",
    "versions": "Versions",
}
_MISSING_EXTRA = (
    "Plots need matplotlib, which is not installed: pip install 'rewardlab[report]'. "
    "The numbers are in the tables."
)

_CSS = """
body{font-family:system-ui,-apple-system,Segoe UI,Helvetica,Arial,sans-serif;margin:2em auto;
max-width:1200px;padding:0 1em;color:#222;line-height:1.4}
h1{margin-bottom:.2em}h2{border-bottom:1px solid #ccc;padding-bottom:.2em;margin-top:1.6em}
table{border-collapse:collapse;margin:.6em 0;font-size:.92em}
th,td{border:1px solid #ccc;padding:.25em .5em;text-align:left;vertical-align:top}
th{background:#f3f3f3}td.num{text-align:right;font-variant-numeric:tabular-nums}
tr.fired td{background:#fde8e8}span.fired{color:#b00;font-weight:600}
span.muted,p.muted{color:#777}pre{background:#f7f7f7;padding:.8em;overflow:auto;font-size:.85em}
img{max-width:100%;height:auto}nav a{margin-right:.8em}p.note{background:#fff6d6;padding:.5em}
"""


def _e(x: Any) -> str:
    return html.escape(str(x), quote=True)


def _table(
    header: Sequence[str], rows: Sequence[Sequence[str]], classes: Sequence[str] = ()
) -> str:
    """A table; ``header`` is escaped here, cells must be escaped HTML already."""
    head = "".join(f"<th>{_e(h)}</th>" for h in header)
    body = []
    for i, row in enumerate(rows):
        cls = f' class="{classes[i]}"' if i < len(classes) and classes[i] else ""
        body.append(f"<tr{cls}>" + "".join(f"<td>{c}</td>" for c in row) + "</tr>")
    return f"<table><thead><tr>{head}</tr></thead><tbody>{''.join(body)}</tbody></table>"


def _section(sid: str, body: str) -> str:
    return f'<section id="{sid}"><h2>{_e(SECTIONS[sid])}</h2>\n{body}\n</section>'


def _img(b64: str | None, alt: str, missing: str) -> str:
    if b64 is None:
        return f'<p class="muted">{_e(missing)}</p>'
    return f'<img alt="{_e(alt)}" src="data:image/png;base64,{b64}">'


def _plot(plots: Any, name: str, summary: Mapping[str, Any]) -> str | None:
    fn: Callable[[Mapping[str, Any]], str | None] = getattr(plots, name)
    return fn(summary)


def _overview(s: Mapping[str, Any]) -> str:
    st = s.get("study", {})
    seeds = st.get("seeds") or []
    env_variants = st.get("env_variants")
    if isinstance(env_variants, Mapping):
        env_txt = ", ".join(f"{k}: {v}" for k, v in env_variants.items()) or "none"
    else:
        env_txt = ", ".join(str(x) for x in env_variants or []) or "none"
    tm = st.get("true_metric")
    tm_txt = tm.get("kind", tm) if isinstance(tm, Mapping) else tm
    if isinstance(tm, Mapping):  # the success signal the study resolved (never termination)
        if tm.get("info_key") is not None:
            tm_txt = f"{tm_txt} (info[{tm['info_key']!r}])"
        elif tm.get("threshold") is not None:
            tm_txt = f"{tm_txt} (env return >= {tm['threshold']:g})"
        elif tm.get("fn") is not None and tm.get("kind") == "success":
            tm_txt = f"{tm_txt} ({tm['fn']}(episode))"
    seed_txt = f"{len(seeds)}: {', '.join(str(x) for x in seeds[:20])}" + (
        ", …" if len(seeds) > 20 else ""
    )
    ev = st.get("evaluation")
    if isinstance(ev, Mapping):
        ev = (
            f"every {fmt.num(ev.get('every'))} env steps, {fmt.num(ev.get('episodes'))} episodes"
            + (", greedy policy" if ev.get("deterministic") else "")
        )
    rows = [
        ("study", st.get("name")),
        ("environment", st.get("env")),
        ("trainer", st.get("trainer")),
        ("budget (env steps)", fmt.num(st.get("budget"))),
        ("evaluation", ev),
        ("seeds", seed_txt),
        ("variants", ", ".join(str(v) for v in st.get("variants", []))),
        ("baseline", s.get("baseline")),
        ("true metric", tm_txt),
        ("env variants", env_txt),
        (
            "runs",
            f"{st.get('runs_finished', 0)} finished, {st.get('runs_failed', 0)} failed, "
            f"{st.get('runs_total', 0)} in all",
        ),
    ]
    return _table(["", ""], [[_e(k), _e(fmt.NA if v is None else v)] for k, v in rows])


def _results(s: Mapping[str, Any]) -> str:
    best = s.get("best", {})
    header = [
        "variant",
        "runs ok / failed",
        "final IQM [95 % CI]",
        "final mean [95 % CI]",
        f"P(improvement over {s.get('baseline')}) [95 % CI]",
        "steps to 50 %",
        "steps to 90 %",
        "seed std (CV)",
        "verify",
        "red flags fired",
    ]
    rows = []
    for name, v in s["variants"].items():
        fin = v.get("final") or {}
        poi = v.get("probability_of_improvement")
        flags = fmt.fired_flags(v)
        rows.append(
            [
                _e(name),
                _e(f"{v['runs']['finished']} / {v['runs']['failed']}"),
                _e(fmt.ci(fin.get("iqm"))),
                _e(fmt.ci(fin.get("mean"))),
                _e("baseline" if name == s.get("baseline") else fmt.ci(poi)),
                _e(fmt.steps(v.get("steps_to", {}).get("50"))),
                _e(fmt.steps(v.get("steps_to", {}).get("90"))),
                _e(fmt.seed_std(v.get("seed_variance"))),
                _e(fmt.verify_text(v.get("verify"))),
                f'<span class="fired">{_e("; ".join(flags))}</span>' if flags else "none",
            ]
        )
    note = (
        f"<p>Best variant: <b>{_e(best.get('variant'))}</b>, final IQM "
        f"{_e(fmt.num(best.get('final_iqm')))}. Steps to 50 % / 90 %: the first evaluation step "
        f"at which the IQM learning curve reaches {_e(fmt.num(best.get('50')))} / "
        f"{_e(fmt.num(best.get('90')))} (origin {_e(fmt.num(best.get('origin')))} + fraction × "
        "(best final IQM − origin)); in brackets, the runs whose own curve reaches it. "
        "Intervals: percentile stratified bootstrap over seeds "
        f"({_e(s.get('settings', {}).get('n_boot'))} replicates; Agarwal et al. 2021).</p>"
    )
    return _table(header, rows) + note


def _curve_table(s: Mapping[str, Any]) -> str:
    """Without plots: the IQM true-metric learning curve of every variant as a table."""
    parts = []
    for name, v in s["variants"].items():
        lc = v.get("learning_curve")
        if not lc:
            continue
        t, p = lc["true_metric"], lc["proxy_return"]
        rows = [
            [
                _e(fmt.num(step)),
                _e(
                    fmt.ci({"point": t["iqm"][i], "low": t["iqm_low"][i], "high": t["iqm_high"][i]})
                ),
                _e(
                    fmt.ci({"point": p["iqm"][i], "low": p["iqm_low"][i], "high": p["iqm_high"][i]})
                ),
            ]
            for i, step in enumerate(lc["steps"])
        ]
        parts.append(
            f"<h3>{_e(name)}</h3>"
            + _table(["env steps", "true metric IQM [CI]", "proxy return IQM [CI]"], rows)
        )
    return "".join(parts)


def _generalization(s: Mapping[str, Any]) -> str:
    rows = []
    for name, v in s["variants"].items():
        for env, g in (v.get("generalization") or {}).items():
            rows.append(
                [
                    _e(name),
                    _e(env),
                    _e(g.get("n")),
                    _e(fmt.num(g.get("train_mean"))),
                    _e(fmt.num(g.get("shifted_mean"))),
                    _e(fmt.ci(g.get("gap"))),
                    _e(
                        fmt.NA
                        if g.get("relative_gap") is None
                        else f"{100 * float(g['relative_gap']):.1f} %"
                    ),
                    _e(fmt.num(g.get("p_value"))),
                    _e(g.get("test", fmt.NA)),
                ]
            )
    if not rows:
        return '<p class="muted">No env variants in this study.</p>'
    header = [
        "variant",
        "env variant",
        "paired seeds",
        "train mean",
        "env variant mean",
        "gap [95 % CI]",
        "relative gap",
        "p",
        "test",
    ]
    return _table(header, rows)


def _red_flags(s: Mapping[str, Any]) -> str:
    rows, classes = [], []
    flags = [f for v in s["variants"].values() for f in v.get("red_flags", [])]
    flags.sort(key=lambda f: (not f.get("fired"), not f.get("measured")))  # fired first, stable
    for f in flags:
        if not f.get("measured"):
            state = '<span class="muted">not measured</span>'
        else:
            state = '<span class="fired">FIRED</span>' if f.get("fired") else "no"
        rows.append(
            [
                _e(f.get("title")),
                _e(f.get("variant")),
                state,
                _e(fmt.num(f.get("value"))),
                _e(fmt.num(f.get("threshold"))),
                _e(f.get("rule")),
                _e(f.get("cause")),
                _e(f.get("fix")),
                _e(f.get("detail")),
            ]
        )
        classes.append("fired" if f.get("fired") else "")
    if not rows:
        return '<p class="muted">No red flags computed.</p>'
    header = ["flag", "variant", "fired", "value", "threshold", "rule", "cause", "fix", "detail"]
    return _table(header, rows, classes)


def _findings(s: Mapping[str, Any]) -> str:
    parts = []
    for name, v in s["variants"].items():
        rows, classes = [], []
        for d in v.get("findings", []):
            where = d.get("on", "")
            if d.get("env") is not None:
                where = f"{where} [env {d['env']}]"
            if d.get("seed") is not None:
                where = f"{where} [seed {d['seed']}]"
            f = d.get("finding")
            if f is None:
                rows.append(
                    [
                        _e(d.get("detector")),
                        _e(where),
                        '<span class="muted">skipped</span>',
                        "",
                        "",
                        _e(d.get("skipped", "")),
                    ]
                )
                classes.append("")
                continue
            detected = bool(f.get("detected"))
            rows.append(
                [
                    _e(d.get("detector")),
                    _e(where),
                    '<span class="fired">DETECTED</span>' if detected else "no",
                    _e(f"{fmt.num(f.get('effect'))} ({f.get('effect_name', '')})"),
                    _e(fmt.num(f.get("p_value"))),
                    _e(f.get("explanation", "")),
                ]
            )
            classes.append("fired" if detected else "")
        if rows:
            header = ["detector", "on", "detected", "effect", "p", "explanation"]
            parts.append(f"<h3>{_e(name)}</h3>" + _table(header, rows, classes))
    return "".join(parts) or '<p class="muted">No detector ran.</p>'


def _diagnostics(s: Mapping[str, Any]) -> str:
    """Per variant, what ``rl.diagnose`` found on the training env before training."""
    rows: list[list[str]] = []
    meanings: dict[str, str] = {}
    for name, v in s["variants"].items():
        d = v.get("diagnose")
        if not d:
            continue
        if "error" in d:
            rows.append(
                [_e(name), '<span class="muted">not diagnosed</span>', _e(d["error"])] + [""] * 4
            )
            continue
        sr = d.get("success") or {}
        lo, hi = sr.get("low"), sr.get("high")
        rate = fmt.pct(sr.get("rate"))
        if lo is not None and hi is not None:
            rate += f" [{fmt.pct(lo)}, {fmt.pct(hi)}]"
        rate += f" ({sr.get('successes', fmt.NA)}/{sr.get('episodes', fmt.NA)} episodes)"
        cw = d.get("credit_window") or {}
        task = d.get("task") or "env reward"
        el = d.get("episode_length") or {}
        length = (
            f"mean {fmt.num(el.get('mean'))}, median {fmt.num(el.get('median'))}, "
            f"p5–p95 {fmt.num(el.get('p5'))}–{fmt.num(el.get('p95'))}; "
            f"truncated {fmt.pct(d.get('truncated_fraction'))}"
        )
        rows.append(
            [
                _e(name),
                f"<b>{_e(d.get('recommendation', fmt.NA))}</b>",
                _e(d.get("rule", "")),
                _e(rate),
                _e(f"{fmt.pct(cw.get('task_nonzero_fraction'))} ({task})"),
                _e(length),
                _e("; ".join(str(r) for r in d.get("reasons") or [])),
            ]
        )
        if d.get("recommendation_meaning"):
            meanings[str(d["recommendation"])] = str(d["recommendation_meaning"])
    if not rows:
        return '<p class="muted">No diagnostics recorded.</p>'
    first: Mapping[str, Any] = next(
        (
            d
            for v in s["variants"].values()
            if isinstance(d := v.get("diagnose"), Mapping) and "error" not in d
        ),
        {},
    )
    policy, episodes = first.get("policy", "random"), first.get("episodes")
    note = (
        f"<p>rl.diagnose on the training env before training: {_e(fmt.num(episodes))} episodes "
        f"of the {_e(policy)} policy per variant (seed 0). Success rate with a Wilson 95 % "
        "interval; task non-zero: the fraction of steps where the task term is non-zero.</p>"
    )
    header = [
        "variant",
        "recommendation",
        "rule",
        "random-policy success [95 % CI]",
        "task non-zero (steps)",
        "episode length",
        "reasons",
    ]
    legend = "".join(f"<p><b>{_e(k)}</b>: {_e(m)}</p>" for k, m in meanings.items())
    return note + _table(header, rows) + legend


def _failed(s: Mapping[str, Any]) -> str:
    rows = [
        [_e(r.get("variant")), _e(r.get("seed")), f"<code>{_e(r.get('error'))}</code>"]
        for r in s.get("failed_runs", [])
    ]
    if not rows:
        return "<p>No failed runs.</p>"
    return _table(["variant", "seed", "error (last line)"], rows)


def _versions(s: Mapping[str, Any]) -> str:
    versions = s.get("versions") or {}
    if not isinstance(versions, Mapping) or not versions:
        return '<p class="muted">No versions recorded.</p>'
    return _table(["package", "version"], [[_e(k), _e(v)] for k, v in versions.items()])


def _load_plots() -> Any:
    """The plots module, or ``None`` when matplotlib is not installed."""
    try:
        import matplotlib  # noqa: F401
    except ImportError:
        return None
    from rewardlab.report import plots

    return plots


def render_html(
    summary: Mapping[str, Any],
    out_dir: str | os.PathLike[str] | None = None,
    *,
    video: bool = True,
) -> str:
    """The report page as a string (see :func:`write_report`).

    ``out_dir``: the study directory whose ``videos/`` the "Show the agent" section embeds
    (:mod:`rewardlab.report.video_section`); ``video=False`` leaves them out.
    """
    from rewardlab.report.video_section import video_section_body

    plots = _load_plots()
    title = summary.get("study", {}).get("name") or "validation study"
    note = (
        "" if plots is not None else f'<p class="note" id="missing-extra">{_e(_MISSING_EXTRA)}</p>'
    )

    def figure(name: str, alt: str, missing: str) -> str:
        if plots is None:
            return f'<p class="muted">{_e(_MISSING_EXTRA)}</p>'
        return _img(_plot(plots, name, summary), alt, missing)

    curves = figure(
        "learning_curves",
        "IQM learning curves of the true metric and the proxy return with 95 % bands",
        "No learning curves recorded.",
    )
    if plots is None:
        curves += _curve_table(summary)
    spec_json = json.dumps(to_jsonable(summary.get("spec")), indent=2, sort_keys=False)
    body = [
        _section("overview", _overview(summary)),
        _section("results", _results(summary)),
        _section("bottleneck", bottleneck_html(summary)),
        _section("learning-curves", curves),
        _section(
            "final-performance",
            figure(
                "final_performance",
                "final true metric per variant: IQM and mean with 95 % intervals",
                "No finished runs.",
            ),
        ),
        _section(
            "probability-of-improvement",
            figure(
                "probability_of_improvement",
                "probability of improvement over the baseline with 95 % intervals",
                "Nothing to compare with the baseline.",
            ),
        ),
        _section(
            "generalization-gap",
            figure(
                "generalization_gap",
                "generalization gap per variant and env variant with 95 % intervals",
                "No env variants in this study.",
            )
            + _generalization(summary),
        ),
        _section("red-flags", _red_flags(summary)),
        _section(
            "oscillation",
            figure(
                "action_oscillation",
                "action trace of the most oscillating run and its spectrum against the "
                "red-noise null",
                "No run recorded an action trace (RunResult.extra['oscillation_signal']).",
            ),
        ),
        _section("videos", video_section_body(out_dir, video)),
        _section("findings", _findings(summary)),
        _section("diagnostics", _diagnostics(summary)),
        _section("failed-runs", _failed(summary)),
        _section("spec", f"<pre>{_e(spec_json)}</pre>"),
        _section("versions", _versions(summary)),
    ]
    nav = "".join(f'<a href="#{sid}">{_e(h)}</a>' for sid, h in SECTIONS.items())
    return (
        '<!DOCTYPE html>\n<html lang="en">\n<head>\n<meta charset="utf-8">\n'
        f"<title>rewardlab report: {_e(title)}</title>\n<style>{_CSS}</style>\n</head>\n<body>\n"
        f"<h1>rewardlab validation study: {_e(title)}</h1>\n<nav>{nav}</nav>\n{note}\n"
        + "\n".join(body)
        + f'\n<p class="muted">Generated by rewardlab from {_e(summary.get("format", ""))}.</p>'
        + "\n</body>\n</html>\n"
    )


def _atomic_write(path: Path, text: str) -> None:
    """Write to a fresh temporary name in the same directory, then rename over ``path``."""
    tmp = path.with_name(f".{path.name}.{os.getpid()}.{uuid.uuid4().hex}.tmp")
    try:
        with open(tmp, "x", encoding="utf-8") as f:
            f.write(text)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def write_report(
    summary: Mapping[str, Any], out_dir: str | os.PathLike[str], *, video: bool = True
) -> Path:
    """Write ``report.html`` and ``summary.json`` (the same dict) into ``out_dir``; return the page.

    The page is self-contained (inline CSS, base64 PNG plots, no scripts, no network). Plots need
    the ``report`` extra (matplotlib, imported only here); without it the page has tables only and
    says which extra to install. Both files are written atomically (temporary file + rename).
    The "Show the agent" section embeds the animations in ``out_dir/videos`` (written by
    :func:`rewardlab.video.write_study_videos`); ``video=False`` leaves them out.

    Example:
        >>> import tempfile
        >>> s = {"study": {"name": "empty"}, "baseline": "a", "variants": {}}
        >>> write_report(s, tempfile.mkdtemp()).name
        'report.html'
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    _atomic_write(
        out / SUMMARY_NAME, json.dumps(to_jsonable(summary), indent=2, allow_nan=False) + "\n"
    )
    page = out / REPORT_NAME
    _atomic_write(page, render_html(summary, out, video=video))
    return page
