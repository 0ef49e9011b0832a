"""Registration of the known-hack envs with Gymnasium, by string entry points.

``import rewardlab`` calls :func:`register_envs`; the env modules themselves load only when
``gymnasium.make`` builds one, so registering costs no more than importing Gymnasium.
"""

from __future__ import annotations

import gymnasium as gym

__all__ = ["ENV_IDS", "MAX_EPISODE_STEPS", "register_envs"]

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
