"""The table printed at the end of a study run: :func:`terminal_table`.

Uses ``rich`` (the ``report`` extra) when installed, else plain aligned text. Variant names are
passed to rich as :class:`rich.text.Text`, so ``[bold]``-like names are shown, not interpreted.
"""

from __future__ import annotations

import io
import shutil
from collections.abc import Mapping
from typing import Any

import rewardlab.report.formatting as fmt

__all__ = ["terminal_table"]

_HEADER = [
    "variant",
    "ok/failed",
    "final IQM [95% CI]",
    "final mean [95% CI]",
    "P(>baseline) [CI]",
    "steps 50%",
    "steps 90%",
    "seed std (CV)",
    "verify",
]
#: Columns that may wrap, with their minimum widths; the others never wrap.
_WRAP = {"variant": 12, "verify": 16}


def _rows(summary: Mapping[str, Any]) -> list[list[str]]:
    rows = []
    for name, v in summary["variants"].items():
        fin = v.get("final") or {}
        steps = v.get("steps_to", {})
        rows.append(
            [
                str(name),
                f"{v['runs']['finished']}/{v['runs']['failed']}",
                fmt.ci(fin.get("iqm")),
                fmt.ci(fin.get("mean")),
                "baseline"
                if name == summary.get("baseline")
                else fmt.ci(v.get("probability_of_improvement")),
                _short_steps(steps.get("50")),
                _short_steps(steps.get("90")),
                fmt.seed_std(v.get("seed_variance")),
                fmt.verify_text(v.get("verify")),
            ]
        )
    return rows


def _short_steps(entry: Mapping[str, Any] | None) -> str:
    return fmt.steps(entry).replace(" runs)", ")")


def _footer(summary: Mapping[str, Any]) -> list[str]:
    best = summary.get("best", {})
    lines = [
        f"best: {best.get('variant')} (final IQM {fmt.num(best.get('final_iqm'))}); steps to "
        f"50 %/90 % = first step where the IQM curve reaches {fmt.num(best.get('50'))}/"
        f"{fmt.num(best.get('90'))}"
    ]
    fired = [
        f"{f['variant']}: {f['title']} (value {fmt.num(f.get('value'))}, threshold "
        f"{fmt.num(f.get('threshold'))})"
        for v in summary["variants"].values()
        for f in v.get("red_flags", [])
        if f.get("fired")
    ]
    lines.append("red flags: " + ("none" if not fired else f"{len(fired)} fired"))
    lines += [f"  - {x}" for x in fired]
    verdicts = (summary.get("bottleneck") or {}).get("variants", {})
    if verdicts:  # rl.bottleneck against the study's [reference]
        lines.append(
            "reward or algorithm? "
            + "; ".join(f"{k}: {v.get('verdict', 'no verdict')}" for k, v in verdicts.items())
        )
    failed = summary.get("failed_runs", [])
    if failed:
        lines.append(
            f"{len(failed)} failed run(s); first: {failed[0]['variant']} seed "
            f"{failed[0]['seed']}: {failed[0]['error']}"
        )
    return lines


def _plain(header: list[str], rows: list[list[str]]) -> str:
    widths = [max(len(r[i]) for r in [header, *rows]) for i in range(len(header))]
    line = "  ".join("-" * w for w in widths)
    out = ["  ".join(h.ljust(w) for h, w in zip(header, widths, strict=True)), line]
    out += ["  ".join(c.ljust(w) for c, w in zip(r, widths, strict=True)) for r in rows]
    return "\n".join(s.rstrip() for s in out)


def terminal_table(
    summary: Mapping[str, Any], *, width: int | None = None, use_rich: bool = True
) -> str:
    """The results table of a summary as text (rich box drawing if available, else plain).

    Columns: variant, runs finished/failed, final IQM and mean with 95 % CIs, probability of
    improvement over the baseline, steps to 50 % / 90 %, seed std (CV), verify verdict; then the
    best variant, the red flags that fired (with value and threshold) and the first failed run.
    ``width`` defaults to the terminal's (160 when unknown).

    Example:
        >>> s = {"baseline": "a", "best": {"variant": "a", "final_iqm": 0.5},
        ...      "variants": {"a": {"runs": {"finished": 2, "failed": 0},
        ...                         "final": {"iqm": {"point": 0.5, "low": 0.4, "high": 0.6}}}}}
        >>> print(terminal_table(s, use_rich=False).splitlines()[2][:40])
        a        2/0             0.5 [0.4, 0.6]
    """
    rows = _rows(summary)
    footer = "\n".join(_footer(summary))
    if use_rich:
        try:
            from rich import box
            from rich.console import Console
            from rich.table import Table
            from rich.text import Text
        except ImportError:
            use_rich = False
    if not use_rich:
        return _plain(_HEADER, rows) + "\n" + footer
    title = summary.get("study", {}).get("name") or "validation study"
    table = Table(title=Text(f"rewardlab: {title}"), box=box.SIMPLE_HEAD)
    for h in _HEADER:
        table.add_column(Text(h), overflow="fold", no_wrap=h not in _WRAP, min_width=_WRAP.get(h))
    for r in rows:
        table.add_row(*(Text(c) for c in r))
    buf = io.StringIO()
    cols = width if width is not None else shutil.get_terminal_size((160, 24)).columns
    console = Console(file=buf, width=cols, color_system=None, force_terminal=False)
    console.print(table)
    console.print(Text(footer))
    return buf.getvalue().rstrip("\n")
