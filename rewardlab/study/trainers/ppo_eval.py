"""Evaluate the ``K`` policies of a PPO batch together, episode for episode as
:func:`~rewardlab.study.trainers.evaluate.evaluate_policy` does.

Run ``k`` evaluates on ``episodes`` envs of its own, each
``rl.wrap(spec.make(), reward_k, learner_gamma=γ, lint=False)`` and reset with
:func:`~rewardlab.study.trainers.evaluate.episode_seed` ``(seed_k, i)`` for episode ``i``: the
same episodes and the same sums (``proxy_return = Σ info["reward_raw"]``,
``env_return = Σ info["reward_env"]``, per-term returns, the last step's flags and info), but
all ``K × episodes`` episodes step in lockstep with one batched forward pass per step. With a
deterministic schedule the action is the policy's mode (argmax; the Gaussian mean, clipped to
the bounds when sent to the env); otherwise it is sampled from each run's evaluation stream.
The envs are built once and reused at every point.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from rewardlab.errors import EnvInterfaceError
from rewardlab.study.trainers.evaluate import (
    MAX_EVAL_STEPS,
    action_signal,
    episode_seed,
    plain_info,
)
from rewardlab.study.trainers.ppo_engine import PPOBatch
from rewardlab.study.trainers.ppo_envs import SpaceInfo
from rewardlab.study.types import EpisodeRecord, EvalPoint
from rewardlab.wrappers.info_keys import INFO_ENV, INFO_EPISODE_TERMS, INFO_RAW

__all__ = ["BatchEvaluator"]


class BatchEvaluator:
    """``episodes`` evaluation envs per run on one env spec (see the module docstring)."""

    def __init__(
        self,
        spec: Any,
        rewards: list[Any],
        seeds: list[int],
        episodes: int,
        gamma: float,
        info: SpaceInfo,
        keys: np.ndarray,
    ) -> None:
        import rewardlab as rl

        self.spec, self.seeds, self.episodes, self.info = spec, seeds, int(episodes), info
        self.keys = keys
        self.counter = 0
        self.envs = [
            [
                rl.wrap(spec.make(), rewards[k], learner_gamma=gamma, lint=False)
                for _ in range(self.episodes)
            ]
            for k in range(len(seeds))
        ]

    def run(
        self,
        batch: PPOBatch,
        step: int,
        metric: Any,
        deterministic: bool,
        record_actions: bool = False,
    ) -> tuple[list[EvalPoint | None], list[list[list[Any]]]]:
        """One :class:`EvalPoint` per live run (None for a failed run), and, with
        ``record_actions``, each run's per-episode action sequences."""
        k, e, info = len(self.seeds), self.episodes, self.info
        alive = batch.alive
        active = np.repeat(alive[:, None], e, axis=1)
        obs = np.zeros((k, e, info.obs_dim), dtype=np.float32)
        sums = np.zeros((3, k, e))  # proxy, env, length
        records: list[list[EpisodeRecord | None]] = [[None] * e for _ in range(k)]
        actions: list[list[list[Any]]] = [[[] for _ in range(e)] for _ in range(k)]
        for r in range(k):
            if alive[r]:
                for i in range(e):
                    o, _ = self.envs[r][i].reset(seed=episode_seed(self.seeds[r], i))
                    obs[r, i] = info.encode([o])[0]
        while active.any():
            act = batch.act(obs, self.counter, deterministic=deterministic, keys=self.keys)[0]
            self.counter += 1
            for r, i in zip(*np.nonzero(active), strict=True):
                a = info.to_env(act[r, i])
                o, _, term, trunc, inf = self.envs[r][i].step(a)
                if record_actions:
                    actions[r][i].append(action_signal(a))
                sums[0, r, i] += inf[INFO_RAW]
                sums[1, r, i] += inf[INFO_ENV]
                sums[2, r, i] += 1
                obs[r, i] = info.encode([o])[0]
                if term or trunc:
                    active[r, i] = False
                    records[r][i] = EpisodeRecord(
                        env_return=float(sums[1, r, i]),
                        proxy_return=float(sums[0, r, i]),
                        length=int(sums[2, r, i]),
                        terminated=bool(term),
                        truncated=bool(trunc),
                        term_returns=dict(inf[INFO_EPISODE_TERMS]),
                        last_info=plain_info(inf),
                    )
                elif sums[2, r, i] >= MAX_EVAL_STEPS:
                    raise EnvInterfaceError(
                        f"evaluation on {self.spec.label}: episode {i} ran {MAX_EVAL_STEPS} "
                        "steps without ending. Give the env a time limit "
                        "(EnvSpec(max_episode_steps=...))."
                    )
        points: list[EvalPoint | None] = []
        for r in range(k):
            recs = records[r]
            if not alive[r] or any(x is None for x in recs):
                points.append(None)
                continue
            points.append(EvalPoint.from_episodes(step, [x for x in recs if x is not None], metric))
        return points, actions

    def close(self) -> None:
        """Close the envs."""
        for envs in self.envs:
            for env in envs:
                env.close()
