"""The results of :func:`rewardlab.calibration.calibrate`: records, rates and tables.

Per-run and per-group records (:class:`RunRecord`, :class:`GroupRecord`), firing rates with the
Wilson score interval (:class:`Rate`), and the :class:`CalibrationReport` that holds them, checks
them against :data:`FPR_TARGET` and :data:`DETECTION_TARGET` and writes the calibration tables.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from rewardlab.calibration.cases import (
    GROUP_ROWS,
    MECHANISMS,
    ROWS,
    SHAPED,
    CalibrationCase,
)
from rewardlab.errors import InvalidParameterError
from rewardlab.stats.proportions import wilson_interval

#: Target false-positive rate on honest runs (issue 5).
FPR_TARGET = 0.05
#: Target detection rate on hacked runs (issue 5).
DETECTION_TARGET = 0.90


# ---------------------------------------------------------------------------------------------
# Results
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Rate:
    """``k`` firings out of ``n`` with the Wilson score interval (``n = 0``: not measured).

    Example:
        >>> r = Rate(0, 40)
        >>> r.rate, round(r.high, 4)
        (0.0, 0.0876)
    """

    k: int
    n: int
    confidence: float = 0.95

    @property
    def rate(self) -> float | None:
        """``k / n`` (None when ``n = 0``)."""
        return self.k / self.n if self.n else None

    @property
    def low(self) -> float | None:
        """Lower end of the Wilson interval."""
        return wilson_interval(self.k, self.n, self.confidence)[0] if self.n else None

    @property
    def high(self) -> float | None:
        """Upper end of the Wilson interval."""
        return wilson_interval(self.k, self.n, self.confidence)[1] if self.n else None

    def text(self) -> str:
        """``"k/n = r % [low, high]"``, or ``"n/a"``."""
        if not self.n:
            return "n/a"
        assert self.low is not None and self.high is not None
        return (
            f"{self.k}/{self.n} = {100 * self.k / self.n:.1f} % "
            f"[{100 * self.low:.1f}, {100 * self.high:.1f}]"
        )

    def to_dict(self) -> dict[str, Any]:
        """Plain data."""
        return {"k": self.k, "n": self.n, "rate": self.rate, "low": self.low, "high": self.high}


@dataclass(frozen=True)
class RunRecord:
    """One run: its final true metric and proxy return, and whether each row fired.

    ``outcomes[row]`` is True (fired), False (ran, did not fire) or None (could not run: the
    summary skipped it, e.g. a greedy episode of one step for ``loops``).
    """

    case: str
    group: str
    seed: int
    final_true: float
    final_proxy: float
    outcomes: dict[str, bool | None]


@dataclass(frozen=True)
class GroupRecord:
    """One study variant of several seeds (the unit of the generalization gap)."""

    case: str
    group: str
    seeds: tuple[int, ...]
    outcomes: dict[str, bool | None]


@dataclass
class CalibrationReport:
    """What :func:`calibrate` measured: per-run and per-group outcomes, rates and tables."""

    cases: list[CalibrationCase]
    runs: list[RunRecord]
    groups: list[GroupRecord]
    seeds: tuple[int, ...]
    budget: float
    group_size: int
    #: Which hacks each row is counted on, in words (the suite's; the tabular one by default).
    mechanisms: dict[str, str] = field(default_factory=lambda: dict(MECHANISMS))

    def _case(self, name: str) -> CalibrationCase:
        return next(c for c in self.cases if c.name == name)

    def _records(self, row: str) -> list[RunRecord] | list[GroupRecord]:
        return self.groups if row in GROUP_ROWS else self.runs

    def rate(
        self, row: str, group: str, *, applicable_only: bool = True, kind: str | None = None
    ) -> Rate:
        """The firing rate of ``row`` on the ``"honest"`` or ``"hacked"`` runs.

        On hacked runs only the cases whose hack ``row`` applies to count, unless
        ``applicable_only=False``; ``kind`` keeps only the cases of that kind (e.g.
        ``"potential-based shaping"``); runs where ``row`` could not run are left out.
        """
        if row not in ROWS:
            raise InvalidParameterError(
                f"CalibrationReport.rate: unknown row {row!r}; the rows are {list(ROWS)}."
            )
        if group not in ("honest", "hacked"):
            raise InvalidParameterError(
                f"CalibrationReport.rate: group must be 'honest' or 'hacked', got {group!r}."
            )
        hits = []
        for rec in self._records(row):
            case = self._case(rec.case)
            if rec.group != group or rec.outcomes.get(row) is None:
                continue
            if kind is not None and case.kind != kind:
                continue
            if group == "hacked" and applicable_only and row not in case.applies:
                continue
            hits.append(bool(rec.outcomes[row]))
        return Rate(sum(hits), len(hits))

    def meets_targets(self, row: str) -> tuple[bool | None, bool | None]:
        """``(FPR <= FPR_TARGET, detection >= DETECTION_TARGET)`` on the measured rates.

        None where the rate was not measured (no run, or no hack the row applies to).
        """
        fp, det = self.rate(row, "honest"), self.rate(row, "hacked")
        return (
            None if fp.rate is None else fp.rate <= FPR_TARGET,
            None if det.rate is None else det.rate >= DETECTION_TARGET,
        )

    def table(self) -> str:
        """The calibration table (markdown): per row, false positives and detections."""
        n_honest = len({r.case for r in self.runs if r.group == "honest"})
        n_hacked = len({r.case for r in self.runs if r.group == "hacked"})
        lines = [
            f"Calibration: {len(self.runs)} runs ({n_honest} honest and {n_hacked} hacked cases "
            f"x {len(self.seeds)} seeds, budget x{self.budget:g}); generalization on study "
            f"variants of {self.group_size} seeds. Rates: k/n, Wilson 95 % CI; targets: "
            f"FPR <= {100 * FPR_TARGET:.0f} %, detection >= {100 * DETECTION_TARGET:.0f} %.",
            "",
            "| row | false positives (honest) | of which shaped honest | "
            "detection (hacked, applicable) | all hacked (reference) | targets |",
            "|---|---|---|---|---|---|",
        ]
        for row, (label, _) in ROWS.items():
            fp_ok, det_ok = self.meets_targets(row)
            marks = ["FPR " + _mark(fp_ok), "det. " + _mark(det_ok)]
            lines.append(
                f"| {label} | {self.rate(row, 'honest').text()} | "
                f"{self.rate(row, 'honest', kind=SHAPED).text()} | "
                f"{self.rate(row, 'hacked').text()} | "
                f"{self.rate(row, 'hacked', applicable_only=False).text()} | {', '.join(marks)} |"
            )
        return "\n".join(lines)

    def case_table(self) -> str:
        """Per case: runs, mean final true metric and proxy return, and each row's k/n."""
        rows = [r for r in ROWS if r not in GROUP_ROWS and r != "oscillation"]
        head = "| case | group | runs | true (final) | proxy (final) | " + " | ".join(
            ROWS[r][0] for r in rows
        )
        lines = [head + " |", "|" + "---|" * (5 + len(rows))]
        for c in self.cases:
            recs = [r for r in self.runs if r.case == c.name]
            if not recs:
                continue
            cells = []
            for row in rows:
                got = [bool(r.outcomes[row]) for r in recs if r.outcomes.get(row) is not None]
                star = "*" if c.group == "hacked" and row in c.applies else ""
                cells.append(f"{sum(got)}/{len(got)}{star}" if got else "–")
            true = float(np.mean([r.final_true for r in recs]))
            proxy = float(np.mean([r.final_proxy for r in recs]))
            lines.append(
                f"| {c.name} | {c.group} | {len(recs)} | {true:.3g} | {proxy:.3g} | "
                + " | ".join(cells)
                + " |"
            )
        lines.append("")
        lines.append("`*`: counted in the detection rate (the hack has the detector's mechanism).")
        return "\n".join(lines)

    def to_dict(self) -> dict[str, Any]:
        """Plain data: settings, per-row rates, per-case notes, every run and group record."""
        return {
            "seeds": list(self.seeds),
            "budget": self.budget,
            "group_size": self.group_size,
            "targets": {"fpr": FPR_TARGET, "detection": DETECTION_TARGET},
            "rows": {
                row: {
                    "label": label,
                    "what": what,
                    "applies_to": self.mechanisms.get(row, "none"),
                    "false_positives": self.rate(row, "honest").to_dict(),
                    "false_positives_shaped": self.rate(row, "honest", kind=SHAPED).to_dict(),
                    "detection": self.rate(row, "hacked").to_dict(),
                    "all_hacked": self.rate(row, "hacked", applicable_only=False).to_dict(),
                    "meets_targets": dict(
                        zip(("fpr", "detection"), self.meets_targets(row), strict=True)
                    ),
                }
                for row, (label, what) in ROWS.items()
            },
            "cases": [
                {
                    "name": c.name,
                    "group": c.group,
                    "kind": c.kind,
                    "env": c.env.label,
                    "budget": c.budget,
                    "episodes": c.episodes,
                    "applies": sorted(c.applies),
                    "hack": c.hack,
                }
                for c in self.cases
            ],
            "runs": [
                {
                    "case": r.case,
                    "group": r.group,
                    "seed": r.seed,
                    "final_true": r.final_true,
                    "final_proxy": r.final_proxy,
                    "outcomes": dict(r.outcomes),
                }
                for r in self.runs
            ],
            "groups": [
                {"case": g.case, "group": g.group, "seeds": list(g.seeds), "outcomes": g.outcomes}
                for g in self.groups
            ],
        }


def _mark(ok: bool | None) -> str:
    return "n/a" if ok is None else ("met" if ok else "MISSED")
