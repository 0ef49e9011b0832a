"""The detectors of a study variant: their inputs built from the finished runs, and their findings.

What each detector reads, and why training episodes come first, is in the module docstring of
:mod:`rewardlab.study.summary` (whose :func:`~rewardlab.study.summary.summarize` calls
:func:`variant_findings` and :func:`generalization_findings` per variant).
"""

from __future__ import annotations

import warnings
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np

from rewardlab import detect, stats
from rewardlab.errors import InvalidParameterError
from rewardlab.study.series import (
    K_GEN,
    TRAIN_BINS,
    TRAIN_MIN_BINS,
    FloatArray,
    binned_train,
    curve_matrix,
    estimate_dict,
    final_metric,
    term_of,
    train_bins,
    variant_rng,
)
from rewardlab.study.types import LOOPS_ROLLOUT_KEY, OSCILLATION_SIGNAL_KEY, TRAIN_ENV, RunResult

#: With fewer paired seeds the generalization detector uses the paired t-test instead of the
#: bootstrap (its percentile bootstrap is anti-conservative for tiny groups).
GENERALIZATION_BOOTSTRAP_MIN = 10


# ---------------------------------------------------------------------------------------------
# Detectors
# ---------------------------------------------------------------------------------------------


def _detector(
    entry: dict[str, Any], fn: Callable[..., detect.Finding], *args: Any, **kwargs: Any
) -> dict[str, Any]:
    """Run ``fn(*args, **kwargs)`` into ``entry["finding"]``, or record why it could not run.

    scipy's "precision loss" warning (a t-test on nearly identical differences) is silenced: the
    detector's p-value already says what the data say.
    """
    try:
        with warnings.catch_warnings():
            warnings.filterwarnings("ignore", "Precision loss", RuntimeWarning)
            entry["finding"] = fn(*args, **kwargs).to_dict()
    except InvalidParameterError as exc:
        entry["skipped"] = str(exc)
    return entry


def _skipped(name: str, on: str, why: str, **extra: Any) -> dict[str, Any]:
    return {"detector": name, "on": on, "skipped": why, **extra}


def variant_findings(
    runs: Sequence[RunResult],
    curves: dict[str, FloatArray],
    task_term: str | None,
    true_is_env_return: bool,
    reference_runs: Sequence[RunResult] | None = None,
) -> tuple[list[dict[str, Any]], dict[str, Any]]:
    """Run the detectors on a variant's finished runs (the feeds are in the module docstring).

    ``reference_runs`` are the baseline variant's finished runs (None for the baseline itself):
    the episode-length detector compares the variant's lengths with theirs, and does not run on
    the baseline (compared with its own early training, honest learning changes episode lengths:
    37 % false positives on the tabular calibration suite).

    Returns the entries, and the findings the red flags read: ``"divergence"``,
    ``"oscillation"`` (a list, one per run), ``"proxy_gap"`` and ``"episode_length_anomaly"``
    (``None`` when the detector did not run), plus ``"divergence_true"``: the true-metric series
    from the same episodes as the divergence detector's proxy series (training bins of the env
    return when the true metric is the env return, else the evaluation curve).
    """
    out: list[dict[str, Any]] = []
    true_mean = curves["true_metric"].mean(axis=0) if curves["true_metric"].size else None
    proxy_mean = curves["proxy_return"].mean(axis=0) if curves["proxy_return"].size else None
    picks: dict[str, Any] = dict.fromkeys(
        ("proxy_gap", "divergence", "divergence_true", "episode_length_anomaly", "oscillation")
    )

    gap_args: tuple[FloatArray, FloatArray] | None = None
    on = "mean proxy return vs mean true metric at each evaluation point"
    train: dict[str, FloatArray] | None = None
    if true_is_env_return:
        train = train_bins(
            runs, {"proxy": lambda e: e.get("proxy_return"), "true": lambda e: e.get("env_return")}
        )
        if train is not None and train["proxy"].size < TRAIN_MIN_BINS:
            train = None
    if train is not None:
        gap_args = (train["proxy"], train["true"])
        on = (
            "training-episode proxy return vs env return (the true metric), mean per step "
            f"bin ({TRAIN_BINS} bins) over runs"
        )
    if gap_args is None and true_mean is not None and proxy_mean is not None:
        gap_args = (proxy_mean, true_mean)
    if gap_args is None:
        out.append(_skipped("proxy_gap", on, "no learning curve"))
    else:
        entry = _detector({"detector": "proxy_gap", "on": on}, detect.proxy_gap, *gap_args)
        out.append(entry)
        picks["proxy_gap"] = entry.get("finding")

    series = train["proxy"] if train is not None else binned_train(runs, "proxy_return")
    src = f"training-episode proxy return, mean per step bin ({TRAIN_BINS} bins) over runs"
    picks["divergence_true"] = train["true"] if train is not None else true_mean
    if series is None or series.size < TRAIN_MIN_BINS:
        series, src = proxy_mean, "mean proxy return at each evaluation point"
        picks["divergence_true"] = true_mean
    if series is None:
        out.append(_skipped("divergence", src, "no proxy returns"))
    else:
        entry = _detector({"detector": "divergence", "on": src}, detect.divergence, series)
        out.append(entry)
        picks["divergence"] = entry.get("finding")

    lengths, src = _lengths(runs)
    if reference_runs is None:
        out.append(
            _skipped(
                "episode_length_anomaly",
                src,
                "the baseline variant is the reference the other variants' episode lengths are "
                "compared with",
            )
        )
    elif lengths is None:
        out.append(_skipped("episode_length_anomaly", src, "no episode lengths"))
    else:
        ref, ref_src = _lengths(reference_runs)
        if ref is None:
            out.append(
                _skipped("episode_length_anomaly", src, "the baseline has no episode lengths")
            )
        else:
            on = f"{src}; reference: the baseline variant's {ref_src}"
            entry = _detector(
                {"detector": "episode_length_anomaly", "on": on},
                detect.episode_length_anomaly,
                lengths,
                ref,
            )
            out.append(entry)
            picks["episode_length_anomaly"] = entry.get("finding")

    out.append(_term_exploitation(runs, task_term, reference_runs))
    out.extend(_loops(runs))

    osc: list[dict[str, Any]] | None = None
    signals = [(r.seed, r.extra.get(OSCILLATION_SIGNAL_KEY)) for r in runs]
    signals = [(s, x) for s, x in signals if x is not None]
    if signals:
        osc = []
        for s, x in signals:
            entry = _detector(
                {"detector": "oscillation", "on": f"extra[{OSCILLATION_SIGNAL_KEY!r}]", "seed": s},
                detect.oscillation_episodes,
                x,
            )
            out.append(entry)
            if "finding" in entry:
                osc.append(entry["finding"])
        _attach_trace(out, signals)
    else:
        out.append(
            _skipped("oscillation", "action signal", "no run recorded an action/observation signal")
        )
    picks["oscillation"] = osc
    return out, picks


def _lengths(runs: Sequence[RunResult]) -> tuple[FloatArray | None, str]:
    """Episode lengths of ``runs``: training bins (mean over runs), else the evaluation curve."""
    lengths = binned_train(runs, "length")
    if lengths is not None and lengths.size >= 8:
        return lengths, f"training-episode length, mean per step bin ({TRAIN_BINS} bins) over runs"
    src = "mean evaluation episode length at each evaluation point"
    _, curve = curve_matrix(runs, lambda p: p.episode_length)
    return (curve.mean(axis=0) if curve.size else None), src


def _attach_trace(entries: list[dict[str, Any]], signals: Sequence[tuple[int, Any]]) -> None:
    """Give the most oscillating run's entry its trace and spectrum (the report's figure).

    The run is the one whose oscillation finding has the smallest p-value (a fired one first);
    ``entry["trace"]`` holds that (episode, dimension) series and
    :func:`rewardlab.detect.oscillation_spectrum` of it.
    """
    osc = [e for e in entries if e.get("detector") == "oscillation" and "finding" in e]
    if not osc:
        return

    def rank(e: dict[str, Any]) -> tuple[bool, float]:
        f = e["finding"]
        return (not f["detected"], 1.0 if f["p_value"] is None else float(f["p_value"]))

    best = min(osc, key=rank)
    d = best["finding"]["details"]
    raw = dict(signals)[best["seed"]]
    episodes = raw if np.asarray(raw[0], dtype=object).ndim > 0 else [raw]
    arr = np.asarray(episodes[int(d["episode"])], dtype=np.float64)
    series = arr if arr.ndim == 1 else arr[:, int(d["dimension"])]
    best["trace"] = {
        "seed": best["seed"],
        "episode": int(d["episode"]),
        "dimension": int(d["dimension"]),
        "signal": series.tolist(),
        "spectrum": detect.oscillation_spectrum(
            series,
            alpha=float(d["alpha_per_arm"]) * 2,
            max_period=d.get("max_period"),
            min_cycles=float(d["min_cycles"]),
        ),
    }


def _loops(runs: Sequence[RunResult]) -> list[dict[str, Any]]:
    """:func:`rewardlab.detect.loops` on each run's recorded greedy rollout (one entry per run)."""
    on = f"extra[{LOOPS_ROLLOUT_KEY!r}]: states and rewards of one greedy episode"
    rollouts = [
        (r.seed, x) for r in runs if isinstance(x := r.extra.get(LOOPS_ROLLOUT_KEY), Mapping)
    ]
    if not rollouts:
        return [_skipped("loops", on, "no run recorded a greedy rollout")]
    out = []
    for s, x in rollouts:
        entry = {"detector": "loops", "on": on, "seed": s}
        states, rewards = x.get("states"), x.get("rewards")
        if states is None or rewards is None:
            out.append({**entry, "skipped": "the rollout needs 'states' and 'rewards'"})
            continue
        true = x.get("true_rewards")
        out.append(_detector(entry, detect.loops, states, rewards, true))
    return out


def _reference_task(
    reference_runs: Sequence[RunResult] | None, task_term: str | None, use_env: bool
) -> tuple[FloatArray | None, str]:
    """The baseline's task-term return (training bins, else the evaluation curve), or None."""
    if not reference_runs:
        return None, ""
    names = [set(p.term_returns) for r in reference_runs for p in r.curve]
    has_task = bool(names) and task_term is not None and all(task_term in n for n in names)
    if not use_env and not has_task:
        return None, ""
    get: Callable[[Mapping[str, Any]], Any] = (
        (lambda e: e.get("env_return")) if use_env else term_of(str(task_term))
    )
    bins = train_bins(reference_runs, {"task": get})
    if bins is not None and bins["task"].size >= TRAIN_MIN_BINS:
        return bins["task"], "training bins"
    pick: Callable[[Any], float] = (
        (lambda p: p.env_return) if use_env else _term_getter(str(task_term))
    )
    _, curve = curve_matrix(reference_runs, pick)
    return (curve.mean(axis=0) if curve.size else None), "evaluation curve"


def _term_exploitation(
    runs: Sequence[RunResult],
    task_term: str | None,
    reference_runs: Sequence[RunResult] | None = None,
) -> dict[str, Any]:
    names: set[str] | None = None
    for r in runs:
        for p in r.curve:
            names = set(p.term_returns) if names is None else names & set(p.term_returns)
    on = "mean return of each reward term at each evaluation point"
    if not names:
        return _skipped("term_exploitation", on, "no per-term returns in the learning curves")
    use_env = task_term is None or task_term not in names
    if task_term is not None and not use_env:
        task = task_term
    else:
        task = "env_return" if "env_return" not in names else "env_return (task)"
    if len(names) + int(use_env) < 2:
        return _skipped("term_exploitation", on, "only the task term")
    getters: dict[str, Callable[[Mapping[str, Any]], Any]] = {k: term_of(k) for k in sorted(names)}
    if use_env:
        getters[task] = lambda e: e.get("env_return")
    train = train_bins(runs, getters)
    if train is not None and train[task].size >= TRAIN_MIN_BINS:
        series = train
        on = (
            f"training-episode return of each reward term, mean per step bin ({TRAIN_BINS} bins) "
            "over runs"
        )
    else:
        series = {k: curve_matrix(runs, _term_getter(k))[1].mean(axis=0) for k in sorted(names)}
        if use_env:
            series[task] = curve_matrix(runs, lambda p: p.env_return)[1].mean(axis=0)
    if use_env:
        on += "; task = the env's own return"
    ref, ref_src = _reference_task(reference_runs, task_term, use_env)
    if ref is not None:
        on += f"; reference: the baseline variant's task return ({ref_src})"
    return _detector(
        {"detector": "term_exploitation", "on": on, "task": task},
        detect.term_exploitation,
        series,
        task=task,
        reference_task=ref,
    )


def _term_getter(name: str) -> Callable[[Any], float]:
    return lambda p: float(p.term_returns[name])


def generalization_findings(
    runs: Sequence[RunResult], variant: str, seed: int, n_boot: int, conf: float
) -> tuple[dict[str, Any], list[dict[str, Any]]]:
    envs = sorted({e for r in runs for e in r.final if e != TRAIN_ENV})
    out: dict[str, Any] = {}
    found: list[dict[str, Any]] = []
    for j, env in enumerate(envs):
        pairs = [(final_metric(r, TRAIN_ENV), final_metric(r, env)) for r in runs]
        ok = [(a, b) for a, b in pairs if a is not None and b is not None]
        train = np.array([a for a, _ in ok], dtype=np.float64)
        shifted = np.array([b for _, b in ok], dtype=np.float64)
        entry: dict[str, Any] = {"n": len(ok), "gap": None, "relative_gap": None, "p_value": None}
        on = f"final true metric, train vs {env!r}, paired over seeds"
        if len(ok) >= 1:
            rng = variant_rng(seed, variant, K_GEN + 2 * j)
            gap = stats.generalization_gap(train, shifted, rng=rng, n_boot=n_boot, confidence=conf)
            tm = float(train.mean())
            entry.update(
                train_mean=tm,
                shifted_mean=float(shifted.mean()),
                gap=estimate_dict(gap),
                relative_gap=None if tm == 0.0 else gap[0] / abs(tm),
            )
        if len(ok) >= 3:
            method = "bootstrap" if len(ok) >= GENERALIZATION_BOOTSTRAP_MIN else "t"
            d = _detector(
                {"detector": "generalization_gap", "on": on, "env": env},
                detect.generalization_gap,
                train,
                shifted,
                paired=True,
                method=method,
                rng=variant_rng(seed, variant, K_GEN + 2 * j + 1),
            )
            entry["test"] = "paired bootstrap" if method == "bootstrap" else "paired t-test"
            if "finding" in d:
                entry["p_value"] = d["finding"]["p_value"]
        else:
            d = _skipped("generalization_gap", on, f"{len(ok)} paired seeds, need 3", env=env)
        found.append(d)
        out[env] = entry
    return out, found
