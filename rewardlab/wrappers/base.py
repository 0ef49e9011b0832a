"""What the three reward wrappers share: building the pipeline and linting.

The info keys live in :mod:`rewardlab.wrappers.info_keys` (re-exported here for the wrappers).
"""

from __future__ import annotations

import warnings
from typing import Any

from rewardlab.errors import LintWarning
from rewardlab.pipeline import RewardPipeline
from rewardlab.reward import Reward
from rewardlab.wrappers.info_keys import INFO_ENV, INFO_EPISODE_TERMS, INFO_RAW, INFO_TERMS

__all__ = [
    "INFO_ENV",
    "INFO_EPISODE_TERMS",
    "INFO_RAW",
    "INFO_TERMS",
    "PipelineAccess",
    "build_pipeline",
]


def build_pipeline(
    reward: Reward,
    *,
    normalize: Any,
    clip: tuple[float, float] | None,
    learner_gamma: float | None,
    lint: bool,
    obs_has_prev_action: bool,
    engine: str = "auto",
) -> RewardPipeline:
    """Build the pipeline and, unless ``lint`` is False, warn once with the linter's findings."""
    pipeline = RewardPipeline(reward, normalize=normalize, clip=clip, engine=engine)
    if lint:
        from rewardlab.lint import lint as run_lint

        report = run_lint(
            reward,
            learner_gamma=learner_gamma,
            normalize=normalize,
            clip=clip,
            obs_has_prev_action=obs_has_prev_action,
        )
        serious = report.at_least("warning")
        if serious:
            warnings.warn(
                "rewardlab.lint found problems in this reward pipeline (pass lint=False to "
                "rl.wrap to silence):\n" + str(serious),
                LintWarning,
                stacklevel=4,
            )
    return pipeline


class PipelineAccess:
    """The ``reward`` and ``normalizer`` properties every reward wrapper exposes."""

    pipeline: RewardPipeline

    @property
    def reward(self) -> Reward:
        """The reward this wrapper computes."""
        return self.pipeline.reward

    @property
    def normalizer(self) -> Any:
        """The normalizer (its ``state_dict()`` belongs beside your checkpoint), or None."""
        return self.pipeline.normalizer
