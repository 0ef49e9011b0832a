"""Study reports: a self-contained HTML page, ``summary.json`` and a terminal table.

- :func:`write_report` — ``report.html`` (plots as embedded PNG, no network needed) and
  ``summary.json`` from a summary of :func:`rewardlab.study.summary.summarize`;
- :func:`terminal_table` — the results table as text, for the end of a study run.

Plots need the ``report`` extra (``pip install 'rewardlab[report]'``: matplotlib, rich), imported
only when used; without it the report is written with tables only.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from rewardlab.lazy import lazy_exports

if TYPE_CHECKING:
    from rewardlab.report.html import render_html, write_report
    from rewardlab.report.terminal import terminal_table

__getattr__, __dir__ = lazy_exports(__name__, __file__)

__all__ = ["render_html", "terminal_table", "write_report"]
