"""The sparse / dense / hybrid rule set of :func:`rewardlab.diagnose`, as one pure function.

Each label names the **reward design to use**:

* ``"dense"`` — keep a dense reward: the learning signal (the task term plus any potential-based
  shaping terms) is already non-zero on most steps; adding shaping is not needed.
* ``"sparse"`` — keep the sparse task reward alone: it is non-zero on few steps, but a random
  policy already reaches it often and soon enough for the learner; shaping would only add the risk
  of a misleading potential.
* ``"hybrid"`` — the sparse task reward **plus potential-based shaping**
  ``F = γ·Φ(s′) − Φ(s)`` (Ng, Harada & Russell, 1999): a dense guide that keeps the optimal policy.

The rules, applied in order (ρ = fraction of steps, p̂ = random-policy success rate,
``H = 1/(1−γ)``, ``g̃`` = median number of steps between non-zero task rewards):

1. ρ(signal informative) ≥ :data:`DENSE_FRACTION` (50 %) ⇒ ``"dense"``. A step is
   *informative* when the signal's value there differs from its most common per-step value over
   the rollouts: density is judged by information, not by non-zero frequency. A reward that is
   constant across the states the policy visits while most episodes are truncated —
   MountainCar's −1 per step, with 0 % random success — is non-zero everywhere but gives every
   episode the same return, so it counts as sparse here. (CartPole's constant +1 stays dense: its
   episodes *terminate* at different times, and that is its information.)
2. p̂ ≥ :data:`LOW_SUCCESS` (10 %) and ``g̃ ≤ H`` ⇒ ``"sparse"``. (p̂ is the success rate of
   the policy rolled out: the reasons say "random success" for the default uniform random
   policy, "policy success" for a policy you gave.)
3. otherwise (random success below 10 %, or rewards further apart than the horizon, or no task
   reward at all) ⇒ ``"hybrid"``: add potential-based shaping.

10 % is the threshold of the study report's red flag "success < 10 % ⇒ reward too sparse ⇒ add
potential-based shaping" (SPEC §8). Terms that are neither the task nor potential-based (an
action cost, a progress bonus) are not counted as signal: they do not lead to the goal, or they
may change the optimal policy; the reasons name them when they are dense.

Note:
    The rules measure density, not direction: a task reward that is dense only through an action
    cost (MountainCarContinuous's env reward) passes rule 1. The reasons then add a note when the
    random policy succeeds on < 10 % of episodes, ≥ 50 % are truncated (it never finishes) and
    no shaping term is present. Give the goal bonus and the cost as separate terms (the bonus as
    the task term) to have rule 3 judge the goal signal alone.

Example:
    >>> rec = recommend(signal_fraction=0.004, task_fraction=0.004, success_rate=0.0,
    ...                 success_ci=(0.0, 0.019), episodes=200, mean_length=31.1,
    ...                 median_gap=math.inf, fraction_without=1.0, gamma=0.99)
    >>> rec.label, rec.rule
    ('hybrid', 'rule 3: sparse signal and low random success')
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

__all__ = ["DENSE_FRACTION", "LABELS", "LOW_SUCCESS", "Recommendation", "pct", "recommend"]

#: The signal is dense when it is non-zero on at least this fraction of steps.
DENSE_FRACTION = 0.5
#: Random success below this rate counts as low (the study report's "reward too sparse" flag).
LOW_SUCCESS = 0.10
#: The labels and the design each recommends.
LABELS: dict[str, str] = {
    "dense": "keep the dense reward; no shaping needed",
    "sparse": "keep the sparse task reward alone; no shaping needed",
    "hybrid": "add potential-based shaping to the sparse task reward",
}


@dataclass(frozen=True)
class Recommendation:
    """A label of :data:`LABELS`, the rule that produced it and the reasons, with their numbers."""

    label: str
    rule: str
    reasons: tuple[str, ...]


def pct(x: float) -> str:
    """A fraction as a percentage with three significant digits.

    Example:
        >>> pct(0.004), pct(0.99812), pct(0.0)
        ('0.4 %', '99.8 %', '0 %')
    """
    return f"{100.0 * x:.3g} %"


def _steps(x: float) -> str:
    return "∞" if math.isinf(x) else f"{x:.3g}"


def recommend(
    *,
    signal_fraction: float,
    task_fraction: float,
    success_rate: float,
    success_ci: tuple[float, float],
    episodes: int,
    mean_length: float,
    median_gap: float,
    fraction_without: float,
    gamma: float,
    truncated_fraction: float = 0.0,
    task: str = "task",
    signal_terms: Sequence[str] = ("task",),
    other_dense: Mapping[str, float] | None = None,
    shaping_fraction: Mapping[str, float] | None = None,
    informative_fraction: float | None = None,
    constant_value: float | None = None,
    random_policy: bool = True,
) -> Recommendation:
    """Apply the rule set of the module docstring to a diagnosis' numbers.

    Args:
        signal_fraction: fraction of steps where the task term or a potential-based shaping term
            is non-zero.
        task_fraction: fraction of steps where the task term is non-zero.
        success_rate: the random-policy success rate p̂.
        success_ci: its confidence interval.
        episodes: the number of episodes behind p̂.
        mean_length: the mean episode length.
        median_gap: the median number of steps between non-zero task rewards (∞ if none).
        fraction_without: the fraction of episodes with no non-zero task reward.
        gamma: the learner's discount.
        truncated_fraction: the fraction of episodes that were truncated (for a note).
        task: the task term's name (for the reasons).
        signal_terms: the terms counted as signal (for the reasons).
        other_dense: ``{name: non-zero fraction}`` of the dense terms that are not signal.
        shaping_fraction: ``{name: non-zero fraction}`` of the potential-based shaping terms.
        informative_fraction: fraction of steps where the signal differs from its most common
            per-step value (``None``: taken equal to ``signal_fraction``).
        constant_value: that most common value (for the reasons).
        random_policy: whether the rollouts used the uniform random policy (the reasons say
            "random success"; otherwise "policy success").
    """
    horizon = math.inf if gamma >= 1.0 else 1.0 / (1.0 - gamma)
    lo, hi = success_ci
    who = "random" if random_policy else "policy"
    success = f"{who} success {pct(success_rate)} (95 % CI {pct(lo)}–{pct(hi)}, {episodes} ep.)"
    info = signal_fraction if informative_fraction is None else float(informative_fraction)
    # a constant per-step reward still informs through *when* episodes terminate (CartPole's +1);
    # when most episodes are truncated instead, every episode earns the same return: no signal
    constant = info < signal_fraction and truncated_fraction >= DENSE_FRACTION
    signal = (
        f"the signal ({' + '.join(signal_terms)}) is non-zero on {pct(signal_fraction)} of steps"
    )
    length = f"episodes last ~{mean_length:.3g} steps"
    reasons: list[str] = []
    unsignalled = [
        f"{name!r} is non-zero on {pct(frac)} of steps but is not potential-based, so it is not "
        "counted as signal (it does not telescope and may change the optimal policy)"
        for name, frac in (other_dense or {}).items()
    ]
    if constant and signal_fraction >= DENSE_FRACTION and info < DENSE_FRACTION:
        value = "" if constant_value is None else f" ({constant_value:.4g})"
        reasons.append(
            f"{signal}, but it takes one value{value} on {pct(1.0 - info)} of them and "
            f"{pct(truncated_fraction)} of episodes are truncated, so every episode earns about "
            "the same return: a reward that is constant across the states the policy visits "
            "carries no information about which states are better ⇒ sparse for this purpose"
        )
        signal_fraction = info
    if signal_fraction >= DENSE_FRACTION:
        reasons.append(f"{length}, {signal} (≥ {pct(DENSE_FRACTION)}) ⇒ already dense, keep it")
        if (
            success_rate < LOW_SUCCESS
            and truncated_fraction >= DENSE_FRACTION
            and list(signal_terms) == [task]
        ):
            reasons.append(
                f"note: {success} and {pct(truncated_fraction)} of episodes were truncated: the "
                "random policy never finishes, so the dense part may not lead to the goal (e.g. an "
                "action cost); if the task has a goal, add potential-based shaping toward it"
            )
        return Recommendation("dense", "rule 1: dense signal", tuple(reasons))
    if list(signal_terms) != [task]:
        signal += f" ({task!r} alone on {pct(task_fraction)})"
    if constant and info < DENSE_FRACTION:
        signal += f", informative on {pct(info)}"
    base = f"{length}, {signal}, {success}"
    if success_rate >= LOW_SUCCESS and median_gap <= horizon:
        reasons.append(
            f"{base} ≥ {pct(LOW_SUCCESS)}, median {_steps(median_gap)} steps between task rewards "
            f"≤ horizon 1/(1−γ) = {_steps(horizon)} ⇒ the sparse task reward is enough"
        )
        return Recommendation(
            "sparse", "rule 2: sparse signal, reachable", (*reasons, *unsignalled)
        )
    if success_rate < LOW_SUCCESS:
        rule = "rule 3: sparse signal and low random success"
        reasons.append(f"{base} < {pct(LOW_SUCCESS)} ⇒ add potential-based shaping")
    else:
        rule = "rule 3: sparse signal beyond the horizon"
        reasons.append(
            f"{base}, but the median {_steps(median_gap)} steps between task rewards exceed the "
            f"horizon 1/(1−γ) = {_steps(horizon)} ⇒ add potential-based shaping"
        )
    if task_fraction == 0.0:
        reasons.append(f"{task!r} was never non-zero: the learner gets no task signal at all")
    elif info == 0.0:
        reasons.append(f"{task!r} never varied: the learner gets no task signal from it")
    elif fraction_without > 0.0:
        reasons.append(f"{pct(fraction_without)} of episodes have no non-zero {task!r} reward")
    if mean_length > horizon:
        reasons.append(
            f"mean episode length {mean_length:.3g} > horizon {_steps(horizon)}: a reward at the "
            f"end is discounted by γ^L = {gamma**mean_length:.3g}"
        )
    for name, frac in (shaping_fraction or {}).items():
        reasons.append(
            f"the shaping term {name!r} is non-zero on only {pct(frac)} of steps: use a potential "
            "that changes on most steps"
        )
    return Recommendation("hybrid", rule, (*reasons, *unsignalled))
