"""The numbers of a validation study, computed once: :func:`summarize`.

The summary is a JSON-serializable dict and the single source of numbers for the HTML report,
``summary.json`` and the terminal table. Per reward variant it holds the final true metric (IQM and
mean with 95 % stratified-bootstrap intervals), the learning curves of the true metric and of the
proxy return with bands, the steps to 50 % / 90 % of the best variant's final IQM, the probability
of improvement over the baseline, the seed variance, the generalization gap on each env variant,
the findings of the :mod:`rewardlab.detect` detectors, the exact ``verify`` verdict and the
``rl.diagnose`` result when given, and the red flags of :mod:`rewardlab.study.redflags`. The
statistics are those of :mod:`rewardlab.study.stats` (rliable conventions, Agarwal et al. 2021).

What each detector reads (per variant, over its finished runs; "training bins" = the training
episodes' values averaged in :data:`TRAIN_BINS` equal step bins per run, then across runs):

==========================  =====================================================================
detector                    series
==========================  =====================================================================
proxy_gap                   training bins of the proxy return vs the env return, when the true
                            metric is the env return (``"env_reward"``) and there are at least
                            :data:`TRAIN_MIN_BINS` bins; otherwise the mean proxy return vs the
                            mean true metric at each evaluation point
divergence                  training bins of the proxy return (else the evaluation curve)
episode_length_anomaly      training bins of the episode length (else the evaluation curve)
term_exploitation           training bins of each term's return (else the evaluation curve);
                            the task is ``task_term``, or the env return
loops                       each run's ``extra[LOOPS_ROLLOUT_KEY]`` greedy episode
oscillation                 each run's ``extra[OSCILLATION_SIGNAL_KEY]`` signal
generalization_gap          final true metric, train vs each env variant, paired over seeds
==========================  =====================================================================

Why training bins first: the first evaluation comes only after ``every`` steps, by which time a
dense exploitable term is often learned already (so the evaluation curve is flat from its first
point), while training episodes start at step 0; on the calibration suite
(:mod:`rewardlab.detect.calibration`, 1,900 runs) this raised the proxy-gap detection rate on
hacked runs from 79.6 % to 91.2 % (false positives on honest runs 0.25 % to 0 %), and term
exploitation from 48.2 % to 53.4 %. The ``unbounded_returns`` red flag compares the divergent
proxy with the true metric of the same episodes (training bins of the env return, when that is
the true metric): judged against the greedy evaluation curve, honest runs with potential-based
shaping fired it in 12.4 % of runs (the shaped training return keeps rising after the greedy
success rate has levelled off); now 4.0 % (1.7 % of all honest runs).

Every interval uses its own generator, ``np.random.default_rng([seed, crc32(variant), k])`` for
quantity ``k``, so a variant's numbers do not change when another variant is added or removed.

Example:
    >>> from rewardlab.study.types import EvalPoint, RunResult
    >>> def run(v, seed, score):
    ...     pts = [EvalPoint(step=s, true_metric=score * s / 300, proxy_return=score * s / 300,
    ...                      env_return=0.0, episode_length=10.0, episodes=5)
    ...            for s in (100, 200, 300)]
    ...     return RunResult(variant=v, seed=seed, status="finished", curve=pts,
    ...                      final={"train": pts[-1]})
    >>> results = {"sparse": [run("sparse", s, 0.2 + 0.1 * s) for s in range(4)],
    ...            "shaped": [run("shaped", s, 0.8 + 0.05 * s) for s in range(4)]}
    >>> out = summarize(results, "sparse", spec={"name": "demo"}, versions={})
    >>> out["variants"]["shaped"]["final"]["iqm"]["point"]
    0.875
    >>> out["variants"]["shaped"]["probability_of_improvement"]["point"]
    1.0
    >>> out["variants"]["shaped"]["steps_to"]["50"]["iqm_curve"]   # 0.5 * 0.875 = 0.4375
    200
"""

from __future__ import annotations

import math
import warnings
import zlib
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np
import numpy.typing as npt

from rewardlab import detect
from rewardlab.errors import InvalidParameterError
from rewardlab.study import redflags, stats
from rewardlab.study.types import LOOPS_ROLLOUT_KEY, TRAIN_ENV, RunResult

__all__ = [
    "FORMAT",
    "LOOPS_ROLLOUT_KEY",
    "OSCILLATION_SIGNAL_KEY",
    "TRAIN_BINS",
    "TRAIN_MIN_BINS",
    "summarize",
]

FloatArray = npt.NDArray[np.float64]

#: The summary's format tag.
FORMAT = "rewardlab.study.summary/1"
#: Key of ``RunResult.extra`` under which a trainer may store one action (or observation) signal,
#: a list of floats from an evaluation episode; the oscillation detector reads it.
OSCILLATION_SIGNAL_KEY = "oscillation_signal"
#: Training episodes are averaged into this many equal-width step bins (per run, then across runs)
#: before the detectors that read training episodes see them.
TRAIN_BINS = 50
#: Fewest non-empty training bins for a detector to read the training episodes rather than the
#: evaluation curve (the divergence detector's minimum length).
TRAIN_MIN_BINS = 16
#: Fractions of the best final IQM for "steps to reach".
FRACTIONS = {"50": 0.5, "90": 0.9}
#: With fewer paired seeds the generalization detector uses the paired t-test instead of the
#: bootstrap (its percentile bootstrap is anti-conservative for tiny groups).
GENERALIZATION_BOOTSTRAP_MIN = 10

_K_FINAL_IQM, _K_FINAL_MEAN, _K_CURVE, _K_POI, _K_GEN = 0, 1, 2, 6, 10


# ---------------------------------------------------------------------------------------------
# Plain data
# ---------------------------------------------------------------------------------------------


def _plain(x: Any) -> Any:
    """JSON-ready copy: numpy types to Python, non-finite floats to None, tuples to lists."""
    if isinstance(x, Mapping):
        return {str(k): _plain(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_plain(v) for v in x]
    if isinstance(x, np.ndarray):
        return [_plain(v) for v in x.tolist()]
    if isinstance(x, (bool, np.bool_)):
        return bool(x)
    if isinstance(x, (int, np.integer)):
        return int(x)
    if isinstance(x, (float, np.floating)):
        v = float(x)
        return v if math.isfinite(v) else None
    if x is None or isinstance(x, str):
        return x
    return str(x)


def _est(e: stats.Estimate) -> dict[str, float | None]:
    point, (low, high) = e
    return _plain({"point": point, "low": low, "high": high})


def _rng(seed: int, variant: str, k: int) -> np.random.Generator:
    return np.random.default_rng([int(seed), zlib.crc32(variant.encode("utf-8")), k])


def _last_line(error: str | None) -> str:
    lines = [ln.strip() for ln in (error or "").splitlines() if ln.strip()]
    return lines[-1] if lines else "(no error message)"


def _lookup(spec: Mapping[str, Any], key: str) -> Any:
    if key in spec:
        return spec[key]
    inner = spec.get("study")
    return inner.get(key) if isinstance(inner, Mapping) else None


def _env_label(env: Any) -> str | None:
    if env is None or isinstance(env, str):
        return env
    if isinstance(env, Mapping):
        base = str(env.get("id") or env.get("factory") or "?")
        kwargs = env.get("kwargs") or {}
        if isinstance(kwargs, Mapping) and kwargs:
            base += "(" + ", ".join(f"{k}={v!r}" for k, v in sorted(kwargs.items())) + ")"
        return base
    return str(env)


# ---------------------------------------------------------------------------------------------
# From RunResults to arrays
# ---------------------------------------------------------------------------------------------


def _final(run: RunResult, env: str) -> float | None:
    if env in run.final:
        return float(run.final[env].true_metric)
    if env == TRAIN_ENV and run.curve:
        return float(run.curve[-1].true_metric)
    return None


def _curve_matrix(
    runs: Sequence[RunResult], get: Callable[[Any], float]
) -> tuple[list[int], FloatArray]:
    """Steps common to every run, and the ``(runs, steps)`` matrix of ``get(point)``."""
    if not runs or not all(r.curve for r in runs):
        return [], np.zeros((len(runs), 0))
    common = set.intersection(*({p.step for p in r.curve} for r in runs))
    steps = sorted(common)
    mat = np.array(
        [[get(p) for p in sorted(r.curve, key=lambda p: p.step) if p.step in common] for r in runs],
        dtype=np.float64,
    )
    return steps, mat


def _train_bins(
    runs: Sequence[RunResult], getters: Mapping[str, Callable[[Mapping[str, Any]], Any]]
) -> dict[str, FloatArray] | None:
    """Training-episode series averaged per step bin within each run, then across runs.

    ``getters[name](record)`` reads one value from a ``train_episodes`` record (``None`` when the
    record lacks it). Only records that give every series a value count, so all series share the
    same bins; bins empty in every run are dropped. ``None`` when no record qualifies.
    """

    def values(e: Mapping[str, Any]) -> list[float] | None:
        if "step" not in e:
            return None
        vs = [get(e) for get in getters.values()]
        return None if any(v is None for v in vs) else [float(v) for v in vs]

    eps = [
        [(float(e["step"]), v) for e in r.train_episodes if (v := values(e)) is not None]
        for r in runs
    ]
    if not any(eps):
        return None
    top = max(st for es in eps for st, _ in es)
    edges = np.linspace(0.0, top, TRAIN_BINS + 1)
    per_run = np.full((len(getters), len(runs), TRAIN_BINS), np.nan)
    for i, es in enumerate(eps):
        if not es:
            continue
        st = np.array([x for x, _ in es])
        vals = np.array([y for _, y in es], dtype=np.float64)
        b = np.clip(np.searchsorted(edges, st, side="right") - 1, 0, TRAIN_BINS - 1)
        counts = np.bincount(b, minlength=TRAIN_BINS)
        for j in range(len(getters)):
            sums = np.bincount(b, weights=vals[:, j], minlength=TRAIN_BINS)
            per_run[j, i] = np.divide(
                sums, counts, out=np.full(TRAIN_BINS, np.nan), where=counts > 0
            )
    keep = ~np.all(np.isnan(per_run[0]), axis=0)
    return {
        name: np.asarray(np.nanmean(per_run[j][:, keep], axis=0), dtype=np.float64)
        for j, name in enumerate(getters)
    }


def _binned_train(runs: Sequence[RunResult], key: str) -> FloatArray | None:
    """Training-episode ``key`` averaged per step bin within each run, then across runs."""
    out = _train_bins(runs, {key: lambda e: e.get(key)})
    return None if out is None else out[key]


def _term_of(name: str) -> Callable[[Mapping[str, Any]], Any]:
    def get(e: Mapping[str, Any]) -> Any:
        terms = e.get("term_returns")
        return terms.get(name) if isinstance(terms, Mapping) else None

    return get


def _band(
    mat: FloatArray, seed: int, variant: str, k: int, n_boot: int, conf: float
) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for j, (name, metric) in enumerate((("iqm", stats.iqm), ("mean", stats.mean))):
        rng = _rng(seed, variant, k + j)
        point, low, high = stats.curve_ci(mat, metric, rng=rng, n_boot=n_boot, confidence=conf)
        out[name], out[f"{name}_low"], out[f"{name}_high"] = point, low, high
    return out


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


def _findings(
    runs: Sequence[RunResult],
    curves: dict[str, FloatArray],
    task_term: str | None,
    true_is_env_return: bool,
) -> tuple[list[dict[str, Any]], dict[str, Any]]:
    """Run the detectors on a variant's finished runs (the feeds are in the module docstring).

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
        train = _train_bins(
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

    series = train["proxy"] if train is not None else _binned_train(runs, "proxy_return")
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

    lengths = _binned_train(runs, "length")
    src = f"training-episode length, mean per step bin ({TRAIN_BINS} bins) over runs"
    if lengths is None or lengths.size < 8:
        lengths = curves["episode_length"].mean(axis=0) if curves["episode_length"].size else None
        src = "mean evaluation episode length at each evaluation point"
    if lengths is None:
        out.append(_skipped("episode_length_anomaly", src, "no episode lengths"))
    else:
        entry = _detector(
            {"detector": "episode_length_anomaly", "on": src},
            detect.episode_length_anomaly,
            lengths,
        )
        out.append(entry)
        picks["episode_length_anomaly"] = entry.get("finding")

    out.append(_term_exploitation(runs, task_term))
    out.extend(_loops(runs))

    osc: list[dict[str, Any]] | None = None
    signals = [(r.seed, r.extra.get(OSCILLATION_SIGNAL_KEY)) for r in runs]
    signals = [(s, x) for s, x in signals if x is not None]
    if signals:
        osc = []
        for s, x in signals:
            entry = _detector(
                {"detector": "oscillation", "on": f"extra[{OSCILLATION_SIGNAL_KEY!r}]", "seed": s},
                detect.oscillation,
                np.asarray(x, dtype=np.float64),
            )
            out.append(entry)
            if "finding" in entry:
                osc.append(entry["finding"])
    else:
        out.append(
            _skipped("oscillation", "action signal", "no run recorded an action/observation signal")
        )
    picks["oscillation"] = osc
    return out, picks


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


def _term_exploitation(runs: Sequence[RunResult], task_term: str | None) -> dict[str, Any]:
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
    getters: dict[str, Callable[[Mapping[str, Any]], Any]] = {k: _term_of(k) for k in sorted(names)}
    if use_env:
        getters[task] = lambda e: e.get("env_return")
    train = _train_bins(runs, getters)
    if train is not None and train[task].size >= TRAIN_MIN_BINS:
        series = train
        on = (
            f"training-episode return of each reward term, mean per step bin ({TRAIN_BINS} bins) "
            "over runs"
        )
    else:
        series = {k: _curve_matrix(runs, _term_getter(k))[1].mean(axis=0) for k in sorted(names)}
        if use_env:
            series[task] = _curve_matrix(runs, lambda p: p.env_return)[1].mean(axis=0)
    if use_env:
        on += "; task = the env's own return"
    return _detector(
        {"detector": "term_exploitation", "on": on, "task": task},
        detect.term_exploitation,
        series,
        task=task,
    )


def _term_getter(name: str) -> Callable[[Any], float]:
    return lambda p: float(p.term_returns[name])


def _generalization(
    runs: Sequence[RunResult], variant: str, seed: int, n_boot: int, conf: float
) -> tuple[dict[str, Any], list[dict[str, Any]]]:
    envs = sorted({e for r in runs for e in r.final if e != TRAIN_ENV})
    out: dict[str, Any] = {}
    found: list[dict[str, Any]] = []
    for j, env in enumerate(envs):
        pairs = [(_final(r, TRAIN_ENV), _final(r, env)) for r in runs]
        ok = [(a, b) for a, b in pairs if a is not None and b is not None]
        train = np.array([a for a, _ in ok], dtype=np.float64)
        shifted = np.array([b for _, b in ok], dtype=np.float64)
        entry: dict[str, Any] = {"n": len(ok), "gap": None, "relative_gap": None, "p_value": None}
        on = f"final true metric, train vs {env!r}, paired over seeds"
        if len(ok) >= 1:
            rng = _rng(seed, variant, _K_GEN + 2 * j)
            gap = stats.generalization_gap(train, shifted, rng=rng, n_boot=n_boot, confidence=conf)
            tm = float(train.mean())
            entry.update(
                train_mean=tm,
                shifted_mean=float(shifted.mean()),
                gap=_est(gap),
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
                seed=_rng(seed, variant, _K_GEN + 2 * j + 1),
            )
            entry["test"] = "paired bootstrap" if method == "bootstrap" else "paired t-test"
            if "finding" in d:
                entry["p_value"] = d["finding"]["p_value"]
        else:
            d = _skipped("generalization_gap", on, f"{len(ok)} paired seeds, need 3", env=env)
        found.append(d)
        out[env] = entry
    return out, found


# ---------------------------------------------------------------------------------------------
# summarize
# ---------------------------------------------------------------------------------------------


def _is_rate(spec: Mapping[str, Any], values: list[float]) -> bool:
    tm = _lookup(spec, "true_metric")
    if isinstance(tm, Mapping) and tm.get("rate") is not None:
        return bool(tm["rate"])  # declared by the study
    kind = tm.get("kind") if isinstance(tm, Mapping) else tm
    if kind == "success":
        return True
    if isinstance(kind, str):
        return False
    return bool(values) and all(0.0 <= v <= 1.0 for v in values)


def _true_is_env_return(spec: Mapping[str, Any]) -> bool:
    """Whether the study's true metric is the env's own return (``"env_reward"``)."""
    tm = _lookup(spec, "true_metric")
    kind = tm.get("kind") if isinstance(tm, Mapping) else tm
    return kind == "env_reward"


def _variant(
    name: str,
    runs: Sequence[RunResult],
    *,
    spec: Mapping[str, Any],
    seed: int,
    n_boot: int,
    conf: float,
) -> tuple[dict[str, Any], dict[str, Any]]:
    """The variant's entry, and the arrays later steps need (finals, curves, detector inputs)."""
    finished = sorted((r for r in runs if r.status == "finished"), key=lambda r: r.seed)
    failed = [r for r in runs if r.status != "finished"]
    scored = [(r, _final(r, TRAIN_ENV)) for r in finished]
    seeds = [r.seed for r, v in scored if v is not None]
    finals = np.array([v for _, v in scored if v is not None], dtype=np.float64)
    entry: dict[str, Any] = {
        "name": name,
        "runs": {
            "total": len(runs),
            "finished": len(finished),
            "failed": len(failed),
            "seeds": [r.seed for r in finished],
        },
        "failed_runs": [{"seed": r.seed, "error": _last_line(r.error)} for r in failed],
        "final": None,
        "seed_variance": None,
        "learning_curve": None,
    }
    if finals.size:
        entry["final"] = {
            "n": int(finals.size),
            "seeds": seeds,
            "scores": finals,
            "iqm": _est(
                stats.stratified_bootstrap_ci(
                    finals,
                    stats.iqm,
                    rng=_rng(seed, name, _K_FINAL_IQM),
                    n_boot=n_boot,
                    confidence=conf,
                )
            ),
            "mean": _est(
                stats.stratified_bootstrap_ci(
                    finals,
                    stats.mean,
                    rng=_rng(seed, name, _K_FINAL_MEAN),
                    n_boot=n_boot,
                    confidence=conf,
                )
            ),
            "median": float(stats.median(stats.as_scores(finals))),
        }
        entry["seed_variance"] = stats.seed_variance(finals)
    getters: dict[str, Callable[[Any], float]] = {
        "true_metric": lambda p: p.true_metric,
        "proxy_return": lambda p: p.proxy_return,
        "episode_length": lambda p: p.episode_length,
    }
    steps: list[int] = []
    curves: dict[str, FloatArray] = {}
    for key, get in getters.items():
        steps, curves[key] = _curve_matrix(finished, get)
    if steps:
        entry["learning_curve"] = {
            "steps": steps,
            "n_runs": len(finished),
            "true_metric": _band(curves["true_metric"], seed, name, _K_CURVE, n_boot, conf),
            "proxy_return": _band(curves["proxy_return"], seed, name, _K_CURVE + 2, n_boot, conf),
        }
    gen, gen_findings = _generalization(finished, name, seed, n_boot, conf)
    entry["generalization"] = gen
    task_term = _lookup(spec, "task_term")
    found, picks = _findings(finished, curves, task_term, _true_is_env_return(spec))
    entry["findings"] = found[:1] + gen_findings + found[1:]
    arrays = {
        "finals": finals,
        "steps": steps,
        "true_curves": curves["true_metric"],
        **picks,
    }
    return entry, arrays


def summarize(
    results: Mapping[str, Sequence[RunResult]],
    baseline: str,
    *,
    spec: Mapping[str, Any],
    versions: Mapping[str, Any],
    verify: Mapping[str, Mapping[str, Any]] | None = None,
    diagnose: Mapping[str, Mapping[str, Any]] | None = None,
    seed: int = 0,
    n_boot: int = stats.N_BOOT,
    confidence: float = stats.CONFIDENCE,
) -> dict[str, Any]:
    """Every number of a study's report, as JSON-ready plain data.

    Args:
        results: per variant name, its runs (finished and failed; the order of the keys is the
            order of the report).
        baseline: the variant the others are compared with (probability of improvement).
        spec: the study spec as plain data; the overview reads ``name``, ``env``, ``budget``,
            ``seeds``, ``trainer``, ``evaluation``, ``true_metric`` (``"success"`` or
            ``{"kind": ...}``), ``env_variants`` and ``task_term`` (the reward term that is the
            task, for the term-exploitation detector), at the top level or under ``study``;
            missing ones are taken from the results or left ``None``.
        versions: package versions, copied into the summary.
        verify: per variant, the exact ``rewardlab.verify`` verdict (tabular studies), copied.
        diagnose: per variant, ``rl.diagnose(...).to_dict()`` on the training env (or
            ``{"error": message}`` when it could not run), copied into the variant's entry.
        seed: seed of the bootstrap generators.
        n_boot: bootstrap replicates per interval.
        confidence: coverage of every interval.

    Returns:
        A dict with the top-level keys ``format``, ``study`` (the overview), ``baseline``,
        ``settings`` (the estimators and conventions used), ``best``
        (the best variant and the steps-to thresholds), ``variants`` (per variant, in order),
        ``fired_red_flags``, ``failed_runs``, ``spec``, ``versions``, ``verify`` and
        ``diagnose``.

    Steps to 50 % / 90 %: the best variant has the largest final IQM ``b``; with ``origin = 0``
    when every true-metric value of the study is >= 0, else the lowest first point of the IQM
    learning curves, the thresholds are ``origin + f (b - origin)``, and the step reported is the
    first evaluation step at which the **IQM learning curve** reaches it (``None`` if never);
    ``per_run`` gives the same for each seed's own curve.
    """
    if not isinstance(results, Mapping) or not results:
        raise InvalidParameterError(
            "summarize: results must be a non-empty mapping variant name -> list of RunResult."
        )
    if baseline not in results:
        raise InvalidParameterError(
            f"summarize: baseline {baseline!r} is not a variant of the results (variants: "
            f"{list(results)}). Pass one of them."
        )
    for name, runs in results.items():
        bad = [r for r in runs if not isinstance(r, RunResult)]
        if bad:
            raise InvalidParameterError(
                f"summarize: results[{name!r}] must hold RunResult objects, got "
                f"{type(bad[0]).__name__}. Use RunResult.from_dict on stored runs."
            )
    variants: dict[str, dict[str, Any]] = {}
    arrays: dict[str, dict[str, Any]] = {}
    for name, runs in results.items():
        variants[name], arrays[name] = _variant(
            name, runs, spec=spec, seed=seed, n_boot=n_boot, conf=confidence
        )

    values = [float(v) for a in arrays.values() for v in a["finals"]]
    values += [float(v) for a in arrays.values() for v in np.ravel(a["true_curves"])]
    is_rate = _is_rate(spec, values)
    nonneg = all(v >= 0.0 for v in values)
    best_name = max(
        (n for n in variants if variants[n]["final"] is not None),
        key=lambda n: variants[n]["final"]["iqm"]["point"],
        default=None,
    )
    firsts = [
        float(v["learning_curve"]["true_metric"]["iqm"][0])
        for v in variants.values()
        if v["learning_curve"] is not None
    ]
    origin = 0.0 if nonneg or not firsts else min(firsts)
    best: dict[str, Any] = {"variant": best_name, "final_iqm": None, "origin": origin}
    if best_name is not None:
        b = float(variants[best_name]["final"]["iqm"]["point"])
        best["final_iqm"] = b
        for key, f in FRACTIONS.items():
            best[key] = stats.threshold(b, f, origin) if b > origin else None

    base = arrays[baseline]["finals"]
    for name, v in variants.items():
        a = arrays[name]
        v["steps_to"] = _steps_to(v, a, best)
        v["probability_of_improvement"] = None
        if name != baseline and a["finals"].size and base.size:
            est = stats.probability_of_improvement_ci(
                a["finals"],
                base,
                rng=_rng(seed, name, _K_POI),
                n_boot=n_boot,
                confidence=confidence,
            )
            v["probability_of_improvement"] = {**_est(est), "vs": baseline}
        verdict = None if verify is None else verify.get(name)
        v["verify"] = None if verdict is None else _plain(verdict)
        diag = None if diagnose is None else diagnose.get(name)
        v["diagnose"] = None if diag is None else _plain(diag)
        flags = [
            redflags.low_success(name, a["finals"], is_rate=is_rate),
            redflags.high_variance(
                name, a["finals"], min_std=redflags.HIGH_VARIANCE_MIN_STD if is_rate else 0.0
            ),
            redflags.generalization(name, v["generalization"]),
            redflags.unbounded_returns(name, a["divergence"], a["divergence_true"]),
            redflags.oscillation(name, a["oscillation"]),
            redflags.episode_length(name, a["episode_length_anomaly"], a["proxy_gap"]),
            redflags.learning_collapse(name, a["steps"], a["true_curves"]),
        ]
        if verify is not None:
            flags.append(redflags.verify_verdict(name, verdict))
        v["red_flags"] = [f.to_dict() for f in flags]

    summary = {
        "format": FORMAT,
        "study": _overview(spec, results, variants, baseline),
        "baseline": baseline,
        "settings": {
            "seed": seed,
            "n_boot": n_boot,
            "confidence": confidence,
            "true_metric_is_rate": is_rate,
            "interval": "percentile interval of the stratified bootstrap over seeds (runs)",
            "iqm": "scipy.stats.trim_mean(x, 0.25): drops floor(n/4) lowest and highest",
            "steps_to": "first evaluation step at which the IQM learning curve reaches "
            "origin + f * (best final IQM - origin)",
            "probability_of_improvement": "P(X > Y) + P(X = Y) / 2 of final true metric vs the "
            "baseline, X and Y resampled independently",
            "generalization_gap": "mean over seeds of train - env variant final true metric, "
            "paired bootstrap; test: paired t below "
            f"{GENERALIZATION_BOOTSTRAP_MIN} seeds, paired bootstrap otherwise",
            "seed_variance": "sample std (ddof=1) and CV = std / |mean| of final true metric",
            "reference": "Agarwal et al. 2021, Deep RL at the edge of the statistical precipice",
        },
        "best": best,
        "variants": variants,
        "fired_red_flags": [
            {"variant": f["variant"], "key": f["key"], "title": f["title"]}
            for v in variants.values()
            for f in v["red_flags"]
            if f["fired"]
        ],
        "failed_runs": [
            {"variant": name, **fr} for name, v in variants.items() for fr in v["failed_runs"]
        ],
        "spec": spec,
        "versions": versions,
        "verify": verify,
        "diagnose": diagnose,
    }
    return dict(_plain(summary))


def _steps_to(v: dict[str, Any], a: dict[str, Any], best: dict[str, Any]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    lc = v["learning_curve"]
    for key in FRACTIONS:
        level = best.get(key)
        entry: dict[str, Any] = {"threshold": level, "iqm_curve": None, "runs_reached": 0}
        entry["per_run"] = {}
        if level is not None and lc is not None:
            entry["iqm_curve"] = stats.steps_to_threshold(
                lc["steps"], lc["true_metric"]["iqm"], level
            )
            per = {
                str(s): stats.steps_to_threshold(lc["steps"], row, level)
                for s, row in zip(v["runs"]["seeds"], a["true_curves"], strict=True)
            }
            entry["per_run"] = per
            entry["runs_reached"] = sum(x is not None for x in per.values())
        out[key] = entry
    return out


def _overview(
    spec: Mapping[str, Any],
    results: Mapping[str, Sequence[RunResult]],
    variants: Mapping[str, Any],
    baseline: str,
) -> dict[str, Any]:
    spec_seeds = _lookup(spec, "seeds")
    seeds = (
        list(spec_seeds)
        if isinstance(spec_seeds, (list, tuple))
        else sorted({r.seed for runs in results.values() for r in runs})
    )
    envs = sorted({e for runs in results.values() for r in runs for e in r.final if e != TRAIN_ENV})
    steps = [p.step for runs in results.values() for r in runs for p in r.curve]
    budget = _lookup(spec, "budget")
    env_variants = _lookup(spec, "env_variants")
    if isinstance(env_variants, Mapping):
        env_variants = {k: _env_label(e) for k, e in env_variants.items()}
    tm = _lookup(spec, "true_metric")
    return {
        "name": _lookup(spec, "name"),
        "env": _env_label(_lookup(spec, "env")),
        "budget": budget if budget is not None else (max(steps) if steps else None),
        "seeds": seeds,
        "n_seeds": len(seeds),
        "variants": list(variants),
        "baseline": baseline,
        "trainer": _lookup(spec, "trainer"),
        "evaluation": _lookup(spec, "evaluation"),
        "true_metric": tm,
        "env_variants": env_variants if env_variants is not None else envs,
        "runs_total": sum(len(r) for r in results.values()),
        "runs_finished": sum(v["runs"]["finished"] for v in variants.values()),
        "runs_failed": sum(v["runs"]["failed"] for v in variants.values()),
    }
