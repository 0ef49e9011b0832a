"""Stable-Baselines3 integration (extra ``sb3``): a callback that logs every reward term.

Importing this module imports SB3; ``rewardlab`` itself never does unless you use it.

Example (not run as a doctest: it trains)::

    import rewardlab as rl
    from rewardlab.sb3 import RewardTermsCallback
    model.learn(10_000, callback=RewardTermsCallback())   # TensorBoard: reward_terms/<name>
"""

from __future__ import annotations

from rewardlab.errors import require_extra

require_extra("stable_baselines3", "sb3", "rewardlab.sb3")

from stable_baselines3.common.callbacks import BaseCallback  # noqa: E402

from rewardlab.wrappers.info_keys import INFO_EPISODE_TERMS  # noqa: E402

__all__ = ["RewardTermsCallback"]


class RewardTermsCallback(BaseCallback):
    """Record each term's per-episode sum in SB3's logger as ``reward_terms/<name>``.

    The value logged at each dump is the mean over the episodes that ended since the previous
    dump (``logger.record_mean``), the same convention SB3 uses for ``rollout/ep_rew_mean``.
    It reads ``info["episode_reward_terms"]``, which both :func:`rewardlab.wrap` on the VecEnv and
    :func:`rewardlab.wrap` on each Gymnasium env inside it provide, from ``self.locals["infos"]``
    (SB3's documented callback interface).

    Args:
        prefix: the logger key prefix.
    """

    def __init__(self, prefix: str = "reward_terms", verbose: int = 0) -> None:
        super().__init__(verbose)
        self.prefix = prefix
        self.episodes = 0

    def _on_step(self) -> bool:
        for info in self.locals.get("infos", ()):
            sums = info.get(INFO_EPISODE_TERMS)
            if sums:
                self.episodes += 1
                for name, value in sums.items():
                    self.logger.record_mean(f"{self.prefix}/{name}", float(value))
        return True
