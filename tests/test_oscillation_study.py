"""Oscillation inside a study: a RunResult's action trace reaches the red flag and the report.

Trainers record ``extra["oscillation_signal"]``: one entry per final-evaluation episode, each a
list of per-step actions (a float for 1-D actions, a list of floats for multi-dimensional ones).
"""

from __future__ import annotations

import re
from typing import Any

import numpy as np
import pytest

import rewardlab as rl
from rewardlab.study.summary import summarize
from rewardlab.study.types import EvalPoint, RunResult

STEPS = list(range(100, 2001, 100))


def _run(variant: str, seed: int, trace: Any) -> RunResult:
    rng = np.random.default_rng(seed)
    true = np.clip(np.linspace(0.0, 0.8, len(STEPS)) + rng.normal(0, 0.02, len(STEPS)), 0, 1)
    curve = [
        EvalPoint(s, float(t), float(t), float(t), 50.0, 5, {"task": float(t)})
        for s, t in zip(STEPS, true, strict=True)
    ]
    final = {"train": curve[-1]}
    return RunResult(
        variant, seed, "finished", curve, final, [], 1.0, None, {"oscillation_signal": trace}
    )


def _smooth(seed: int, n: int = 200) -> list[float]:
    rng = np.random.default_rng(seed)
    x = np.zeros(n)
    for i in range(1, n):
        x[i] = 0.95 * x[i - 1] + 0.1 * rng.normal()
    return x.tolist()


def _jitter(seed: int, n: int = 200) -> list[list[float]]:
    rng = np.random.default_rng(seed)
    t = np.arange(n)
    flip = np.where(t % 3 < 1.5, 1.0, -1.0) + 0.3 * rng.normal(size=n)  # period-3 jitter
    return np.stack([_smooth(seed + 7, n), flip], axis=1).tolist()  # 2-D action, dim 1 twitches


@pytest.fixture(scope="module")
def summary() -> dict[str, Any]:
    runs = {
        "smooth": [_run("smooth", k, [_smooth(k), _smooth(k + 50)]) for k in range(3)],
        "jitter": [_run("jitter", k, [_jitter(k), _jitter(k + 50)]) for k in range(3)],
    }
    spec = {"name": "osc", "true_metric": {"kind": "success"}}
    return summarize(runs, "smooth", spec=spec, versions={"rewardlab": "x"}, n_boot=200)


def _flag(s: dict[str, Any], v: str) -> dict[str, Any]:
    return {f["key"]: f for f in s["variants"][v]["red_flags"]}["oscillation"]


def test_the_red_flag_is_measured_from_the_action_traces(summary: dict[str, Any]) -> None:
    jit, smo = _flag(summary, "jitter"), _flag(summary, "smooth")
    assert jit["measured"] and jit["fired"] and jit["value"] == 1.0
    assert smo["measured"] and not smo["fired"] and smo["value"] == 0.0
    osc = [e for e in summary["variants"]["jitter"]["findings"] if e["detector"] == "oscillation"]
    assert len(osc) == 3
    d = osc[0]["finding"]["details"]
    # 2 episodes x 2 action dimensions, Bonferroni over the 4 series; dim 1 is the twitching one
    assert d["series_tested"] == 4 and d["dimension"] == 1 and d["frequency_arm_fired"]
    assert d["tested_period"] == pytest.approx(3.0, abs=0.05)


def test_the_most_oscillating_run_carries_its_trace_and_spectrum(summary: dict[str, Any]) -> None:
    osc = [e for e in summary["variants"]["jitter"]["findings"] if e["detector"] == "oscillation"]
    traced = [e for e in osc if "trace" in e]
    assert len(traced) == 1
    tr = traced[0]["trace"]
    assert tr["dimension"] == 1 and len(tr["signal"]) == 200
    sp = tr["spectrum"]
    k = int(np.argmax(sp["power"]))
    assert sp["frequencies"][k] == pytest.approx(1 / 3, abs=0.01)
    assert sp["power"][k] > sp["critical"]
    assert sp["min_frequency"] == pytest.approx(1 / 12)


def test_the_report_shows_the_oscillation_figure(summary: dict[str, Any]) -> None:
    pytest.importorskip("matplotlib")
    from rewardlab.report.html import render_html

    html = render_html(summary)
    section = re.search(r'<section id="oscillation">(.*?)</section>', html, re.S)
    assert section is not None and "Action oscillation" in section.group(1)
    assert "data:image/png;base64," in section.group(1)


def test_a_flat_trace_is_one_episode_and_short_episodes_are_refused() -> None:
    t = np.arange(60)
    flat = rl.detect.oscillation_episodes(list(np.where(t % 2 == 0, 1.0, -1.0)))
    assert flat.detected and flat.details["series_tested"] == 1
    with pytest.raises(rl.errors.InvalidParameterError, match="no episode has 20 or more steps"):
        rl.detect.oscillation_episodes([[0.1] * 5])
