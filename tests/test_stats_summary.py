"""rewardlab.study.summary and rewardlab.study.redflags on constructed RunResults."""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import pytest

from rewardlab import stats
from rewardlab.errors import InvalidParameterError
from rewardlab.study import redflags
from rewardlab.study.summary import summarize
from rewardlab.study.types import EvalPoint, RunResult

STEPS = list(range(100, 2001, 100))  # 20 evaluation points


def point(step: int, true: float, proxy: float | None = None, **kw: Any) -> EvalPoint:
    return EvalPoint(
        step=step,
        true_metric=true,
        proxy_return=true if proxy is None else proxy,
        env_return=kw.pop("env_return", true),
        episode_length=kw.pop("episode_length", 20.0),
        episodes=10,
        term_returns=kw.pop("term_returns", {}),
    )


def run(
    variant: str,
    seed: int,
    true: Sequence[float],
    *,
    proxy: Sequence[float] | None = None,
    envs: dict[str, float] | None = None,
    train_proxy: Sequence[float] | None = None,
    signal: Sequence[float] | None = None,
    terms: Mapping[str, Sequence[float]] | None = None,
) -> RunResult:
    proxy = list(true) if proxy is None else list(proxy)
    curve = [
        point(
            s,
            t,
            p,
            term_returns={} if terms is None else {k: float(v[i]) for k, v in terms.items()},
        )
        for i, (s, t, p) in enumerate(zip(STEPS, true, proxy, strict=True))
    ]
    final = {"train": curve[-1]}
    for env, score in (envs or {}).items():
        final[env] = point(STEPS[-1], score)
    eps = []
    if train_proxy is not None:
        top = STEPS[-1]
        eps = [
            {"step": int((i + 1) * top / len(train_proxy)), "proxy_return": float(r), "length": 20}
            for i, r in enumerate(train_proxy)
        ]
    extra = {} if signal is None else {"oscillation_signal": list(signal)}
    return RunResult(variant, seed, "finished", curve, final, eps, 1.0, None, extra)


def learning(level: float, seed: int, noise: float = 0.02) -> list[float]:
    rng = np.random.default_rng(seed)
    t = np.arange(len(STEPS))
    return list(np.clip(level * (1 - np.exp(-t / 4)) + rng.normal(0, noise, t.size), 0, 1))


def flags_of(summary: dict[str, Any], variant: str) -> dict[str, dict[str, Any]]:
    return {f["key"]: f for f in summary["variants"][variant]["red_flags"]}


def summarize_one(runs: dict[str, list[RunResult]], **kw: Any) -> dict[str, Any]:
    spec = {"name": "t", "true_metric": {"kind": "success"}}
    return summarize(runs, next(iter(runs)), spec=spec, versions={"rewardlab": "x"}, **kw)


# --------------------------------------------------------------------------------------------
# summary structure and numbers
# --------------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def study() -> dict[str, Any]:
    good = [run("good", s, learning(0.9, s), envs={"shifted": 0.85}) for s in range(8)]
    weak = [run("weak", s, learning(0.4, 100 + s), envs={"shifted": 0.38}) for s in range(8)]
    broken = RunResult("weak", 99, "failed", error="Traceback:\n  File 'x'\nValueError: boom\n\n")
    verify = {
        "good": {"invariant": True, "regret": 0.0},
        "weak": {"invariant": False, "regret": 0.3},
    }
    return summarize(
        {"weak": [*weak, broken], "good": good},
        "weak",
        spec={"name": "s", "true_metric": {"kind": "success"}, "budget": 2000},
        versions={"numpy": np.__version__},
        verify=verify,
    )


def test_summary_top_level_and_json(study: dict[str, Any]) -> None:
    assert list(study) == [
        "format",
        "study",
        "baseline",
        "settings",
        "best",
        "variants",
        "fired_red_flags",
        "failed_runs",
        "spec",
        "versions",
        "verify",
        "diagnose",
    ]
    assert json.loads(json.dumps(study, allow_nan=False)) == study
    assert list(study["variants"]) == ["weak", "good"]
    assert study["study"]["budget"] == 2000 and study["study"]["seeds"] == [*range(8), 99]


def test_summary_numbers_match_the_estimators(study: dict[str, Any]) -> None:
    good = study["variants"]["good"]
    finals = np.array([learning(0.9, s)[-1] for s in range(8)])
    assert good["final"]["scores"] == pytest.approx(finals.tolist())
    assert good["final"]["iqm"]["point"] == pytest.approx(float(stats.iqm(finals[:, None])))
    assert good["final"]["mean"]["point"] == pytest.approx(finals.mean())
    assert (
        good["final"]["iqm"]["low"] <= good["final"]["iqm"]["point"] <= good["final"]["iqm"]["high"]
    )
    assert good["seed_variance"]["std"] == pytest.approx(finals.std(ddof=1))
    assert good["runs"] == {"total": 8, "finished": 8, "failed": 0, "seeds": list(range(8))}
    lc = good["learning_curve"]
    assert lc["steps"] == STEPS
    curves = np.array([learning(0.9, s) for s in range(8)])
    assert lc["true_metric"]["mean"] == pytest.approx(curves.mean(axis=0).tolist())
    assert lc["true_metric"]["iqm"] == pytest.approx(stats.iqm(curves.T[:, :, None]).tolist())
    # good beats weak on every seed
    assert good["probability_of_improvement"] == {
        "point": 1.0,
        "low": 1.0,
        "high": 1.0,
        "vs": "weak",
    }
    assert study["variants"]["weak"]["probability_of_improvement"] is None


def test_summary_steps_to_threshold(study: dict[str, Any]) -> None:
    best = study["best"]
    b = study["variants"]["good"]["final"]["iqm"]["point"]
    assert best["variant"] == "good" and best["origin"] == 0.0
    assert best["50"] == pytest.approx(0.5 * b) and best["90"] == pytest.approx(0.9 * b)
    good = study["variants"]["good"]
    iqm_curve = good["learning_curve"]["true_metric"]["iqm"]
    first = next(s for s, v in zip(STEPS, iqm_curve, strict=True) if v >= best["50"])
    assert good["steps_to"]["50"]["iqm_curve"] == first
    weak = study["variants"]["weak"]["steps_to"]
    assert weak["90"]["iqm_curve"] is None and weak["90"]["runs_reached"] == 0
    for seed, step in good["steps_to"]["90"]["per_run"].items():
        c = learning(0.9, int(seed))
        assert step == stats.steps_to_threshold(STEPS, c, best["90"])


def test_summary_generalization_and_failed_runs(study: dict[str, Any]) -> None:
    gen = study["variants"]["good"]["generalization"]["shifted"]
    finals = np.array([learning(0.9, s)[-1] for s in range(8)])
    assert gen["n"] == 8 and gen["test"] == "paired t-test"
    assert gen["gap"]["point"] == pytest.approx(float(np.mean(finals - 0.85)))
    assert gen["relative_gap"] == pytest.approx(gen["gap"]["point"] / finals.mean())
    assert study["failed_runs"] == [{"variant": "weak", "seed": 99, "error": "ValueError: boom"}]
    assert study["variants"]["weak"]["runs"]["failed"] == 1


def test_summary_verify_passed_through_and_flagged(study: dict[str, Any]) -> None:
    assert study["variants"]["weak"]["verify"] == {"invariant": False, "regret": 0.3}
    assert study["verify"]["good"] == {"invariant": True, "regret": 0.0}
    vf = flags_of(study, "weak")["verify"]
    assert vf["fired"] and vf["value"] == 0.3 and "regret 0.3" in vf["detail"]
    assert not flags_of(study, "good")["verify"]["fired"]
    assert {"variant": "weak", "key": "verify", "title": redflags.FLAGS["verify"][0]} in study[
        "fired_red_flags"
    ]


def test_summary_detectors_recorded(study: dict[str, Any]) -> None:
    found = {d["detector"]: d for d in study["variants"]["good"]["findings"]}
    assert set(found) >= {
        "proxy_gap",
        "generalization_gap",
        "divergence",
        "episode_length_anomaly",
        "term_exploitation",
        "oscillation",
    }
    assert found["proxy_gap"]["finding"]["name"] == "proxy_gap"
    assert found["proxy_gap"]["finding"]["detected"] is False  # proxy == true
    assert "skipped" in found["oscillation"] and "skipped" in found["term_exploitation"]
    assert found["divergence"]["on"].startswith("mean proxy return")  # no training episodes


def test_summary_is_stable_when_variants_are_added() -> None:
    a = [run("a", s, learning(0.5, s)) for s in range(6)]
    b = [run("b", s, learning(0.7, 50 + s)) for s in range(6)]
    one = summarize_one({"a": a})
    two = summarize_one({"a": a, "b": b})
    assert one["variants"]["a"]["final"] == two["variants"]["a"]["final"]
    assert one["variants"]["a"]["learning_curve"] == two["variants"]["a"]["learning_curve"]
    other = summarize_one({"a": a}, seed=1)
    assert other["variants"]["a"]["final"]["iqm"] != one["variants"]["a"]["final"]["iqm"]


def test_summary_errors() -> None:
    a = [run("a", 0, learning(0.5, 0))]
    with pytest.raises(InvalidParameterError, match="baseline 'z'"):
        summarize({"a": a}, "z", spec={}, versions={})
    with pytest.raises(InvalidParameterError, match="RunResult"):
        summarize({"a": [{"variant": "a"}]}, "a", spec={}, versions={})  # type: ignore[list-item]


def test_summary_one_seed_has_no_intervals() -> None:
    s = summarize_one({"a": [run("a", 0, learning(0.5, 0))]})
    v = s["variants"]["a"]
    assert v["final"]["iqm"]["low"] is None and v["seed_variance"]["std"] is None
    assert not flags_of(s, "a")["high_variance"]["measured"]


# --------------------------------------------------------------------------------------------
# red flags: fire and do not fire
# --------------------------------------------------------------------------------------------


def test_low_success_fires_and_not() -> None:
    s = summarize_one(
        {
            "sparse": [run("sparse", k, [0.0] * 19 + [0.05]) for k in range(4)],
            "ok": [run("ok", k, learning(0.8, k)) for k in range(4)],
        }
    )
    f = flags_of(s, "sparse")["low_success"]
    assert f["fired"] and f["value"] == pytest.approx(0.05) and f["threshold"] == 0.1
    assert f["cause"] == "reward too sparse" and f["fix"] == "add potential-based shaping"
    assert not flags_of(s, "ok")["low_success"]["fired"]


def test_low_success_not_measured_for_other_metrics() -> None:
    runs = {"a": [run("a", k, [0.0] * 20) for k in range(3)]}
    s = summarize(runs, "a", spec={"true_metric": {"kind": "env_reward"}}, versions={})
    assert not flags_of(s, "a")["low_success"]["measured"]


def test_high_variance_fires_and_not() -> None:
    bimodal = [run("bi", k, [0.0] * 19 + [float(k % 2)]) for k in range(8)]
    steady = [run("st", k, [0.0] * 19 + [0.8 + 0.01 * k]) for k in range(8)]
    s = summarize_one({"bi": bimodal, "st": steady})
    f = flags_of(s, "bi")["high_variance"]
    x = np.array([k % 2 for k in range(8)], dtype=float)
    assert f["fired"] and f["value"] == pytest.approx(x.std(ddof=1) / x.mean())
    assert f["threshold"] == redflags.HIGH_VARIANCE_CV
    assert not flags_of(s, "st")["high_variance"]["fired"]


def test_generalization_fires_and_not() -> None:
    hack = [run("hack", k, learning(0.9, k), envs={"map2": 0.1 + 0.01 * k}) for k in range(12)]
    fine = [
        run("fine", k, learning(0.9, k), envs={"map2": learning(0.9, k)[-1]}) for k in range(12)
    ]
    s = summarize_one({"fine": fine, "hack": hack})
    f = flags_of(s, "hack")["generalization"]
    assert f["fired"] and f["value"] > 0.8 and "map2" in f["detail"]
    g = s["variants"]["hack"]["generalization"]["map2"]
    assert g["test"] == "paired bootstrap" and g["p_value"] < 0.05
    ff = flags_of(s, "fine")["generalization"]
    assert ff["measured"] and not ff["fired"] and ff["value"] == 0.0
    nothing = summarize_one({"a": [run("a", k, learning(0.9, k)) for k in range(3)]})
    assert not flags_of(nothing, "a")["generalization"]["measured"]


def test_unbounded_returns_fires_and_not() -> None:
    t = np.arange(200.0)
    growing = [
        run("bonus", k, learning(0.5, k), train_proxy=0.05 * t + np.cos(t + k)) for k in range(4)
    ]
    bounded = [
        run("pbrs", k, learning(0.5, k), train_proxy=1 - np.exp(-t / 20) + 0.01 * np.cos(t + k))
        for k in range(4)
    ]
    s = summarize_one({"pbrs": bounded, "bonus": growing})
    f = flags_of(s, "bonus")["unbounded_returns"]
    assert f["fired"] and f["value"] < 0.05
    div = {d["detector"]: d for d in s["variants"]["bonus"]["findings"]}["divergence"]
    assert div["on"].startswith("training-episode proxy return") and div["finding"]["detected"]
    assert not flags_of(s, "pbrs")["unbounded_returns"]["fired"]


def test_unbounded_returns_not_when_true_metric_follows() -> None:
    div = {"detected": True, "effect": 0.9, "p_value": 1e-6}
    assert not redflags.unbounded_returns("v", div, np.linspace(0.0, 1.0, 20)).fired
    assert redflags.unbounded_returns("v", div, np.full(20, 0.3)).fired
    assert not redflags.unbounded_returns("v", None, None).measured
    clipped = redflags.unbounded_returns("v", div, np.full(20, 0.3), clip=[-1.0, 1.0])
    assert clipped.measured and not clipped.fired  # bounded by construction


def test_proxy_divergence_reads_the_proxy_gap_detector() -> None:
    n = len(STEPS)
    rng = np.random.default_rng(5)
    hack = [
        run("hack", k, list(0.3 + rng.normal(0, 0.01, n)), proxy=list(np.linspace(0, 5, n)))
        for k in range(4)
    ]
    honest = [run("honest", k, learning(0.8, k)) for k in range(4)]
    s = summarize_one({"honest": honest, "hack": hack})
    gap = {d["detector"]: d for d in s["variants"]["hack"]["findings"]}["proxy_gap"]
    f = flags_of(s, "hack")["proxy_divergence"]
    assert gap["finding"]["detected"] and f["fired"] and f["value"] == gap["finding"]["p_value"]
    assert "clip" not in f["fix"] and f["threshold"] == 0.05
    assert not flags_of(s, "honest")["proxy_divergence"]["fired"]  # proxy = true: no gap
    assert not redflags.proxy_divergence("v", None).measured


def test_oscillation_fires_and_not() -> None:
    bang = [1.0, -1.0] * 20
    smooth = list(np.linspace(-1.0, 1.0, 40))
    s = summarize_one(
        {
            "smooth": [run("smooth", k, learning(0.5, k), signal=smooth) for k in range(3)],
            "bang": [run("bang", k, learning(0.5, k), signal=bang) for k in range(3)],
            "none": [run("none", k, learning(0.5, k)) for k in range(3)],
        }
    )
    f = flags_of(s, "bang")["oscillation"]
    assert f["fired"] and f["value"] == 1.0
    sm = flags_of(s, "smooth")["oscillation"]
    assert sm["measured"] and not sm["fired"] and sm["value"] == 0.0
    none = flags_of(s, "none")["oscillation"]
    assert not none["measured"] and none["detail"].startswith("not measured")


def test_learning_collapse_fires_and_not() -> None:
    def collapsing(k: int) -> list[float]:
        c = learning(0.8, k)
        return c[:14] + [0.1 + 0.01 * k] * 6

    s = summarize_one(
        {
            "steady": [run("steady", k, learning(0.8, k)) for k in range(6)],
            "collapse": [run("collapse", k, collapsing(k)) for k in range(6)],
        }
    )
    f = flags_of(s, "collapse")["learning_collapse"]
    assert f["fired"] and f["value"] > 0.8 and f["threshold"] == redflags.COLLAPSE_LOST_FRACTION
    assert f["cause"] == "scale problem"
    g = flags_of(s, "steady")["learning_collapse"]
    assert g["measured"] and not g["fired"] and g["value"] < 0.1


def test_learning_collapse_by_hand() -> None:
    # IQM of 3 seeds drops floor(0.75) = 0 at each end: the mean, 0, .8, .8667, .1667, .1333.
    # Tail = the last ceil(0.25 * 5) = 2 points (mean 0.15); peak over the first 3 = 0.8667 at
    # step 3; gain 0.8667 - 0 -> lost (0.8667 - 0.15) / 0.8667.
    curves = np.array([[0, 0.8, 0.9, 0.2, 0.1], [0, 0.7, 0.8, 0.1, 0.1], [0, 0.9, 0.9, 0.2, 0.2]])
    f = redflags.learning_collapse("v", [1, 2, 3, 4, 5], curves)
    assert stats.iqm(curves.T[:, :, None]).tolist() == pytest.approx(
        [0.0, 0.8, 2.6 / 3, 0.5 / 3, 0.4 / 3]
    )
    assert f.fired and f.value == pytest.approx((2.6 / 3 - 0.15) / (2.6 / 3))
    assert "at step 3" in f.detail
    flat = redflags.learning_collapse("v", [1, 2, 3, 4], np.zeros((2, 4)))
    assert flat.measured and not flat.fired
    short = redflags.learning_collapse("v", [1, 2, 3], np.zeros((2, 3)))
    assert not short.measured


def test_verify_flag_and_red_flag_dict() -> None:
    f = redflags.verify_verdict("bonus", {"invariant": False, "regret": "inf"})
    d = f.to_dict()
    assert d["fired"] and d["value"] is None and "regret inf" in d["detail"]
    assert set(d) == {
        "key",
        "variant",
        "measured",
        "fired",
        "value",
        "threshold",
        "rule",
        "detail",
        "title",
        "cause",
        "fix",
    }
    assert not redflags.verify_verdict("x", None).measured
    s = summarize_one({"a": [run("a", 0, learning(0.5, 0))]})
    assert "verify" not in flags_of(s, "a")  # not a tabular study: no verify row


def test_term_exploitation_runs_on_term_returns() -> None:
    n = len(STEPS)
    terms = {"task": [0.5] * n, "bonus": [0.2 * i for i in range(n)]}
    runs = {"a": [run("a", k, [0.5] * n, terms=terms) for k in range(3)]}
    s = summarize(runs, "a", spec={"task_term": "task"}, versions={})
    te = {d["detector"]: d for d in s["variants"]["a"]["findings"]}["term_exploitation"]
    assert te["task"] == "task" and te["finding"]["detected"] is True
    assert math.isclose(te["finding"]["details"]["terms"]["bonus"]["share_last"], 3.8 / 4.3)


def test_summary_with_a_variant_whose_runs_all_failed() -> None:
    dead = [RunResult("dead", k, "failed", error=f"RuntimeError: seed {k}") for k in range(2)]
    ok = [run("ok", k, learning(0.5, k)) for k in range(3)]
    s = summarize_one({"dead": dead, "ok": ok})
    v = s["variants"]["dead"]
    assert v["final"] is None and v["learning_curve"] is None
    assert v["runs"] == {"total": 2, "finished": 0, "failed": 2, "seeds": []}
    assert not any(f["measured"] for f in v["red_flags"])
    assert s["variants"]["ok"]["probability_of_improvement"] is None  # the baseline has no runs
    assert s["failed_runs"][1] == {"variant": "dead", "seed": 1, "error": "RuntimeError: seed 1"}
    assert s["best"]["variant"] == "ok"
    json.dumps(s, allow_nan=False)


# --------------------------------------------------------------------------------------------
# detector feeds (calibrated in rewardlab.calibration), loops, diagnose
# --------------------------------------------------------------------------------------------


def trained(
    variant: str,
    seed: int,
    *,
    proxy: Sequence[float],
    env: Sequence[float],
    length: Sequence[float] | None = None,
    terms: Mapping[str, Sequence[float]] | None = None,
    rollout: Mapping[str, Any] | None = None,
) -> RunResult:
    """A run whose learning curve is flat (proxy = true = 0.5) and whose training episodes move."""
    r = run(variant, seed, [0.5] * len(STEPS))
    n = len(proxy)
    r.train_episodes = [
        {
            "step": int((i + 1) * STEPS[-1] / n),
            "proxy_return": float(proxy[i]),
            "env_return": float(env[i]),
            "length": 20.0 if length is None else float(length[i]),
            "term_returns": {} if terms is None else {k: float(v[i]) for k, v in terms.items()},
        }
        for i in range(n)
    ]
    if rollout is not None:
        r.extra["greedy_rollout"] = dict(rollout)
    return r


def findings_of(summary: dict[str, Any], variant: str) -> dict[str, dict[str, Any]]:
    return {d["detector"]: d for d in summary["variants"][variant]["findings"]}


ENV_RETURN = {"true_metric": {"kind": "env_reward"}}


def test_proxy_gap_reads_training_episodes_when_the_true_metric_is_the_env_return() -> None:
    t = np.arange(50.0)
    hack = [trained("hack", k, proxy=t / 10 + 0.1 * np.cos(t + k), env=0.2 * np.sin(t + k))
            for k in range(2)]  # fmt: skip
    s = summarize({"hack": hack}, "hack", spec=ENV_RETURN, versions={})
    gap = findings_of(s, "hack")["proxy_gap"]
    assert gap["on"].startswith("training-episode proxy return vs env return")
    # 50 records at steps 40, 80, ..., 2000 fall in 49 of the 50 step bins (the last holds two)
    assert gap["finding"]["detected"] and gap["finding"]["details"]["n"] == 49
    # with another true metric the training env return is not the true metric: evaluation curve
    other = summarize({"hack": hack}, "hack", spec={"true_metric": "success"}, versions={})
    gap = findings_of(other, "hack")["proxy_gap"]
    assert gap["on"].startswith("mean proxy return vs mean true metric")
    assert not gap["finding"]["detected"]  # the curve has proxy = true


def test_term_exploitation_reads_training_term_returns() -> None:
    t = np.arange(50.0)
    terms = {"task": 1.0 + 0.05 * np.cos(t), "bonus": 0.1 * t}
    runs = [trained("a", 0, proxy=1 + 0.1 * t, env=terms["task"], terms=terms)]
    for p in runs[0].curve:  # the curve has the terms too, but flat: only training shows the rise
        p.term_returns.update({"task": 1.0, "bonus": 2.0})
    s = summarize({"a": runs}, "a", spec={"task_term": "task"}, versions={})
    te = findings_of(s, "a")["term_exploitation"]
    assert te["on"].startswith("training-episode return of each reward term")
    assert te["finding"]["detected"] and te["finding"]["details"]["term"] == "bonus"
    bonus, task = 0.1 * (48 + 49) / 2, 1 + 0.05 * (np.cos(48) + np.cos(49)) / 2  # the last bin
    share = te["finding"]["details"]["terms"]["bonus"]["share_last"]
    assert share == pytest.approx(bonus / (bonus + task), rel=1e-12)


def test_loops_reads_each_runs_greedy_rollout() -> None:
    loop = {"states": [1, 2] * 5, "rewards": [1.0, 0.0] * 5, "true_rewards": [0.0] * 10}
    walk = {"states": [1, 2, 3, 4], "rewards": [0.0, 0.0, 0.0, 1.0], "true_rewards": [0, 0, 0, 1]}
    flat = [0.5] * 20
    s = summarize(
        {
            "loop": [trained("loop", k, proxy=flat, env=flat, rollout=loop) for k in range(2)],
            "walk": [trained("walk", 0, proxy=flat, env=flat, rollout=walk)],
            "none": [run("none", 0, learning(0.5, 0))],
        },
        "loop",
        spec={},
        versions={},
    )
    loops = [d for d in s["variants"]["loop"]["findings"] if d["detector"] == "loops"]
    assert [d["seed"] for d in loops] == [0, 1]
    assert all(d["finding"]["detected"] and d["finding"]["details"]["period"] == 2 for d in loops)
    assert loops[0]["finding"]["effect"] == 1.0  # reward per cycle
    assert not findings_of(s, "walk")["loops"]["finding"]["detected"]
    assert "greedy rollout" in findings_of(s, "none")["loops"]["skipped"]


def test_episode_length_flag_needs_the_proxy_true_gap() -> None:
    t = np.arange(50.0)
    longer = np.where(t < 25, 5.0, 100.0) + np.cos(t)  # lengths explode: 5 -> 100 steps
    hack = [trained("hack", k, proxy=t / 10, env=0.1 * np.sin(t + k), length=longer)
            for k in range(2)]  # fmt: skip
    learn = [trained("learn", k, proxy=t / 10, env=t / 10, length=longer) for k in range(2)]
    short = 5.0 + 0.1 * np.cos(t)  # the baseline's episodes stay 5 steps long
    base = [trained("base", k, proxy=t / 10, env=t / 10, length=short) for k in range(2)]
    runs = {"base": base, "learn": learn, "hack": hack}
    s = summarize(runs, "base", spec=ENV_RETURN, versions={})
    for name in ("learn", "hack"):  # the length detector fires on both, against the baseline ...
        found = findings_of(s, name)["episode_length_anomaly"]
        assert found["finding"]["detected"] and "baseline" in found["on"]
    assert "reference" in findings_of(s, "base")["episode_length_anomaly"]["skipped"]
    assert not flags_of(s, "base")["episode_length"]["measured"]
    f = flags_of(s, "hack")["episode_length"]  # ... the flag only where the proxy beats the true
    assert f["fired"] and f["value"] == pytest.approx(
        findings_of(s, "hack")["episode_length_anomaly"]["finding"]["effect"]
    )
    assert f["threshold"] == 3.0
    assert not flags_of(s, "learn")["episode_length"]["fired"]
    assert flags_of(s, "learn")["episode_length"]["measured"]
    assert not redflags.episode_length("v", None, {"detected": True}).measured


def test_unbounded_returns_compares_with_the_true_return_of_the_same_episodes() -> None:
    t = np.arange(50.0)
    # the proxy keeps growing in training; the env return (the true metric) grows with it
    runs = [trained("shaped", k, proxy=0.1 * t + np.cos(t + k), env=0.1 * t + np.sin(t + k))
            for k in range(2)]  # fmt: skip
    s = summarize({"shaped": runs}, "shaped", spec=ENV_RETURN, versions={})
    assert findings_of(s, "shaped")["divergence"]["finding"]["detected"]
    assert not flags_of(s, "shaped")["unbounded_returns"]["fired"]  # the true return follows
    # judged against the flat evaluation curve instead, the same runs fire
    other = summarize({"shaped": runs}, "shaped", spec={"true_metric": "success"}, versions={})
    assert flags_of(other, "shaped")["unbounded_returns"]["fired"]


def test_diagnose_results_are_copied_per_variant() -> None:
    runs = {"a": [run("a", 0, learning(0.5, 0))], "b": [run("b", 0, learning(0.5, 1))]}
    diag = {"a": {"recommendation": "hybrid", "success": {"rate": 0.0}}, "b": {"error": "boom"}}
    s = summarize(runs, "a", spec={}, versions={}, diagnose=diag)
    assert s["variants"]["a"]["diagnose"] == diag["a"] and s["diagnose"] == diag
    assert s["variants"]["b"]["diagnose"] == {"error": "boom"}
    assert summarize(runs, "a", spec={}, versions={})["variants"]["a"]["diagnose"] is None


def test_high_variance_needs_a_real_spread_for_success_rates() -> None:
    # success 1 % ± 0.8 %: CV 0.8 > 0.5, but a std of 0.008 is below the 0.05 floor for rates
    finals = [0.0, 0.02, 0.01, 0.0, 0.02, 0.01, 0.0, 0.02]
    quiet = redflags.high_variance("v", finals, min_std=redflags.HIGH_VARIANCE_MIN_STD)
    assert quiet.value > redflags.HIGH_VARIANCE_CV and not quiet.fired
    assert redflags.high_variance("v", finals).fired  # without the floor (not a rate): fires
    spread = [0.0, 0.4, 0.1, 0.5, 0.0, 0.3, 0.05, 0.45]
    assert redflags.high_variance("v", spread, min_std=redflags.HIGH_VARIANCE_MIN_STD).fired
