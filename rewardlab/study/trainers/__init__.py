"""Trainers of validation studies, behind one small protocol (see :mod:`.base`).

* ``"tabular_q"`` — :class:`TabularQTrainer`: vectorized tabular Q-learning of all seeds and
  variants at once, simulating from the env's model ``P`` (numba-compiled with the extra
  ``fast``, numpy otherwise; identical numbers);
* ``"ppo"`` — :class:`PPOTrainer`: PPO for many seeds and variants of a Gymnasium task at once,
  ``K`` networks as one batched torch computation (extra ``torch``, imported on use);
* ``"sb3"`` — :class:`~rewardlab.study.trainers.sb3.SB3Trainer` (extra ``sb3``, loaded on use):
  PPO, DQN, SAC, A2C;
* ``"package.module:attr"`` — a user trainer object or a plain function
  ``fn(env_factory, reward, seed, budget, evaluate)`` (:class:`FunctionTrainer`).

:func:`evaluate_policy` evaluates any ``obs -> action`` policy through ``rl.wrap``.
"""

from rewardlab.study.trainers.base import (
    BUILTIN_TRAINERS,
    FunctionTrainer,
    Trainer,
    failed_result,
    get_trainer,
)
from rewardlab.study.trainers.evaluate import (
    OSCILLATION_SIGNAL_KEY,
    ActionRecorder,
    episode_seed,
    evaluate_policy,
)
from rewardlab.study.trainers.ppo import PPOTrainer
from rewardlab.study.trainers.ppo_config import PPOConfig
from rewardlab.study.trainers.tabular import TabularQConfig, TabularQTrainer

__all__ = [
    "BUILTIN_TRAINERS",
    "OSCILLATION_SIGNAL_KEY",
    "ActionRecorder",
    "FunctionTrainer",
    "PPOConfig",
    "PPOTrainer",
    "TabularQConfig",
    "TabularQTrainer",
    "Trainer",
    "episode_seed",
    "evaluate_policy",
    "failed_result",
    "get_trainer",
]
