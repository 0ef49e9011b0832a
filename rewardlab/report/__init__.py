"""Study reports: a self-contained HTML page, ``summary.json`` and a terminal table.

- :func:`write_report` — ``report.html`` (plots as embedded PNG, no network needed) and
  ``summary.json`` from a summary of :func:`rewardlab.study.summary.summarize`;
- :func:`terminal_table` — the results table as text, for the end of a study run.

Plots need the ``report`` extra (``pip install 'rewardlab[report]'``: matplotlib, rich), imported
only when used; without it the report is written with tables only.
"""

from __future__ import annotations

from rewardlab.report.html import render_html, write_report
from rewardlab.report.terminal import terminal_table

__all__ = ["render_html", "terminal_table", "write_report"]
