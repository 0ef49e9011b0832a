"""The ``"sb3"`` trainer: Stable-Baselines3 PPO, DQN, SAC or A2C (extra ``sb3``, imported lazily).

One run: ``algo(policy, env, gamma=task.gamma, seed=task.seed, **rest)`` learns for ``budget`` env
steps on

``rl.wrap(DummyVecEnv([env.make] * n_envs), reward, normalize=<the variant's normalizer>,
clip=<its clip>, learner_gamma=gamma)``

with ``torch.set_num_threads(1)`` (parallelism comes from the study's workers). The algorithms are
those of SB3 (Raffin et al., 2021): PPO (Schulman et al., 2017), DQN (Mnih et al., 2015), SAC
(Haarnoja et al., 2018), A2C (Mnih et al., 2016); their update rules are SB3's.

Hyperparameters (the study's ``[trainer]`` table)::

    algo = "PPO"            # "PPO", "DQN", "SAC" or "A2C"
    policy = "MlpPolicy"
    n_envs = 1              # sub-envs of the DummyVecEnv
    device = "cpu"
    ...                     # every other key goes to the algorithm's constructor

``gamma`` is the study's learner discount (a different ``gamma`` here is refused); ``env`` and
``seed`` are set by the trainer.

Evaluation: a callback evaluates at every schedule point below the budget as soon as
``num_timesteps`` reaches it, and after ``learn`` returns at ``step = budget`` with the final
model (SB3 may run past the budget to finish a rollout; points keep their schedule values);
``final["train"]`` is that last evaluation and each env variant gets one with the same model.
All use :func:`~rewardlab.study.trainers.evaluate.evaluate_policy` with
``model.predict(obs, deterministic=schedule.deterministic)``. The actions of the final
episodes on the training env go to ``extra["oscillation_signal"]`` (one list per episode).

``train_episodes``: every training episode, ``{"step", "proxy_return", "env_return", "length",
"term_returns"}`` — sums of ``info["reward_raw"]`` and ``info["reward_env"]`` and the wrapper's
``info["episode_reward_terms"]``, so every reward term reaches the store.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from rewardlab.errors import require_extra
from rewardlab.study.trainers.base import failed_result
from rewardlab.study.trainers.sb3_checks import ALGORITHMS, check_sb3_hyperparams
from rewardlab.study.types import TRAIN_ENV, EvalPoint, RunResult
from rewardlab.wrappers.info_keys import INFO_ENV, INFO_EPISODE_TERMS, INFO_RAW

__all__ = ["ALGORITHMS", "SB3Trainer"]


class SB3Trainer:
    """Stable-Baselines3 trainer (``"sb3"``); see the module docstring."""

    name = "sb3"
    batched = False

    def preflight(self, tasks: list[Any]) -> None:
        """Check the hyperparameters and envs of ``tasks`` before any work (raises ConfigError).

        See :mod:`rewardlab.study.trainers.sb3_checks`; each distinct ``[trainer]`` table and
        training env is checked once.
        """

        seen: set[str] = set()
        for task in tasks:
            key = repr((sorted(task.hyperparams.items()), task.env.to_dict(), task.gamma))
            if key in seen:
                continue
            seen.add(key)
            env = task.env.make()
            try:
                check_sb3_hyperparams(dict(task.hyperparams), task.gamma, env.action_space)
            finally:
                env.close()

    def train(self, task: Any) -> RunResult:
        """Train and evaluate one run; a failure comes back as a failed ``RunResult``."""
        start = time.perf_counter()
        try:
            return self._train(task, start)
        except Exception:
            return failed_result(task, start)

    def _train(self, task: Any, start: float) -> RunResult:
        sb3 = require_extra("stable_baselines3", "sb3", "trainer 'sb3'")
        torch = require_extra("torch", "sb3", "trainer 'sb3'")
        from stable_baselines3.common.callbacks import BaseCallback
        from stable_baselines3.common.vec_env import DummyVecEnv

        import rewardlab as rl
        from rewardlab.checks import check_bounds
        from rewardlab.study.trainers.evaluate import (
            OSCILLATION_SIGNAL_KEY,
            ActionRecorder,
            evaluate_policy,
        )

        torch.set_num_threads(1)  # type: ignore[attr-defined]
        # the same checks as preflight (one definition): a run started without it fails alike
        check_sb3_hyperparams(task.hyperparams, task.gamma)
        hp = dict(task.hyperparams)
        algo = str(hp.pop("algo", "PPO")).upper()
        hp.pop("gamma", None)  # equal to the study's (checked)
        policy_name = hp.pop("policy", "MlpPolicy")
        n_envs = hp.pop("n_envs", 1)
        hp.setdefault("device", "cpu")
        hp.setdefault("verbose", 0)
        variant = task.variant
        reward = variant.build_reward()
        clip = None if variant.clip is None else check_bounds(tuple(variant.clip), "clip")
        venv = DummyVecEnv([task.env.make for _ in range(n_envs)])
        env = rl.wrap(
            venv,
            reward,
            normalize=variant.build_normalizer(),
            clip=clip,
            learner_gamma=task.gamma,
            lint=False,
        )
        model = getattr(sb3, algo)(policy_name, env, gamma=task.gamma, seed=task.seed, **hp)
        schedule, budget = task.schedule, int(task.budget)
        det = bool(schedule.deterministic)

        def policy(obs: Any) -> Any:
            action = np.asarray(model.predict(obs, deterministic=det)[0])
            return action.item() if action.ndim == 0 else action  # Discrete: a plain int

        eval_env = task.env.make()

        def evaluate(spec: Any, step: int, on: Any) -> EvalPoint:
            return evaluate_policy(
                spec,
                reward,
                policy,
                schedule.episodes,
                task.seed,
                task.true_metric,
                step,
                task.gamma,
                env=on,
            )

        points = [p for p in schedule.points(budget) if p < budget]
        curve: list[EvalPoint] = []
        episodes: list[dict[str, Any]] = []

        class _StudyCallback(BaseCallback):
            def _on_training_start(self) -> None:
                self.acc = [[0.0, 0.0, 0] for _ in range(n_envs)]

            def _on_step(self) -> bool:
                infos, dones = self.locals["infos"], self.locals["dones"]
                for i, info in enumerate(infos):
                    a = self.acc[i]
                    a[0] += info[INFO_RAW]
                    a[1] += info[INFO_ENV]
                    a[2] += 1
                    if dones[i]:
                        episodes.append(
                            {
                                "step": int(self.num_timesteps),
                                "proxy_return": float(a[0]),
                                "env_return": float(a[1]),
                                "length": int(a[2]),
                                "term_returns": dict(info[INFO_EPISODE_TERMS]),
                            }
                        )
                        self.acc[i] = [0.0, 0.0, 0]
                while len(curve) < len(points) and self.num_timesteps >= points[len(curve)]:
                    curve.append(evaluate(task.env, points[len(curve)], eval_env))
                return True

        try:
            model.learn(total_timesteps=budget, callback=_StudyCallback())
            for p in points[len(curve) :]:  # not reached (cannot happen unless learn stops early)
                curve.append(evaluate(task.env, p, eval_env))
            recorder = ActionRecorder(eval_env)  # the final episodes' actions (oscillation)
            final = {TRAIN_ENV: evaluate(task.env, budget, recorder)}
        finally:
            eval_env.close()
        curve.append(final[TRAIN_ENV])
        for env_name, spec in task.env_variants.items():
            final[env_name] = evaluate(spec, budget, None)
        timesteps = int(model.num_timesteps)
        env.close()
        return RunResult(
            variant=variant.name,
            seed=int(task.seed),
            status="finished",
            curve=curve,
            final=final,
            train_episodes=episodes,
            wall_time=time.perf_counter() - start,
            extra={
                "trainer": self.name,
                "algo": algo,
                "hyperparams": dict(task.hyperparams),
                "num_timesteps": timesteps,
                "sb3": getattr(sb3, "__version__", None),
                "torch": getattr(torch, "__version__", None),
                OSCILLATION_SIGNAL_KEY: recorder.episodes,
            },
        )
