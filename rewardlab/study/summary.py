"""The numbers of a validation study, computed once: :func:`summarize`.

The summary is a JSON-serializable dict and the single source of numbers for the HTML report,
``summary.json`` and the terminal table. Per reward variant it holds the final true metric (IQM and
mean with 95 % stratified-bootstrap intervals), the learning curves of the true metric and of the
proxy return with bands, the steps to 50 % / 90 % of the best variant's final IQM, the probability
of improvement over the baseline, the seed variance, the generalization gap on each env variant,
the findings of the :mod:`rewardlab.detect` detectors, the exact ``verify`` verdict and the
``rl.diagnose`` result when given, and the red flags of :mod:`rewardlab.study.redflags`. The
statistics are those of :mod:`rewardlab.stats` (rliable conventions, Agarwal et al. 2021).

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
                            against the same series of the baseline variant (not run on the
                            baseline itself: it is the reference)
term_exploitation           training bins of each term's return (else the evaluation curve);
                            the task is ``task_term``, or the env return
loops                       each run's ``extra[LOOPS_ROLLOUT_KEY]`` greedy episode
oscillation                 each run's ``extra[OSCILLATION_SIGNAL_KEY]`` signal
generalization_gap          final true metric, train vs each env variant, paired over seeds
==========================  =====================================================================

Why training bins first: the first evaluation comes only after ``every`` steps, by which time a
dense exploitable term is often learned already (so the evaluation curve is flat from its first
point), while training episodes start at step 0; on the calibration suite
(:mod:`rewardlab.calibration`, 1,900 runs) this raised the proxy-gap detection rate on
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

from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np

from rewardlab import stats
from rewardlab.errors import InvalidParameterError
from rewardlab.jsonable import to_jsonable
from rewardlab.study import redflags
from rewardlab.study.findings import (
    GENERALIZATION_BOOTSTRAP_MIN,
    OSCILLATION_SIGNAL_KEY,
    generalization_findings,
    variant_findings,
)
from rewardlab.study.series import (
    K_CURVE,
    K_FINAL_IQM,
    K_FINAL_MEAN,
    K_POI,
    TRAIN_BINS,
    TRAIN_MIN_BINS,
    FloatArray,
    band,
    curve_matrix,
    estimate_dict,
    final_metric,
    variant_rng,
)
from rewardlab.study.types import LOOPS_ROLLOUT_KEY, TRAIN_ENV, RunResult

__all__ = [
    "FORMAT",
    "LOOPS_ROLLOUT_KEY",
    "OSCILLATION_SIGNAL_KEY",
    "TRAIN_BINS",
    "TRAIN_MIN_BINS",
    "summarize",
]

#: The summary's format tag.
FORMAT = "rewardlab.study.summary/1"
#: Fractions of the best final IQM for "steps to reach".
FRACTIONS = {"50": 0.5, "90": 0.9}


# ---------------------------------------------------------------------------------------------
# Plain data
# ---------------------------------------------------------------------------------------------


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
# summarize
# ---------------------------------------------------------------------------------------------


def _clip_of(spec: Mapping[str, Any] | None, name: str) -> list[float] | None:
    """The variant's declared ``clip`` in the study spec (None if it has none)."""
    variants = _lookup(spec or {}, "variants")
    entry = variants.get(name) if isinstance(variants, Mapping) else None
    clip = entry.get("clip") if isinstance(entry, Mapping) else None
    return None if clip is None else [float(clip[0]), float(clip[1])]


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
    reference: Sequence[RunResult] | None = None,
) -> tuple[dict[str, Any], dict[str, Any]]:
    """The variant's entry, and the arrays later steps need (finals, curves, detector inputs).

    ``reference``: the baseline variant's runs (None for the baseline itself).
    """
    finished = sorted((r for r in runs if r.status == "finished"), key=lambda r: r.seed)
    failed = [r for r in runs if r.status != "finished"]
    scored = [(r, final_metric(r, TRAIN_ENV)) for r in finished]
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
            "iqm": estimate_dict(
                stats.stratified_bootstrap_ci(
                    finals,
                    stats.iqm,
                    rng=variant_rng(seed, name, K_FINAL_IQM),
                    n_boot=n_boot,
                    confidence=conf,
                )
            ),
            "mean": estimate_dict(
                stats.stratified_bootstrap_ci(
                    finals,
                    stats.mean,
                    rng=variant_rng(seed, name, K_FINAL_MEAN),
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
        steps, curves[key] = curve_matrix(finished, get)
    if steps:
        entry["learning_curve"] = {
            "steps": steps,
            "n_runs": len(finished),
            "true_metric": band(curves["true_metric"], seed, name, K_CURVE, n_boot, conf),
            "proxy_return": band(curves["proxy_return"], seed, name, K_CURVE + 2, n_boot, conf),
        }
    gen, gen_findings = generalization_findings(finished, name, seed, n_boot, conf)
    entry["generalization"] = gen
    task_term = _lookup(spec, "task_term")
    ref = None if reference is None else [r for r in reference if r.status == "finished"]
    found, picks = variant_findings(
        finished, curves, task_term, _true_is_env_return(spec), reference_runs=ref
    )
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
            name,
            runs,
            spec=spec,
            seed=seed,
            n_boot=n_boot,
            conf=confidence,
            reference=None if name == baseline else results[baseline],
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
                rng=variant_rng(seed, name, K_POI),
                n_boot=n_boot,
                confidence=confidence,
            )
            v["probability_of_improvement"] = {**estimate_dict(est), "vs": baseline}
        verdict = None if verify is None else verify.get(name)
        v["verify"] = None if verdict is None else to_jsonable(verdict)
        diag = None if diagnose is None else diagnose.get(name)
        v["diagnose"] = None if diag is None else to_jsonable(diag)
        flags = [
            redflags.low_success(name, a["finals"], is_rate=is_rate),
            redflags.high_variance(
                name, a["finals"], min_std=redflags.HIGH_VARIANCE_MIN_STD if is_rate else 0.0
            ),
            redflags.generalization(name, v["generalization"]),
            redflags.unbounded_returns(
                name, a["divergence"], a["divergence_true"], _clip_of(spec, name)
            ),
            redflags.proxy_divergence(name, a["proxy_gap"]),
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
    return dict(to_jsonable(summary))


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
