"""The ``"ppo"`` trainer: many seeds (and variants) of PPO trained as one batched computation.

A batch of runs (the seeds of every variant that shares the env, the budget and the
hyperparameters) trains in one process: ``K`` runs × ``n_envs`` envs
(:class:`~rewardlab.study.trainers.ppo_envs.RunEnvs`, one reward pipeline per run), ``K``
actor-critics stacked into one batched computation
(:class:`~rewardlab.study.trainers.ppo_networks.ActorCritic`), and PPO's updates with everything
per run kept per run (:class:`~rewardlab.study.trainers.ppo_engine.PPOBatch`: the clipped
objective, GAE, the implementation details of Huang et al., 2022). Discrete and Box action spaces;
Box and Discrete observations (one-hot). The batch changes nothing but speed: a run's numbers are
a function of its own task (its seed's streams for the initialization, the actions, the minibatch
order and the envs), whatever else shares the batch.

Hyperparameters: the study's ``[trainer]`` table,
:class:`~rewardlab.study.trainers.ppo_config.PPOConfig` (SB3 ``PPO``'s names and defaults)::

    n_envs = 1            n_steps = 2048        batch_size = 64       n_epochs = 10
    learning_rate = 3e-4  learning_rate_schedule = "constant"        # or "linear"
    gae_lambda = 0.95     clip_range = 0.2      clip_range_schedule = "constant"
    clip_range_vf = ...   normalize_advantage = true                 ent_coef = 0.0
    vf_coef = 0.5         max_grad_norm = 0.5   target_kl = ...       net_arch = [64, 64]
    activation = "tanh"   ortho_init = true     log_std_init = 0.0    device = "cpu"  threads = 1

``gamma`` is the study's. Unknown keys, wrong types, out-of-range values and unsupported spaces
are refused by :meth:`PPOTrainer.preflight` before any training (and, if it was not called, by
``train_batch``, as failed runs).

Each run trains until its env steps reach the budget (``⌈budget / (n_envs·n_steps)⌉`` rollouts;
the last rollout may cross it, as in SB3). Evaluation, as the ``"sb3"`` trainer: a point of the
schedule below the budget is evaluated with the policy that collected the rollout during which
the run's steps reached it; ``final["train"]`` (also the curve's last point) at ``step = budget``
after the last update, then every env variant with the same policy. All evaluations run
:class:`~rewardlab.study.trainers.ppo_eval.BatchEvaluator` (``evaluate_policy``'s episodes and
sums, batched; a separate env set per run).

``RunResult``: ``train_episodes`` holds every training episode with its per-term returns;
``extra`` holds ``"trainer"``, ``"hyperparams"`` (as given), ``"config"`` (resolved),
``"num_timesteps"``, ``"device"``, ``"torch"`` and ``"oscillation_signal"`` (the env actions of
each final evaluation episode on the training env, the key custom trainers fill for the
oscillation red flag); ``wall_time`` is the batch's wall time divided by its runs. A run whose
policy, value, loss or gradient turns NaN fails alone, its error naming the variant, the seed and
the env step.

Example:
    >>> from rewardlab.study import EnvSpec, EvalSchedule, RunTask, TrueMetric, VariantSpec
    >>> v = VariantSpec("env", {"terms": {"task": {"type": "env_reward"}}})
    >>> tasks = [RunTask(v, s, EnvSpec(id="CartPole-v1"), {}, 256, EvalSchedule(128, 1),
    ...                  TrueMetric("env_reward"), 0.99, "ppo",
    ...                  {"n_steps": 64, "batch_size": 32, "n_epochs": 2, "n_envs": 2})
    ...          for s in (0, 1)]
    >>> results = PPOTrainer().train_batch(tasks)
    >>> [(r.status, len(r.curve), r.extra["num_timesteps"]) for r in results]
    [('finished', 2, 256), ('finished', 2, 256)]
"""

from __future__ import annotations

import json
import time
import traceback
from dataclasses import asdict
from typing import Any

import numpy as np

from rewardlab.errors import ConfigError, require_extra
from rewardlab.study.trainers.base import failed_result
from rewardlab.study.trainers.evaluate import OSCILLATION_SIGNAL_KEY
from rewardlab.study.trainers.ppo_config import PPOConfig
from rewardlab.study.trainers.ppo_envs import SpaceInfo, space_info
from rewardlab.study.trainers.rng import stream_key
from rewardlab.study.types import TRAIN_ENV, EvalPoint, RunResult

__all__ = ["PPOTrainer", "batch_key", "build_batch", "resolve_device", "seed_keys"]


def batch_key(task: Any) -> str:
    """What runs must share to train in one batch: env, env variants, budget, schedule, true
    metric, discount and hyperparameters (as JSON)."""
    return json.dumps(
        [
            task.env.to_dict(),
            {k: v.to_dict() for k, v in sorted(task.env_variants.items())},
            int(task.budget),
            repr(task.schedule),
            repr(task.true_metric),
            float(task.gamma),
            task.hyperparams,
        ],
        sort_keys=True,
        default=repr,
    )


def resolve_device(device: str) -> str:
    """``"cpu"``, ``"cuda"`` (refused when torch sees no GPU) or ``"auto"``."""
    torch: Any = require_extra("torch", "torch", "trainer 'ppo'")
    if device == "auto":
        return "cuda" if torch.cuda.is_available() else "cpu"
    if device == "cuda" and not torch.cuda.is_available():
        raise ConfigError(
            "trainer 'ppo': device = 'cuda' but torch sees no GPU (torch.cuda.is_available() is "
            "False; trainer.device). Install a CUDA build of torch or use device = 'cpu'/'auto'."
        )
    return device


def seed_keys(label: str, seeds: list[int]) -> np.ndarray:
    """One random-stream key per run: ``stream_key(label, seed)`` (:mod:`.rng`), as uint64."""
    return np.array([stream_key(label, s) for s in seeds], dtype=np.uint64)


def build_batch(
    cfg: PPOConfig,
    info: SpaceInfo,
    seeds: list[int],
    gamma: float,
    budget: int,
    labels: list[str],
    device: str,
) -> Any:
    """The :class:`~.ppo_engine.PPOBatch` of runs ``seeds``: K freshly initialized networks (each
    from its run's ``"rewardlab.ppo.init"`` stream) and each run's sampling and shuffling streams.
    """
    from rewardlab.study.trainers.ppo_engine import PPOBatch
    from rewardlab.study.trainers.ppo_networks import ActorCritic

    net = ActorCritic.create(
        obs_dim=info.obs_dim,
        n_actions=info.n_actions,
        continuous=info.continuous,
        net_arch=cfg.net_arch,
        activation=cfg.activation,
        ortho_init=cfg.ortho_init,
        log_std_init=cfg.log_std_init,
        seeds=[stream_key("rewardlab.ppo.init", s) for s in seeds],
        device=device,
    )
    return PPOBatch(
        cfg,
        net,
        seed_keys("rewardlab.ppo.sample", seeds),
        seed_keys("rewardlab.ppo.shuffle", seeds),
        gamma,
        budget,
        labels,
    )


class PPOTrainer:
    """The batched PPO trainer (``"ppo"``); see the module docstring."""

    name = "ppo"
    batched = True
    #: the runner may put the variants that share an env into one work unit.
    batch_across_variants = True
    #: ``train_batch`` takes ``progress`` (run-steps done, reported after every rollout).
    reports_progress = True

    def preflight(self, tasks: list[Any]) -> None:
        """Refuse spec errors before training: hyperparameters (unknown keys with a close
        match, types, ranges, NaN, ``n_envs × n_steps`` vs ``batch_size``, ``trainer.gamma``),
        the device, and env spaces the trainer does not support (raises ``ConfigError``)."""
        seen: set[str] = set()
        for task in tasks:
            key = batch_key(task)
            if key in seen:
                continue
            seen.add(key)
            cfg = PPOConfig.from_hyperparams(task.hyperparams, task.gamma)
            resolve_device(cfg.device)
            self._spaces(task)

    @staticmethod
    def _spaces(task: Any) -> SpaceInfo:
        env = task.env.make()
        try:
            info = space_info(env, f"env {task.env.label}")
        finally:
            env.close()
        for name, spec in task.env_variants.items():
            other = spec.make()
            try:
                o = space_info(other, f"env variant {name!r} ({spec.label})")
            finally:
                other.close()
            if (o.obs_dim, o.n_actions, o.continuous) != (
                info.obs_dim,
                info.n_actions,
                info.continuous,
            ):
                raise ConfigError(
                    f"trainer 'ppo': env variant {name!r} ({spec.label}) has observation size "
                    f"{o.obs_dim} and {o.n_actions} actions, the training env {info.obs_dim} and "
                    f"{info.n_actions}; a policy evaluates only on envs with the same spaces."
                )
        return info

    def train(self, task: Any) -> RunResult:
        """One run (a batch of one)."""
        return self.train_batch([task])[0]

    def train_batch(self, tasks: list[Any], progress: Any = None) -> list[RunResult]:
        """Train ``tasks`` (grouped by :func:`batch_key`), results in the order given.

        ``progress(n)``, if given, is called after every rollout with the run-steps it added
        (live runs × steps, up to each run's budget): the study's progress bar moves with it.
        """
        groups: dict[str, list[int]] = {}
        for i, t in enumerate(tasks):
            groups.setdefault(batch_key(t), []).append(i)
        out: list[RunResult | None] = [None] * len(tasks)
        for idx in groups.values():
            group = [tasks[i] for i in idx]
            start = time.perf_counter()
            try:
                results = self._train_group(group, start, progress)
            except Exception:
                err = traceback.format_exc()
                results = [failed_result(t, start, err) for t in group]
            for i, r in zip(idx, results, strict=True):
                out[i] = r
        return [r for r in out if r is not None]

    def _train_group(self, tasks: list[Any], start: float, progress: Any) -> list[RunResult]:
        torch: Any = require_extra("torch", "torch", "trainer 'ppo'")
        from rewardlab.checks import check_bounds
        from rewardlab.pipeline import RewardPipeline
        from rewardlab.study.trainers.ppo_envs import RunEnvs
        from rewardlab.study.trainers.ppo_eval import BatchEvaluator

        first = tasks[0]
        cfg = PPOConfig.from_hyperparams(first.hyperparams, first.gamma)
        device = resolve_device(cfg.device)
        torch.set_num_threads(cfg.threads)
        info = self._spaces(first)
        seeds = [int(t.seed) for t in tasks]
        labels = [f"run (variant {t.variant.name!r}, seed {t.seed})" for t in tasks]
        rewards = [t.variant.build_reward() for t in tasks]
        pipelines: list[RewardPipeline] = []
        groups: list[list[int]] = []
        shared: dict[str, int] = {}
        for k, t in enumerate(tasks):
            v = t.variant
            if v.normalize is None and v.name in shared:  # stateless across envs: share it
                groups[shared[v.name]].append(k)
                continue
            clip = None if v.clip is None else check_bounds(tuple(v.clip), "clip")
            pipelines.append(RewardPipeline(rewards[k], normalize=v.build_normalizer(), clip=clip))
            groups.append([k])
            if v.normalize is None:
                shared[v.name] = len(groups) - 1
        batch = build_batch(cfg, info, seeds, first.gamma, int(first.budget), labels, device)
        budget, schedule, metric = int(first.budget), first.schedule, first.true_metric
        det = bool(schedule.deterministic)
        eval_keys = seed_keys("rewardlab.ppo.eval", seeds)
        envs = RunEnvs(first.env, pipelines, groups, seeds, cfg.n_envs, info)
        train_eval = BatchEvaluator(
            first.env, rewards, seeds, schedule.episodes, first.gamma, info, eval_keys
        )
        points = [p for p in schedule.points(budget) if p < budget]
        curves: list[list[EvalPoint]] = [[] for _ in tasks]
        try:
            done_points = 0
            for _ in range(cfg.updates(budget)):
                before = batch.steps * cfg.n_envs
                rollout = batch.collect(envs)
                steps = batch.steps * cfg.n_envs
                if progress is not None:
                    progress(int(batch.alive.sum()) * (min(steps, budget) - before))
                while done_points < len(points) and steps >= points[done_points]:
                    self._record(curves, train_eval.run(batch, points[done_points], metric, det)[0])
                    done_points += 1
                batch.update(rollout)
            for p in points[done_points:]:
                self._record(curves, train_eval.run(batch, p, metric, det)[0])
            finals, signals = train_eval.run(batch, budget, metric, det, record_actions=True)
            self._record(curves, finals)
        finally:
            envs.close()
            train_eval.close()
        variant_points: dict[str, list[EvalPoint | None]] = {}
        for name, spec in first.env_variants.items():
            ev = BatchEvaluator(
                spec, rewards, seeds, schedule.episodes, first.gamma, info, eval_keys
            )
            try:
                variant_points[name] = ev.run(batch, budget, metric, det)[0]
            finally:
                ev.close()
        wall = (time.perf_counter() - start) / len(tasks)
        results = []
        device_name = torch.cuda.get_device_name(0) if device == "cuda" else "cpu"
        for k, task in enumerate(tasks):
            error = batch.errors[k]
            final_k = finals[k]
            if error is not None or final_k is None:
                r = failed_result(task, start, error or f"{labels[k]}: no final evaluation")
                r.wall_time = wall
                r.train_episodes = envs.episodes[k]
                results.append(r)
                continue
            final: dict[str, EvalPoint] = {TRAIN_ENV: final_k}
            for name, pts in variant_points.items():
                pk = pts[k]
                assert pk is not None
                final[name] = pk
            results.append(
                RunResult(
                    variant=task.variant.name,
                    seed=int(task.seed),
                    status="finished",
                    curve=curves[k],
                    final=final,
                    train_episodes=envs.episodes[k],
                    wall_time=wall,
                    extra={
                        "trainer": self.name,
                        "hyperparams": dict(task.hyperparams),
                        "config": {**asdict(cfg), "net_arch": list(cfg.net_arch)},
                        "num_timesteps": int(envs.steps[k]),
                        "device": device_name,
                        "torch": getattr(torch, "__version__", None),
                        OSCILLATION_SIGNAL_KEY: signals[k],
                    },
                )
            )
        return results

    @staticmethod
    def _record(curves: list[list[EvalPoint]], points: list[EvalPoint | None]) -> None:
        for k, p in enumerate(points):
            if p is not None:
                curves[k].append(p)
