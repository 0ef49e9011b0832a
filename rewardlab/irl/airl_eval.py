"""An honest evaluation of an AIRL reward: does it transfer to a policy trained from scratch?

Four true returns (the env's own reward, undiscounted, mean over episodes; each with its count):

* ``expert_return``: the demos' recorded rewards per episode (or ``expert_return=`` given);
* ``random_return``: uniform random actions (``action_space.sample()``, seeded);
* ``policy_return``: AIRL's own PPO policy, deterministic (the Gaussian's mean / the argmax);
* ``retrained_return``: a **fresh** PPO policy (new seed, same PPO table, ``retrain_steps``)
  trained on the frozen ``g`` alone (the rollouts' rewards scaled by ``rl.ReturnScaling``: a
  positive factor, the optimal policy is unchanged), then deterministic.

Each is normalized as ``(learner − random) / (expert − random)``: 1 is the expert, 0 random.
With ``true_reward(s, a, s')`` given, the sampled EPIC distance (Gleave et al. 2021;
:func:`rewardlab.epic.epic_distance`) between ``g`` and it: canonicalization distributions
``D_S`` = the observations seen (demos and evaluation rollouts), ``D_A`` uniform over the action
space, coverage = the transitions of the demos and of the evaluation rollouts.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from rewardlab.errors import InvalidParameterError, require_extra

__all__ = ["AIRLEvaluation", "evaluate_airl", "normalized_return", "policy_returns"]


def normalized_return(learner: float, expert: float, random: float) -> float:
    """``(learner − random) / (expert − random)``; NaN if the expert is not above random.

    Example:
        >>> normalized_return(-300.0, -150.0, -1250.0)
        0.8636363636363636
    """
    if not expert > random:
        return float("nan")
    return float((learner - random) / (expert - random))


@dataclass
class AIRLEvaluation:
    """The returns (means), their episode counts, the normalized scores and EPIC.

    ``epic`` is None without a true reward; ``epic_interval`` its 95 % bootstrap interval.
    """

    expert_return: float
    expert_episodes: int
    random_return: float
    random_episodes: int
    policy_return: float
    policy_episodes: int
    retrained_return: float | None
    retrained_episodes: int
    retrain_steps: int
    retrain_seconds: float
    epic: float | None = None
    epic_interval: tuple[float, float] | None = None

    @property
    def policy_normalized(self) -> float:
        """AIRL's own policy, normalized."""
        return normalized_return(self.policy_return, self.expert_return, self.random_return)

    @property
    def retrained_normalized(self) -> float | None:
        """The retrained-from-scratch policy, normalized (None if not retrained)."""
        if self.retrained_return is None:
            return None
        return normalized_return(self.retrained_return, self.expert_return, self.random_return)

    def to_dict(self) -> dict[str, Any]:
        """The ``evaluation`` object of ``irl.json``."""
        return {
            "expert_return": self.expert_return,
            "expert_episodes": self.expert_episodes,
            "random_return": self.random_return,
            "random_episodes": self.random_episodes,
            "policy_return": self.policy_return,
            "policy_episodes": self.policy_episodes,
            "retrained_return": self.retrained_return,
            "retrained_episodes": self.retrained_episodes,
            "retrain_steps": self.retrain_steps,
            "retrain_seconds": self.retrain_seconds,
            "policy_normalized": self.policy_normalized,
            "retrained_normalized": self.retrained_normalized,
            "normalized": "(learner - random) / (expert - random)",
            "epic": self.epic,
            "epic_interval": None if self.epic_interval is None else list(self.epic_interval),
        }

    def summary(self) -> str:
        """Readable lines."""
        lines = [
            f"  expert return     {self.expert_return:10.2f}  ({self.expert_episodes} episodes)",
            f"  random return     {self.random_return:10.2f}  ({self.random_episodes} episodes)",
            f"  AIRL policy       {self.policy_return:10.2f}  normalized "
            f"{self.policy_normalized:.3f}  ({self.policy_episodes} episodes)",
        ]
        if self.retrained_return is not None:
            lines.append(
                f"  retrained on g    {self.retrained_return:10.2f}  normalized "
                f"{self.retrained_normalized:.3f}  ({self.retrained_episodes} episodes, "
                f"{self.retrain_steps} PPO steps)"
            )
        if self.epic is not None and self.epic_interval is not None:
            lo, hi = self.epic_interval
            lines.append(f"  EPIC(g, true)     {self.epic:.3f} [{lo:.3f}, {hi:.3f}]")
        return "\n".join(lines)


def policy_returns(
    maker: Any,
    act: Any,
    episodes: int,
    seed: int,
    transitions: list[Any] | None = None,
) -> np.ndarray:
    """True returns of ``episodes`` episodes of ``act(obs (B, d)) -> actions (B, ...)``, run
    side by side (reset seeds ``seed + i``); appends ``(s, a, s')`` batches to ``transitions``."""
    envs = [maker.make() for _ in range(episodes)]
    try:
        obs = [e.reset(seed=int(seed) + i)[0] for i, e in enumerate(envs)]
        ret = np.zeros(episodes)
        live = list(range(episodes))
        while live:
            o = np.stack([np.asarray(obs[i], np.float64).reshape(-1) for i in live])
            a = act(o)
            nxt = []
            for j, i in enumerate(live):
                o2, r, te, tr, _ = envs[i].step(a[j])
                ret[i] += float(r)
                obs[i] = o2
                nxt.append((te or tr, np.asarray(o2, np.float64).reshape(-1)))
            if transitions is not None:
                transitions.append(
                    (
                        o,
                        np.asarray(a, np.float64).reshape(len(live), -1),
                        np.stack([x for _, x in nxt]),
                    )
                )
            live = [i for i, (d, _) in zip(live, nxt, strict=True) if not d]
    finally:
        for e in envs:
            e.close()
    return ret


def _ppo_actor(batch: Any, info: Any) -> Any:
    def act(o: np.ndarray) -> list[Any]:
        a = batch.act(o[None].astype(np.float32), 0, deterministic=True)[0][0]
        return [info.to_env(x) for x in a]

    return act


def _random_actor(space: Any, seed: int) -> Any:
    space.seed(int(seed))

    def act(o: np.ndarray) -> list[Any]:
        return [space.sample() for _ in range(o.shape[0])]

    return act


def retrain_on_reward(
    maker: Any, reward: Any, ppo: dict[str, Any], gamma: float, steps: int, seed: int
) -> tuple[Any, Any]:
    """A fresh PPO run (``"ppo"`` trainer engine) trained ``steps`` env steps on ``reward`` (an
    ``rl.Reward``) with ``rl.ReturnScaling(gamma)``; returns the learner (``PPOBatch``) and the
    env's ``SpaceInfo``."""
    from rewardlab.irl.adversarial import ppo_run
    from rewardlab.normalize import ReturnScaling
    from rewardlab.pipeline import RewardPipeline
    from rewardlab.study.trainers.ppo_config import PPOConfig
    from rewardlab.study.trainers.ppo_envs import RunEnvs, space_info

    hp = {k: v for k, v in ppo.items()}
    cfg = PPOConfig.from_hyperparams({**hp, "net_arch": list(hp.get("net_arch", (64, 64)))}, gamma)
    probe = maker.make()
    try:
        info = space_info(probe, "env")
    finally:
        probe.close()
    batch = ppo_run(cfg, info, seed, gamma, steps, f"retrain seed {seed}")
    pipe = RewardPipeline(reward, normalize=ReturnScaling(gamma=gamma))
    envs = RunEnvs(maker, [pipe], [[0]], [int(seed)], cfg.n_envs, info)
    try:
        for _ in range(cfg.updates(steps)):
            batch.update(batch.collect(envs))
            if not batch.alive[0]:
                raise RuntimeError(f"retrain on the learned reward failed: {batch.errors[0]}")
    finally:
        envs.close()
    return batch, info


def evaluate_airl(
    result: Any,
    *,
    episodes: int = 10,
    retrain_steps: int | None = None,
    retrain_seed: int | None = None,
    expert_return: float | None = None,
    true_reward: Any = None,
    epic_samples: int = 1024,
    seed: int = 10_000,
) -> AIRLEvaluation:
    """Evaluate :func:`rewardlab.irl.airl`'s result (module docstring).

    Args:
        result: the :class:`~rewardlab.irl.AIRLResult`.
        episodes: evaluation episodes per policy (random, AIRL's, retrained).
        retrain_steps: PPO env steps of the retrained policy (default AIRL's ``total_steps``;
            0 skips it).
        retrain_seed: its seed (default AIRL's seed + 1: fresh networks and streams).
        expert_return: the expert's mean return, if the demos hold no rewards.
        true_reward: vectorized ``R(s, a, s') -> (n,)`` of observations, for sampled EPIC.
        epic_samples: coverage and mean samples of the EPIC estimate.
        seed: first reset seed of the evaluation episodes (distinct from training's).
    """
    require_extra("torch", "torch", "rewardlab.irl.evaluate_airl")
    if episodes < 1:
        raise InvalidParameterError(f"evaluate_airl: episodes must be >= 1, got {episodes}.")
    cfg, maker, demos = result.config, result.env, result.demos
    if expert_return is None:
        exp = demos.episode_returns()
        e_mean, e_n = float(exp.mean()), int(exp.size)
    else:
        e_mean, e_n = float(expert_return), 0
    probe = maker.make()
    try:
        space = probe.action_space
        from rewardlab.study.trainers.ppo_envs import space_info

        info = space_info(probe, "env")
    finally:
        probe.close()
    seen: list[Any] = []
    rand = policy_returns(maker, _random_actor(space, seed), episodes, seed, seen)
    pol = policy_returns(maker, _ppo_actor(result.policy, info), episodes, seed, seen)
    steps = cfg.total_steps if retrain_steps is None else int(retrain_steps)
    re_mean: float | None = None
    t0 = time.perf_counter()
    if steps > 0:
        rs = cfg.seed + 1 if retrain_seed is None else int(retrain_seed)
        batch, r_info = retrain_on_reward(
            maker, result.reward.reward(), result.ppo, cfg.gamma, steps, rs
        )
        re_mean = float(
            policy_returns(maker, _ppo_actor(batch, r_info), episodes, seed, seen).mean()
        )
    re_seconds = time.perf_counter() - t0
    epic = interval = None
    if true_reward is not None:
        from rewardlab.epic import epic_distance

        s = np.concatenate([demos.obs] + [x[0] for x in seen])
        a = np.concatenate(
            [demos.actions.reshape(len(demos), -1).astype(np.float64)] + [x[1] for x in seen]
        )
        s2 = np.concatenate([demos.next_obs] + [x[2] for x in seen])
        pool = np.concatenate([s, s2])
        low = np.asarray(getattr(space, "low", 0.0), np.float64).reshape(-1)
        high = np.asarray(getattr(space, "high", 0.0), np.float64).reshape(-1)

        def state_sampler(n: int, rng: np.random.Generator) -> np.ndarray:
            return pool[rng.integers(0, pool.shape[0], n)]

        def action_sampler(n: int, rng: np.random.Generator) -> np.ndarray:
            if info.continuous:
                return rng.uniform(low, high, size=(n, low.size))
            return rng.integers(0, info.n_actions, size=(n, 1)).astype(np.float64)

        rng = np.random.default_rng(seed)
        idx = rng.choice(s.shape[0], size=min(epic_samples, s.shape[0]), replace=False)
        g = result.reward.g
        est = epic_distance(
            lambda x, u, y: g(x),
            lambda x, u, y: np.asarray(true_reward(x, u, y), np.float64),
            cfg.gamma,
            state_sampler=state_sampler,
            action_sampler=action_sampler,
            transitions=(s[idx], a[idx], s2[idx]),
            n_mean_samples=epic_samples,
            n_bootstrap=200,
            seed=seed,
        )
        epic, interval = float(est.distance), (float(est.ci[0]), float(est.ci[1]))
    return AIRLEvaluation(
        expert_return=e_mean,
        expert_episodes=e_n,
        random_return=float(rand.mean()),
        random_episodes=int(rand.size),
        policy_return=float(pol.mean()),
        policy_episodes=int(pol.size),
        retrained_return=re_mean,
        retrained_episodes=episodes if re_mean is not None else 0,
        retrain_steps=steps,
        retrain_seconds=re_seconds,
        epic=epic,
        epic_interval=interval,
    )
