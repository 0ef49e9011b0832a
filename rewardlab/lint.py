"""The reward-pipeline linter: transforms and terms that change what is optimal.

``rl.lint(reward, learner_gamma=..., normalize=..., clip=...)`` returns a :class:`LintReport` of
:class:`LintFinding` s, each with a code, a severity (``"error"``, ``"warning"``, ``"info"``), the
term it concerns, an explanation and the fix. (A detector's result is the other kind of finding,
:class:`rewardlab.detect.Finding`: an effect size and a significance on arrays.)

| code | finding |
|---|---|
| RL001 | clipping after potential-based shaping (breaks the invariance guarantee) |
| RL002 | mean-subtracting normalization in an episodic task (a living bonus/penalty) |
| RL003 | shaping γ ≠ learner γ |
| RL004 | normalizer γ ≠ learner γ |
| RL005 | non-Markovian term without the previous action in the observation |
| RL006 | a progress bonus that is not a potential difference |
| RL007 | a potential table with non-zero values at terminal states |
| RL008 | an unbounded term with no clip or bound |
| RL009 | learner γ unknown, so shaping/normalizer discounts cannot be checked |

Example:
    >>> import rewardlab as rl
    >>> reward = rl.Reward({"task": rl.terms.EnvReward(),
    ...                     "shaping": rl.PotentialShaping(lambda o: -o[..., 0], gamma=0.9)})
    >>> report = rl.lint(reward, learner_gamma=0.99, clip=(-1.0, 1.0))
    >>> [f.code for f in report]
    ['RL003', 'RL001']
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Sequence
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from rewardlab.checks import check_gamma
from rewardlab.errors import InvalidParameterError
from rewardlab.reward import Reward
from rewardlab.shaping.potentials import TablePotential
from rewardlab.terms.auxiliary import ProgressBonus

__all__ = ["LintFinding", "LintReport", "lint"]

_SEVERITY_RANK = {"info": 0, "warning": 1, "error": 2}


@dataclass(frozen=True)
class LintFinding:
    """One linter finding.

    Attributes:
        code: stable identifier (``RL001``…).
        severity: ``"error"`` (the optimal policy can change), ``"warning"`` (it can change under
            common conditions) or ``"info"`` (worth knowing).
        term: the term concerned, or None for the pipeline as a whole.
        message: what is wrong and why.
        fix: what to do.
    """

    code: str
    severity: str
    term: str | None
    message: str
    fix: str

    def to_dict(self) -> dict[str, Any]:
        """Plain-data form (for ``--json`` output)."""
        return asdict(self)

    def __str__(self) -> str:
        where = f" [{self.term}]" if self.term else ""
        return f"{self.code} {self.severity}{where}: {self.message} Fix: {self.fix}"


class LintReport(Sequence[LintFinding]):
    """An ordered, read-only list of findings; ``str()`` gives one line per finding."""

    def __init__(self, findings: Sequence[LintFinding]) -> None:
        self._findings = tuple(findings)

    def __getitem__(self, i: Any) -> Any:
        return self._findings[i]

    def __len__(self) -> int:
        return len(self._findings)

    def __iter__(self) -> Iterator[LintFinding]:
        return iter(self._findings)

    def at_least(self, severity: str) -> LintReport:
        """The findings of this severity or worse."""
        rank = _SEVERITY_RANK[severity]
        return LintReport([f for f in self if _SEVERITY_RANK[f.severity] >= rank])

    @property
    def codes(self) -> list[str]:
        """The codes of the findings, in order."""
        return [f.code for f in self]

    def to_dict(self) -> list[dict[str, Any]]:
        """Plain-data form."""
        return [f.to_dict() for f in self]

    def __str__(self) -> str:
        if not self._findings:
            return "rewardlab.lint: no findings"
        return "\n".join(str(f) for f in self._findings)

    __repr__ = __str__


def lint(
    reward: Reward,
    learner_gamma: float | None = None,
    normalize: Any = None,
    clip: tuple[float, float] | None = None,
    *,
    episodic: bool = True,
    obs_has_prev_action: bool = False,
) -> LintReport:
    """Check a reward pipeline for transforms and terms that can change the optimal policy.

    Args:
        reward: the reward.
        learner_gamma: the learner's discount.
        normalize: the normalizer the pipeline applies (``rl.ReturnScaling``, ``rl.RewardZScore``).
        clip: the ``(low, high)`` clip the pipeline applies after normalization.
        episodic: whether episodes end (terminate) — mean subtraction matters then.
        obs_has_prev_action: whether the observation includes the previous action.
    """
    if not isinstance(reward, Reward):
        raise InvalidParameterError(f"rl.lint: expected an rl.Reward, got {reward!r}.")
    if learner_gamma is not None:
        learner_gamma = check_gamma(learner_gamma, "rl.lint learner_gamma")
    findings: list[LintFinding] = []
    shaping = reward.shaping_terms()
    norm_clip = getattr(normalize, "clip", None)
    clips = [c for c in (norm_clip, clip) if c is not None]

    if shaping and clips:
        where = "the normalizer's clip" if norm_clip is not None and clip is None else "clip"
        findings.append(
            LintFinding(
                "RL001",
                "warning",
                ", ".join(shaping),
                f"{where} {clips[0]} is applied after potential-based shaping. Clipping saturates "
                "(values beyond a bound lose their ordering) and the clipped shaping no longer "
                "telescopes, so the optimal policy can change.",
                "widen or remove the clip, or clip only the task term before adding the shaping "
                "(e.g. bound the task term itself).",
            )
        )
    if getattr(normalize, "subtracts_mean", False) and episodic:
        findings.append(
            LintFinding(
                "RL002",
                "warning",
                None,
                f"{type(normalize).__name__} subtracts a running mean. In episodic tasks whose "
                "length depends on the policy, that is a per-step constant — a living bonus or "
                "penalty — which can change the optimal policy (rush to end episodes, or avoid "
                "ending them).",
                "use rl.ReturnScaling (divides by the return's std, never subtracts a mean).",
            )
        )
    for name, term in shaping.items():
        if learner_gamma is not None and not math.isclose(term.gamma, learner_gamma):
            findings.append(
                LintFinding(
                    "RL003",
                    "error",
                    name,
                    f"shaping uses gamma={term.gamma} but the learner uses "
                    f"gamma={learner_gamma}; the shaped return then does not telescope and the "
                    "optimal policy can change.",
                    f"build the shaping with gamma={learner_gamma}.",
                )
            )
        pot = term.potential
        if isinstance(pot, TablePotential) and pot.terminal is not None:
            nz = np.flatnonzero(pot.terminal & (pot.values != 0.0))
            if nz.size:
                findings.append(
                    LintFinding(
                        "RL007",
                        "info",
                        name,
                        f"the potential table is non-zero at terminal states {nz[:10].tolist()}. "
                        "rewardlab's shaping uses Φ = 0 on termination, so this pipeline is "
                        "fine, but the same table used by another tool would break invariance "
                        "(a non-zero terminal potential is weighted by γ^T).",
                        "set the table to 0 at every terminal state (holes and crashes too).",
                    )
                )
    norm_gamma = getattr(normalize, "gamma", None)
    if norm_gamma is not None and learner_gamma is not None:
        if not math.isclose(norm_gamma, learner_gamma):
            findings.append(
                LintFinding(
                    "RL004",
                    "warning",
                    None,
                    f"the normalizer's return accumulator uses gamma={norm_gamma} but the learner "
                    f"uses gamma={learner_gamma}: it scales by the spread of a different return "
                    "than the one the critic estimates.",
                    f"build the normalizer with gamma={learner_gamma}.",
                )
            )
    if learner_gamma is None and (shaping or norm_gamma is not None):
        findings.append(
            LintFinding(
                "RL009",
                "info",
                None,
                "learner_gamma was not given, so the discounts of shaping and normalization "
                "could not be checked against the learner's.",
                "pass learner_gamma= (the discount your RL algorithm uses).",
            )
        )
    for name, any_term in reward.items():
        if not any_term.markovian and not obs_has_prev_action:
            findings.append(
                LintFinding(
                    "RL005",
                    "warning",
                    name,
                    "this term depends on the previous action, which the observation does not "
                    "contain: the reward is non-Markovian for the learner.",
                    "wrap the env in rl.wrappers.PreviousActionObservation (and pass "
                    "obs_has_prev_action=True for vector envs).",
                )
            )
        if isinstance(any_term, ProgressBonus):
            findings.append(
                LintFinding(
                    "RL006",
                    "error",
                    name,
                    "a bonus for getting closer is not a potential difference: moving away costs "
                    "nothing, so a back-and-forth loop earns the bonus forever and the optimal "
                    "policy can stop reaching the goal.",
                    "use rl.PotentialShaping(Φ = −distance, gamma=learner_gamma) instead.",
                )
            )
        if any_term.bounded is False and not clips:
            findings.append(
                LintFinding(
                    "RL008",
                    "warning",
                    name,
                    "this term has no bound and nothing clips the total: an agent can exploit it "
                    "(returns that grow without bound).",
                    "give the term a bound (e.g. ForwardProgress(max_speed=...)) or pass clip=.",
                )
            )
    order = {"error": 0, "warning": 1, "info": 2}
    findings.sort(key=lambda f: (order[f.severity], f.code))
    return LintReport(findings)
