"""From a variant's runs to arrays: learning-curve matrices and binned training episodes.

Helpers of :func:`rewardlab.study.summary.summarize` and of the detector feeds in
:mod:`rewardlab.study.findings`: the final true metric of a run, the ``(runs, steps)`` matrix of a
learning curve, training episodes averaged per step bin, learning-curve bands, and the plain
(JSON-ready) data and per-quantity generators every interval of the summary uses.
"""

from __future__ import annotations

import zlib
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np
import numpy.typing as npt

from rewardlab import stats
from rewardlab.jsonable import to_jsonable
from rewardlab.study.types import TRAIN_ENV, RunResult

FloatArray = npt.NDArray[np.float64]

#: Training episodes are averaged into this many equal-width step bins (per run, then across runs)
#: before the detectors that read training episodes see them.
TRAIN_BINS = 50
#: Fewest non-empty training bins for a detector to read the training episodes rather than the
#: evaluation curve (the divergence detector's minimum length).
TRAIN_MIN_BINS = 16

K_FINAL_IQM, K_FINAL_MEAN, K_CURVE, K_POI, K_GEN = 0, 1, 2, 6, 10


# ---------------------------------------------------------------------------------------------
# Plain data
# ---------------------------------------------------------------------------------------------


def estimate_dict(e: stats.Estimate) -> dict[str, float | None]:
    point, (low, high) = e
    return to_jsonable({"point": point, "low": low, "high": high})


def variant_rng(seed: int, variant: str, k: int) -> np.random.Generator:
    return np.random.default_rng([int(seed), zlib.crc32(variant.encode("utf-8")), k])


# ---------------------------------------------------------------------------------------------
# From RunResults to arrays
# ---------------------------------------------------------------------------------------------


def final_metric(run: RunResult, env: str) -> float | None:
    if env in run.final:
        return float(run.final[env].true_metric)
    if env == TRAIN_ENV and run.curve:
        return float(run.curve[-1].true_metric)
    return None


def curve_matrix(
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


def train_bins(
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


def binned_train(runs: Sequence[RunResult], key: str) -> FloatArray | None:
    """Training-episode ``key`` averaged per step bin within each run, then across runs."""
    out = train_bins(runs, {key: lambda e: e.get(key)})
    return None if out is None else out[key]


def term_of(name: str) -> Callable[[Mapping[str, Any]], Any]:
    def get(e: Mapping[str, Any]) -> Any:
        terms = e.get("term_returns")
        return terms.get(name) if isinstance(terms, Mapping) else None

    return get


def band(
    mat: FloatArray, seed: int, variant: str, k: int, n_boot: int, conf: float
) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for j, (name, metric) in enumerate((("iqm", stats.iqm), ("mean", stats.mean))):
        rng = variant_rng(seed, variant, k + j)
        point, low, high = stats.curve_ci(mat, metric, rng=rng, n_boot=n_boot, confidence=conf)
        out[name], out[f"{name}_low"], out[f"{name}_high"] = point, low, high
    return out
