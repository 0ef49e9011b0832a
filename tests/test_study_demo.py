"""`rewardlab demo` end to end (CI runs it); an SB3 study whose reward terms reach the store."""

from __future__ import annotations

import html
import json
import re

import pytest

import rewardlab as rl
from rewardlab.cli import main
from rewardlab.study.store import Store


@pytest.mark.slow
def test_demo_writes_report_with_its_sections_and_numbers(tmp_path, capsys):
    out = tmp_path / "demo"
    assert main(["demo", "--out", str(out), "--workers", "2"]) == 0
    printed = capsys.readouterr()
    assert f"report: {(out / 'report.html').resolve()}" in printed.out
    assert "runs" in printed.err  # the progress bar
    summary = json.loads((out / "summary.json").read_text())
    variants = summary["variants"]
    assert set(variants) == {"sparse", "shaped", "progress_bonus", "shaped_clipped"}
    assert all(v["runs"]["finished"] == 16 for v in variants.values())
    verify = summary["verify"]
    assert verify["sparse"]["invariant"] and verify["shaped"]["invariant"]
    assert not verify["progress_bonus"]["invariant"] and verify["progress_bonus"]["cycles"] >= 1
    assert not verify["shaped_clipped"]["invariant"] and verify["shaped_clipped"]["regret"] > 0.1
    # the hack and the clip destroy the true metric; potential-based shaping does not
    final = {k: v["final"]["iqm"]["point"] for k, v in variants.items()}
    assert final["progress_bonus"] < 0.1 and final["shaped_clipped"] < 0.1
    assert final["shaped"] > 0.4 and final["sparse"] > 0.4
    # reward or algorithm? against the sparse runs (trained on the true reward itself)
    verdicts = {k: v["verdict"] for k, v in summary["bottleneck"]["variants"].items()}
    assert verdicts["progress_bonus"] == "reward" and verdicts["shaped_clipped"] == "reward"
    assert verdicts["shaped"] in ("neither", "inconclusive")
    page = (out / "report.html").read_text()
    for section in (
        "overview",
        "results",
        "bottleneck",
        "learning-curves",
        "final-performance",
        "probability-of-improvement",
        "red-flags",
        "findings",
        "spec",
        "versions",
    ):
        assert f'id="{section}"' in page
    assert page.count("data:image/png;base64,") >= 3  # plots are embedded, not linked
    # the agent, shown: each variant's first and median seed as text-frame animations
    videos = page[page.index('id="videos"') : page.index('id="findings"')]
    assert videos.count("data:image/webp;base64,") + videos.count("data:image/gif;base64,") >= 4
    assert "video unavailable" not in videos
    assert not re.search(r'<(script|link)\b|src="http', page)  # self-contained
    results = page[page.index('id="results"') : page.index('id="learning-curves"')]
    for name, value in final.items():
        row = results[results.index(f"<td>{html.escape(name)}</td>") :]
        ci = variants[name]["final"]["iqm"]
        cells = re.findall(r"<td>(.*?)</td>", row.split("</tr>")[0])
        # columns: variant, runs ok/failed, final IQM [CI], final mean [CI], ...
        assert cells[2] == f"{value:.3g} [{ci['low']:.3g}, {ci['high']:.3g}]", (name, cells)


def test_sb3_study_terms_reach_the_store(tmp_path):
    pytest.importorskip("stable_baselines3")
    reward = {
        "terms": {"task": {"type": "env_reward"}, "alive": {"type": "alive_bonus", "bonus": 0.5}}
    }
    study = rl.Study(
        env="CartPole-v1",
        variants={"alive": reward},
        trainer="sb3",
        hyperparams={"algo": "A2C", "n_steps": 8},
        seeds=1,
        budget=256,
        evaluation={"every": 128, "episodes": 2},
        true_metric="env_reward",
    )
    res = rl.run_study(study, workers=1, out=tmp_path, progress=False, report=False)
    assert res.results[0].status == "finished", res.results[0].error
    with Store.open(tmp_path) as store:
        stored = store.results()[0]
    assert stored.train_episodes
    for episode in stored.train_episodes:
        terms = episode["term_returns"]
        assert set(terms) == {"task", "alive"}
        assert terms["alive"] == pytest.approx(0.5 * episode["length"]) or terms["alive"] == (
            pytest.approx(0.5 * (episode["length"] - 1))
        )
    assert [p.step for p in stored.curve] == [128, 256]
