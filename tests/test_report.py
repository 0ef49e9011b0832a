"""rewardlab.report: the HTML page, summary.json and the terminal table from a study summary."""

from __future__ import annotations

import base64
import html
import json
import sys
from html.parser import HTMLParser
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import rewardlab.report.formatting as fmt
from rewardlab.report import render_html, terminal_table, write_report
from rewardlab.report.html import SECTIONS
from rewardlab.study.summary import summarize
from rewardlab.study.types import EvalPoint, RunResult

EVIL = "<script>alert(1)</script>"
DOLLAR = "cost $5 & _more"
STEPS = [100, 200, 300, 400]


def _run(variant: str, seed: int, curve: list[float], shifted: float | None = None) -> RunResult:
    pts = [
        EvalPoint(
            step=s,
            true_metric=v,
            proxy_return=2 * v,
            env_return=v,
            episode_length=10.0,
            episodes=5,
        )
        for s, v in zip(STEPS, curve, strict=True)
    ]
    final = {"train": pts[-1]}
    if shifted is not None:
        final["map <b>2</b>"] = EvalPoint(STEPS[-1], shifted, 0.0, shifted, 10.0, 5)
    return RunResult(variant, seed, "finished", pts, final)


def _summary() -> dict[str, Any]:
    # Final scores by hand: sparse 0.1, 0.2, 0.3, 0.4 -> IQM 0.25, mean 0.25;
    # EVIL 0.6, 0.7, 0.8, 0.9 -> IQM 0.75; DOLLAR 0.5 on every seed.
    results = {
        "sparse": [_run("sparse", k, [0.0, 0.0, 0.05, 0.1 * (k + 1)], 0.1) for k in range(4)],
        EVIL: [_run(EVIL, k, [0.1, 0.4, 0.6, 0.6 + 0.1 * k], 0.1) for k in range(4)],
        DOLLAR: [_run(DOLLAR, k, [0.1, 0.3, 0.5, 0.5], 0.5) for k in range(4)],
    }
    results["sparse"].append(
        RunResult("sparse", 7, "failed", error="Traceback\n  ...\nRuntimeError: <i>nan</i> loss")
    )
    spec = {
        "name": f"study {EVIL}",
        "env": {"id": "FrozenLake-v1", "kwargs": {"map_name": "8x8"}},
        "budget": 400,
        "seeds": [0, 1, 2, 3, 7],
        "trainer": "tabular_q",
        "true_metric": {"kind": "success"},
        "variants": {EVIL: {"reward": EVIL}},
    }
    verify = {
        "sparse": {"invariant": True, "regret": 0.0},
        EVIL: {"invariant": False, "regret": 0.42},
    }
    versions = {"rewardlab": "0.1.0", "numpy": np.__version__, EVIL: "1"}
    diagnose = {"sparse": _diagnosis(), EVIL: {"error": f"task term missing: {EVIL}"}}
    return summarize(
        results, "sparse", spec=spec, versions=versions, verify=verify, diagnose=diagnose
    )


def _diagnosis() -> dict[str, Any]:
    """A real rl.diagnose result: FrozenLake 8x8, 50 random episodes."""
    import gymnasium as gym

    import rewardlab as rl

    env = gym.make("FrozenLake-v1", map_name="8x8")
    reward = rl.Reward({"task": rl.terms.EnvReward()})
    return rl.diagnose(env, reward, episodes=50, seed=0).to_dict()


class _Page(HTMLParser):
    """Collects section ids, text per section, table rows (cell texts) per section, and images."""

    def __init__(self) -> None:
        super().__init__()
        self.section: str | None = None
        self.text: dict[str, list[str]] = {}
        self.rows: dict[str, list[list[str]]] = {}
        self.images: dict[str, list[dict[str, str | None]]] = {}
        self.tags: list[str] = []
        self._cell: list[str] | None = None
        self._row: list[str] | None = None

    def handle_starttag(self, tag: str, attrs: list[tuple[str, str | None]]) -> None:
        a = dict(attrs)
        self.tags.append(tag)
        if tag == "section":
            self.section = a.get("id")
            assert self.section is not None
            self.text[self.section], self.rows[self.section] = [], []
            self.images[self.section] = []
        elif tag == "tr":
            self._row = []
        elif tag in ("td", "th"):
            self._cell = []
        elif tag == "img" and self.section is not None:
            self.images[self.section].append(a)

    def handle_endtag(self, tag: str) -> None:
        if tag in ("td", "th") and self._cell is not None and self._row is not None:
            self._row.append("".join(self._cell).strip())
            self._cell = None
        elif tag == "tr" and self._row is not None and self.section is not None:
            self.rows[self.section].append(self._row)
            self._row = None
        elif tag == "section":
            self.section = None

    def handle_data(self, data: str) -> None:
        if self.section is not None:
            self.text[self.section].append(data)
        if self._cell is not None:
            self._cell.append(data)


def _parse(page: str) -> _Page:
    p = _Page()
    p.feed(page)
    return p


@pytest.fixture(scope="module")
def summary() -> dict[str, Any]:
    return _summary()


@pytest.fixture(scope="module")
def written(summary: dict[str, Any], tmp_path_factory: pytest.TempPathFactory) -> Path:
    pytest.importorskip("matplotlib")
    return write_report(summary, tmp_path_factory.mktemp("report"))


def _row(page: _Page, section: str, first: str) -> list[str]:
    rows = [r for r in page.rows[section] if r and r[0] == first]
    assert len(rows) == 1, (first, page.rows[section])
    return rows[0]


def test_report_files_and_sections(written: Path, summary: dict[str, Any]) -> None:
    assert written.name == "report.html"
    assert json.loads((written.parent / "summary.json").read_text()) == summary
    page = _parse(written.read_text(encoding="utf-8"))
    assert list(page.text) == list(SECTIONS)


def test_report_results_table_numbers(written: Path, summary: dict[str, Any]) -> None:
    page = _parse(written.read_text(encoding="utf-8"))
    header = page.rows["results"][0]
    assert header[:4] == [
        "variant",
        "runs ok / failed",
        "final IQM [95 % CI]",
        "final mean [95 % CI]",
    ]
    sparse = _row(page, "results", "sparse")
    assert sparse[1] == "4 / 1"
    assert sparse[2].startswith("0.25 [") and sparse[3].startswith("0.25 [")
    assert sparse[4] == "baseline" and sparse[8] == "invariant"
    evil = _row(page, "results", EVIL)
    v = summary["variants"][EVIL]
    assert evil[2] == fmt.ci(v["final"]["iqm"]) and evil[2].startswith("0.75 [")
    assert evil[3] == fmt.ci(v["final"]["mean"])
    # EVIL beats sparse on every pair of seeds: P = 1 with a degenerate interval
    assert evil[4] == "1 [1, 1]"
    assert evil[8] == "NOT invariant (regret 0.42)"
    assert evil[5] == fmt.steps(v["steps_to"]["50"])
    assert evil[7] == fmt.seed_std(v["seed_variance"])
    dollar = _row(page, "results", DOLLAR)
    assert dollar[2] == "0.5 [0.5, 0.5]" and dollar[4] == "1 [1, 1]"
    assert dollar[7] == "0 (CV 0)"
    # best variant: EVIL, thresholds 0.375 / 0.675
    text = "".join(page.text["results"])
    assert "0.375" in text and "0.675" in text


def test_report_overview_spec_versions_failed(written: Path, summary: dict[str, Any]) -> None:
    page = _parse(written.read_text(encoding="utf-8"))
    overview = dict((r[0], r[1]) for r in page.rows["overview"][1:])
    assert overview["study"] == f"study {EVIL}"
    assert overview["environment"] == "FrozenLake-v1(map_name='8x8')"
    assert overview["budget (env steps)"] == "400"
    assert overview["seeds"] == "5: 0, 1, 2, 3, 7"
    assert overview["baseline"] == "sparse"
    assert overview["true metric"] == "success"
    assert overview["runs"] == "12 finished, 1 failed, 13 in all"
    failed = page.rows["failed-runs"]
    assert failed[1] == ["sparse", "7", "RuntimeError: <i>nan</i> loss"]
    raw = written.read_text(encoding="utf-8")
    spec_html = raw.split('<section id="spec">', 1)[1].split("<pre>", 1)[1].split("</pre>", 1)[0]
    assert json.loads(html.unescape(spec_html)) == summary["spec"]
    assert _row(page, "versions", "numpy")[1] == np.__version__


def test_report_red_flags_and_findings(written: Path, summary: dict[str, Any]) -> None:
    page = _parse(written.read_text(encoding="utf-8"))
    header = page.rows["red-flags"][0]
    assert header == [
        "flag",
        "variant",
        "fired",
        "value",
        "threshold",
        "rule",
        "cause",
        "fix",
        "detail",
    ]
    rows = page.rows["red-flags"][1:]
    verify_rows = [r for r in rows if r[0].startswith("shaping is not policy-invariant")]
    evil = next(r for r in verify_rows if r[1] == EVIL)
    assert evil[2] == "FIRED" and evil[3] == "0.42" and evil[4] == "0"
    gen = next(r for r in rows if r[0].startswith("good on training env") and r[1] == EVIL)
    flag = {f["key"]: f for f in summary["variants"][EVIL]["red_flags"]}["generalization"]
    assert gen[3] == fmt.num(flag["value"]) and gen[4] == "0.25" and gen[6] == "reward hacking"
    osc = next(r for r in rows if r[0] == "agent oscillates or twitches" and r[1] == "sparse")
    assert osc[2] == "not measured"
    findings = "".join(page.text["findings"])
    assert "proxy_gap" in findings and "generalization_gap" in findings
    gen_rows = page.rows["generalization-gap"]
    assert [EVIL, "map <b>2</b>", "4"] == _row(page, "generalization-gap", EVIL)[:3]
    assert len(gen_rows) == 4


def test_report_plots_are_embedded_png(written: Path) -> None:
    page = _parse(written.read_text(encoding="utf-8"))
    for sid in ("learning-curves", "final-performance", "probability-of-improvement"):
        (img,) = page.images[sid]
        src = img["src"] or ""
        assert src.startswith("data:image/png;base64,")
        assert base64.b64decode(src.split(",", 1)[1])[:8] == b"\x89PNG\r\n\x1a\n"
    assert len(page.images["generalization-gap"]) == 1


def test_report_is_self_contained_and_escaped(written: Path) -> None:
    raw = written.read_text(encoding="utf-8")
    assert "<script" not in raw.lower()
    assert "&lt;script&gt;alert(1)&lt;/script&gt;" in raw
    assert "<link" not in raw and "http://" not in raw and "https://" not in raw
    assert "<b>2</b>" not in raw and "<i>nan</i>" not in raw
    page = _parse(raw)
    assert set(page.tags) <= {
        "html", "head", "meta", "title", "style", "body", "h1", "h2", "h3", "nav", "a", "p", "b",
        "section", "table", "thead", "tbody", "tr", "th", "td", "span", "img", "pre", "code",
    }  # fmt: skip


def test_report_without_matplotlib(
    summary: dict[str, Any], monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setitem(sys.modules, "matplotlib", None)
    raw = render_html(summary)
    page = _parse(raw)
    assert list(page.text) == list(SECTIONS)
    assert not any(page.images.values())
    assert "pip install 'rewardlab[report]'" in raw.replace("&#x27;", "'")
    # the learning curves fall back to tables with the IQM at each step
    last = [r for r in page.rows["learning-curves"] if r[0] == "400"]
    assert [r[1].split(" [")[0] for r in last] == ["0.25", "0.75", "0.5"]
    assert _row(page, "results", "sparse")[2].startswith("0.25 [")
    assert "<script" not in raw.lower()


def test_terminal_table_plain_and_rich(summary: dict[str, Any]) -> None:
    plain = terminal_table(summary, use_rich=False)
    lines = plain.splitlines()
    assert lines[0].split()[:2] == ["variant", "ok/failed"]
    evil = next(ln for ln in lines if ln.startswith(EVIL))
    assert fmt.ci(summary["variants"][EVIL]["final"]["iqm"]) in evil
    assert "NOT invariant (regret 0.42)" in evil
    assert "best: " + EVIL in plain and "RuntimeError: <i>nan</i> loss" in plain
    assert "red flags:" in plain
    pytest.importorskip("rich")
    fancy = terminal_table(summary, width=200)
    assert fmt.ci(summary["variants"]["sparse"]["final"]["iqm"]) in fancy
    assert EVIL in fancy


def test_terminal_table_does_not_interpret_markup() -> None:
    pytest.importorskip("rich")
    s = {
        "baseline": "[bold]b[/bold]",
        "best": {},
        "variants": {"[bold]b[/bold]": {"runs": {"finished": 1, "failed": 0}}},
    }
    assert "[bold]b[/bold]" in terminal_table(s, width=200)


def test_report_diagnostics_per_variant(written: Path, summary: dict[str, Any]) -> None:
    page = _parse(written.read_text(encoding="utf-8"))
    assert page.rows["diagnostics"][0] == [
        "variant",
        "recommendation",
        "rule",
        "random-policy success [95 % CI]",
        "task non-zero (steps)",
        "episode length",
        "reasons",
    ]
    d = summary["variants"]["sparse"]["diagnose"]
    assert d["recommendation"] == "hybrid" and d["success"]["successes"] == 0
    sparse = _row(page, "diagnostics", "sparse")
    assert sparse[1] == "hybrid" and sparse[2] == d["rule"]
    ci = f"[{fmt.pct(d['success']['low'])}, {fmt.pct(d['success']['high'])}]"
    assert sparse[3] == f"0 % {ci} (0/50 episodes)"
    assert sparse[4] == f"{fmt.pct(d['credit_window']['task_nonzero_fraction'])} (task)"
    el = d["episode_length"]
    assert sparse[5].startswith(f"mean {fmt.num(el['mean'])}, median {fmt.num(el['median'])}")
    assert sparse[6] == "; ".join(d["reasons"]) and d["reasons"]
    evil = _row(page, "diagnostics", EVIL)
    assert evil[1] == "not diagnosed" and evil[2] == f"task term missing: {EVIL}"
    assert not [r for r in page.rows["diagnostics"] if r[0] == DOLLAR]  # none recorded
    assert "hybrid:" in "".join(page.text["diagnostics"])  # the label's meaning
    assert summary["diagnose"]["sparse"] == d


def test_report_without_diagnostics(summary: dict[str, Any]) -> None:
    old_store = {
        **summary,
        "variants": {k: {**v, "diagnose": None} for k, v in summary["variants"].items()},
    }
    page = _parse(render_html(old_store))  # a store written before diagnose existed
    assert list(page.text) == list(SECTIONS)
    assert "".join(page.text["diagnostics"]).strip().endswith("No diagnostics recorded.")
