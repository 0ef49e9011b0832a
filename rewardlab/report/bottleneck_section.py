"""The report's "Reward or algorithm?" section: one ``rl.bottleneck`` verdict per variant.

Reads ``summary["bottleneck"]`` (written by the study when it has a ``[reference]`` table,
:func:`rewardlab.study.reference.bottleneck_summary`): per variant the verdict, the proxy gap and
the true gap (learner − reference) with their intervals and minimum effects, and the one-line
explanation; a variant that could not be compared shows why.
"""

from __future__ import annotations

import html
from collections.abc import Mapping
from typing import Any

import rewardlab.report.formatting as fmt

__all__ = ["bottleneck_html"]

_NO_REFERENCE = (
    "This study has no [reference] table. Add one (a variant trained on the true reward, a "
    "scripted policy or demonstrations) to ask, per variant, whether the reward or the "
    "algorithm is holding the learner back (rl.bottleneck)."
)


def _e(x: Any) -> str:
    return html.escape(str(x), quote=True)


def _gap(g: Mapping[str, Any] | None) -> str:
    if not g:
        return "—"
    return _e(
        f"{fmt.num(g.get('point'))} [{fmt.num(g.get('low'))}, {fmt.num(g.get('high'))}] "
        f"({str(g.get('status', '')).replace('_', ' ')}; min effect {fmt.num(g.get('min_effect'))})"
    )


def bottleneck_html(summary: Mapping[str, Any]) -> str:
    """The section's HTML (escaped), or a note when the study has no reference.

    Example:
        >>> "no [reference]" in bottleneck_html({})
        True
    """
    data = summary.get("bottleneck")
    if not data:
        return f'<p class="muted">{_e(_NO_REFERENCE)}</p>'
    ref = data.get("reference", {})
    what = ", ".join(f"{k} = {v}" for k, v in ref.items())
    rows = []
    for name, entry in data.get("variants", {}).items():
        if "error" in entry:
            rows.append(
                f"<tr><td>{_e(name)}</td><td>—</td><td>—</td><td>—</td>"
                f'<td class="muted">{_e(entry["error"])}</td></tr>'
            )
            continue
        notes = [entry.get("explanation", ""), *entry.get("caveats", [])]
        if entry.get("note"):
            notes.append(entry["note"])
        rows.append(
            f"<tr><td>{_e(name)}</td><td><strong>{_e(entry.get('verdict'))}</strong></td>"
            f"<td>{_gap(entry.get('proxy_gap'))}</td><td>{_gap(entry.get('true_gap'))}</td>"
            f"<td>{'<br>'.join(_e(n) for n in notes if n)}</td></tr>"
        )
    head = "".join(
        f"<th>{h}</th>"
        for h in ("variant", "verdict", "proxy gap [95 % CI]", "true gap [95 % CI]", "why")
    )
    intro = (
        f"<p>Each variant's learner against the reference ({_e(what)}), both scored under the "
        "variant's reward (proxy) and the true metric. Gaps are learner − reference. "
        "<em>reward</em>: not below on the proxy, below on the true metric (fix the reward); "
        "<em>algorithm</em>: below on both (more exploration, budget or tuning); "
        "<em>neither</em>: not below on either; otherwise <em>inconclusive</em>.</p>"
    )
    return f"{intro}<table><thead><tr>{head}</tr></thead><tbody>{''.join(rows)}</tbody></table>"
