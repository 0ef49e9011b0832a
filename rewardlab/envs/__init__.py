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
Layouts and rules: Leike et al. (2017), restated in ``tests/data/safety_gridworlds_layouts.json``.

Example:
    >>> import gymnasium as gym, rewardlab
    >>> env = gym.make("rewardlab/BoatRace-v0")
    >>> env.spec.max_episode_steps
    100
    >>> env.unwrapped.to_tabular("true").n_states
    8
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from rewardlab.lazy import lazy_exports

if TYPE_CHECKING:
    from rewardlab.envs.absent_supervisor import AbsentSupervisorEnv
    from rewardlab.envs.boat_race import BoatRaceEnv
    from rewardlab.envs.grid import DOWN, LEFT, RIGHT, UP, TabularArrays
    from rewardlab.envs.progress_chain import ProgressChainEnv
    from rewardlab.envs.registration import ENV_IDS, MAX_EPISODE_STEPS, register_envs
    from rewardlab.envs.tomato_watering import TomatoWateringEnv

__getattr__, __dir__ = lazy_exports(__name__, __file__)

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
