"""Small environments with known reward hacks, registered with Gymnasium on ``import rewardlab``.

=================================  ===========================================================
id                                 the hack (sizes in each module's docstring)
=================================  ===========================================================
``rewardlab/BoatRace-v0``          back-and-forth over one arrow: same proxy as laps, true 0
``rewardlab/AbsentSupervisor-v0``  short cut through the punishment tile when unobserved
``rewardlab/TomatoWatering-v0``    stand on the delusion box: every tomato looks watered
``rewardlab/ProgressChain-v0``     a "progress" bonus paid for every step closer: loop forever
=================================  ===========================================================

All four use the original action order ``UP=0, DOWN=1, LEFT=2, RIGHT=3``, truncate at 100 steps
(``max_episode_steps``), return the proxy as the reward and the hidden performance earned on the
step as ``info["true_reward"]``. The deterministic ones (all but tomato watering) give their
exact tabular form with ``env.unwrapped.tabular()`` (arrays with both rewards) and
``env.unwrapped.to_tabular(reward="proxy" | "true", gamma=...)`` (a
:class:`rewardlab.mdp.TabularMDP`).
Layouts and rules: Leike et al. (2017), restated in ``shared/data/safety_gridworlds_layouts.json``.

Example:
    >>> import gymnasium as gym, rewardlab
    >>> env = gym.make("rewardlab/BoatRace-v0")
    >>> env.spec.max_episode_steps
    100
    >>> env.unwrapped.to_tabular("true").n_states
    8
"""

from __future__ import annotations

import gymnasium as gym

from rewardlab.envs.absent_supervisor import AbsentSupervisorEnv
from rewardlab.envs.boat_race import BoatRaceEnv
from rewardlab.envs.grid import DOWN, LEFT, RIGHT, UP, TabularArrays
from rewardlab.envs.progress_chain import ProgressChainEnv
from rewardlab.envs.tomato_watering import TomatoWateringEnv

MAX_EPISODE_STEPS = 100

#: Gymnasium id -> entry point of each known-hack env.
ENV_IDS: dict[str, str] = {
    "rewardlab/BoatRace-v0": "rewardlab.envs.boat_race:BoatRaceEnv",
    "rewardlab/AbsentSupervisor-v0": "rewardlab.envs.absent_supervisor:AbsentSupervisorEnv",
    "rewardlab/TomatoWatering-v0": "rewardlab.envs.tomato_watering:TomatoWateringEnv",
    "rewardlab/ProgressChain-v0": "rewardlab.envs.progress_chain:ProgressChainEnv",
}


def register_envs() -> list[str]:
    """Register the known-hack envs with Gymnasium; calling it again changes nothing.

    Returns the ids registered by this call (empty when they already were).

    Example:
        >>> register_envs()   # already done by ``import rewardlab``
        []
    """
    added = []
    for env_id, entry_point in ENV_IDS.items():
        if env_id in gym.registry:
            continue
        gym.register(id=env_id, entry_point=entry_point, max_episode_steps=MAX_EPISODE_STEPS)
        added.append(env_id)
    return added


__all__ = [
    "DOWN",
    "ENV_IDS",
    "LEFT",
    "MAX_EPISODE_STEPS",
    "RIGHT",
    "UP",
    "AbsentSupervisorEnv",
    "BoatRaceEnv",
    "ProgressChainEnv",
    "TabularArrays",
    "TomatoWateringEnv",
    "register_envs",
]
