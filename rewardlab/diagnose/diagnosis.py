"""The result of :func:`rewardlab.diagnose`: :class:`Diagnosis`, plain data with a readable ``str``.

``to_dict()`` is JSON-ready (numpy types become Python numbers; NaN and ±inf become None).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import Any

from rewardlab.diagnose.recommend import LABELS, pct
from rewardlab.diagnose.stats import Distribution
from rewardlab.jsonable import to_jsonable
from rewardlab.lint import LintReport

__all__ = ["CreditWindow", "Diagnosis", "Horizon", "ReturnScale", "SuccessRate", "TermStats"]


@dataclass(frozen=True)
class TermStats:
    """Per-step statistics of one term over every step of the rollout.

    ``mean``, ``std`` (population), ``min``, ``max`` and ``nonzero_fraction`` are of the
    *unweighted* values (as in ``info["reward_terms"]``); ``abs_share`` and ``episode_return_mean``
    include the weight: ``abs_share_i = Σ_t |w_i·x_{i,t}| / Σ_j Σ_t |w_j·x_{j,t}|`` (NaN when every
    term is always 0), and ``episode_return_mean`` is the mean over episodes of ``Σ_t w_i·x_{i,t}``.
    """

    weight: float
    mean: float
    std: float
    min: float
    max: float
    nonzero_fraction: float
    abs_share: float
    episode_return_mean: float


@dataclass(frozen=True)
class SuccessRate:
    """The policy's success rate ``k/n`` with a Wilson score interval, and the criterion used."""

    successes: int
    episodes: int
    rate: float
    low: float
    high: float
    confidence: float
    criterion: str

    @property
    def interval(self) -> tuple[float, float]:
        """``(low, high)``."""
        return self.low, self.high


@dataclass(frozen=True)
class Horizon:
    """The effective horizon ``H = 1/(1−γ)`` (∞ for γ = 1) against the mean episode length ``L``.

    ``ratio = L / H``; ``discount_at_mean_length = γ^L``, the weight a reward ``L`` steps ahead
    gets in the discounted return.
    """

    gamma: float
    effective_horizon: float
    mean_length: float
    ratio: float
    discount_at_mean_length: float


@dataclass(frozen=True)
class CreditWindow:
    """Steps between non-zero task rewards (see :func:`~.stats.gaps_between_nonzero`).

    ``gaps`` summarizes every gap of every episode; ``fraction_episodes_without`` is the fraction
    of episodes with no non-zero task reward (they contribute no gap); ``task_nonzero_fraction`` is
    the fraction of steps where the task reward is non-zero.
    """

    gaps: Distribution
    fraction_episodes_without: float
    task_nonzero_fraction: float


@dataclass(frozen=True)
class ReturnScale:
    """The scale of the return a critic regresses on, before and after normalization.

    ``raw_*`` use the weighted total before normalization (``info["reward_raw"]``),
    ``normalized_*`` the raw total normalized with the normalizer's statistics frozen at the end of
    the rollout (the steady state, :func:`~rewardlab.diagnose.core.frozen_replay`), and
    ``normalized_online_std`` the reward as the learner received it during the rollout, statistics
    updating (warm-up included). ``*_std`` is the population std of the discounted return-to-go
    ``G_t`` over every visited step (:func:`~.stats.discounted_returns_to_go`, no bootstrap past an
    episode's end); ``*_episode_std`` the std of ``G_0`` over episodes. ``normalizer`` describes
    the normalizer and ``final_scale`` is its divisor at the end of the rollout
    (``normalizer.scale``; None if it has none).
    """

    raw_std: float
    raw_episode_std: float
    normalized_std: float
    normalized_episode_std: float
    normalized_online_std: float
    normalizer: str
    final_scale: float | None


@dataclass(frozen=True)
class Diagnosis:
    """What :func:`rewardlab.diagnose` measured, and the design it recommends.

    Attributes:
        env: the env id (``env.spec.id``) or the env's class name.
        policy: which policy was rolled out.
        episodes: number of episodes; ``steps``: total steps.
        seed: the rollout seed; ``gamma``: the learner's discount.
        task: the task term's name, or None when the env reward served as the task signal.
        signal_terms: the terms counted as learning signal (task + potential-based shaping).
        signal_nonzero_fraction: fraction of steps where any signal term is non-zero.
        terms: ``{name: TermStats}``.
        success: the success rate and its Wilson interval.
        episode_length: the distribution of episode lengths; ``truncated_fraction``: the fraction
            of episodes that were truncated.
        horizon, credit_window, return_scale: see their classes.
        recommendation: ``"sparse"``, ``"dense"`` or ``"hybrid"`` (meanings in
            :mod:`rewardlab.diagnose.recommend`); ``rule``: the rule that produced it;
            ``reasons``: the reasons, with the numbers they used.
        lint: the linter's report on the reward pipeline.
    """

    env: str
    policy: str
    episodes: int
    steps: int
    seed: int
    gamma: float
    task: str | None
    signal_terms: tuple[str, ...]
    signal_nonzero_fraction: float
    terms: dict[str, TermStats]
    success: SuccessRate
    episode_length: Distribution
    truncated_fraction: float
    horizon: Horizon
    credit_window: CreditWindow
    return_scale: ReturnScale
    recommendation: str
    rule: str
    reasons: tuple[str, ...]
    lint: LintReport

    def to_dict(self) -> dict[str, Any]:
        """A JSON-ready copy (``json.dumps(d.to_dict())`` works)."""
        out = {f.name: to_jsonable(getattr(self, f.name)) for f in fields(self)}
        out["recommendation_meaning"] = LABELS[self.recommendation]
        return dict(out)

    def __str__(self) -> str:
        return "\n".join(_lines(self))


def _num(x: float | None) -> str:
    if x is None or (isinstance(x, float) and math.isnan(x)):
        return "–"
    if math.isinf(x):
        return "∞"
    return f"{x:.4g}"


def _lines(d: Diagnosis) -> list[str]:
    task = repr(d.task) if d.task is not None else "the env reward"
    out = [
        f"rewardlab diagnose: {d.env} — {d.episodes} episodes, {d.steps} steps, {d.policy} "
        f"policy, seed {d.seed}, γ = {d.gamma:g}",
        "",
        f"  {'term':<16} {'weight':>7} {'mean':>10} {'std':>10} {'min':>10} {'max':>10}"
        f" {'non-zero':>9} {'|share|':>8}",
    ]
    for name, t in d.terms.items():
        out.append(
            f"  {name:<16} {t.weight:>7.3g} {_num(t.mean):>10} {_num(t.std):>10}"
            f" {_num(t.min):>10} {_num(t.max):>10} {pct(t.nonzero_fraction):>9}"
            f" {(pct(t.abs_share) if math.isfinite(t.abs_share) else '–'):>8}"
        )
    s, el, h, c, rs = d.success, d.episode_length, d.horizon, d.credit_window, d.return_scale
    gaps = c.gaps
    out += [
        "",
        f"  success        {s.successes}/{s.episodes} = {pct(s.rate)} "
        f"({pct(s.confidence)} Wilson CI {pct(s.low)}–{pct(s.high)})",
        f"                 criterion: {s.criterion}",
        f"  length         mean {_num(el.mean)}, median {_num(el.median)}, min {_num(el.min)}, "
        f"p5 {_num(el.p5)}, p95 {_num(el.p95)}, max {_num(el.max)}; "
        f"truncated {pct(d.truncated_fraction)}",
        f"  horizon        1/(1−γ) = {_num(h.effective_horizon)} steps vs mean length "
        f"{_num(h.mean_length)} (L/H = {_num(h.ratio)}, γ^L = {_num(h.discount_at_mean_length)})",
        f"  credit window  {task} non-zero on {pct(c.task_nonzero_fraction)} of steps; "
        + (
            f"steps between rewards: median {_num(gaps.median)}, mean {_num(gaps.mean)}, "
            f"p95 {_num(gaps.p95)}, max {_num(gaps.max)}; "
            if gaps.n
            else "no reward observed; "
        )
        + f"{pct(c.fraction_episodes_without)} of episodes without one",
        f"  return scale   std of discounted return-to-go: raw {_num(rs.raw_std)}, "
        f"normalized {_num(rs.normalized_std)} (online, with warm-up: "
        f"{_num(rs.normalized_online_std)}; {rs.normalizer}"
        + (f", final divisor {_num(rs.final_scale)})" if rs.final_scale is not None else ")"),
        "",
        f"  recommendation {d.recommendation.upper()}: {LABELS[d.recommendation]} ({d.rule})",
    ]
    out += [f"    - {r}" for r in d.reasons]
    out += [
        "",
        "  lint           " + ("no findings" if not d.lint else f"{len(d.lint)} finding(s)"),
    ]
    out += [f"    - {f}" for f in d.lint]
    return out
