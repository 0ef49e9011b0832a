"""Adversarial inverse RL (AIRL; Fu, Luo & Levine, ICLR 2018) on continuous-observation tasks.

A discriminator tells expert transitions from the learner's, with the structure of eq. 4–5::

    f_θ,φ(s, a, s') = g_θ(s) + γ·h_φ(s')·[not terminated] − h_φ(s)
    D(s, a, s')     = exp f / (exp f + π(a|s)) = σ(f − log π(a|s))

``g`` is a state-only reward and ``h`` a potential (:mod:`rewardlab.irl.airl_nets`), so ``f`` is
``g`` plus potential-based shaping: ``h(s') = 0`` after a terminal step, ``h`` of the real final
observation after a truncated one (the learner bootstraps there). Each iteration:

1. **collect** one PPO rollout (``n_envs × n_steps`` steps) with the current policy, recording
   ``(s, a, s', terminated, truncated)`` and ``log π(a|s)``;
2. **discriminator**: ``disc_epochs`` passes over that rollout in minibatches of
   ``disc_batch_size`` learner transitions, each with as many expert transitions drawn uniformly
   from the demos, Adam on the logistic loss (label 1 expert, 0 learner)::

       L = −mean_E log σ(f − log π) − mean_π log(1 − σ(f − log π))

   with ``log π`` the current policy's log-density of the transition's action;
3. **policy**: PPO (:class:`~rewardlab.study.trainers.ppo_engine.PPOBatch`, the batched
   ``"ppo"`` trainer's engine, one run) on the reward ``log D − log(1 − D) = f − log π`` of the
   updated discriminator (an entropy-regularized RL objective whose optimum, at the
   discriminator's optimum, is the expert). With ``reward_scale=True`` the rewards are divided by
   the running standard deviation of all rewards so far (no mean is subtracted: that would change
   the optimal policy of an episodic task); truncated steps bootstrap from ``V`` of the real final
   observation, as the trainer does.

Hyperparameters (:class:`AIRLConfig`): ``total_steps`` learner env steps; the PPO table
(:class:`~rewardlab.study.trainers.ppo_config.PPOConfig`, SB3's names; default rl-zoo3's
Pendulum settings without gSDE: ``n_envs 4, n_steps 1024, batch_size 64, n_epochs 10,
learning_rate 1e-3, gae_lambda 0.95, clip_range 0.2``); ``gamma`` (the PPO's and the shaping's
discount); ``hidden = (32, 32)`` relu MLPs for ``g`` and ``h``; ``disc_learning_rate 3e-4``,
``disc_batch_size 256``, ``disc_epochs 1``.

Note:
    ``g`` is identified only up to the ambiguities the paper proves away under its assumptions
    (deterministic dynamics, a state-only reward, a ground-truth ``h`` reachable); with a finite
    budget it is whatever separated this expert from these learners. The evaluation
    (:func:`rewardlab.irl.evaluate_airl`) therefore retrains a fresh policy on the frozen ``g``
    and reports its true return: the transfer test the paper's claim is about.
"""

from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from rewardlab.checks import check_gamma
from rewardlab.errors import InvalidParameterError, require_extra
from rewardlab.irl.airl_nets import AIRLReward, airl_logit, shaped_f
from rewardlab.irl.demos_continuous import TransitionDemos

__all__ = ["AIRLConfig", "AIRLResult", "EnvMaker", "airl", "as_env_maker", "ppo_run"]

#: rl-zoo3's Pendulum-v1 PPO settings (no gSDE), the default policy step.
DEFAULT_PPO: dict[str, Any] = {
    "n_envs": 4,
    "n_steps": 1024,
    "batch_size": 64,
    "n_epochs": 10,
    "learning_rate": 1e-3,
    "gae_lambda": 0.95,
    "clip_range": 0.2,
    "ent_coef": 0.0,
}


@dataclass(frozen=True)
class AIRLConfig:
    """AIRL's hyperparameters (module docstring).

    Attributes:
        total_steps: learner env steps (all sub-envs together), rounded up to whole rollouts.
        gamma: discount of PPO and of the shaping ``γh(s') − h(s)``.
        ppo: the PPO table (``"ppo"`` trainer keys), merged over :data:`DEFAULT_PPO`.
        hidden: hidden sizes of ``g`` and ``h``.
        activation: ``"relu"`` or ``"tanh"``.
        disc_learning_rate: Adam step of the discriminator.
        disc_batch_size: learner (and as many expert) transitions per discriminator step.
        disc_epochs: passes over each rollout.
        reward_scale: divide the policy's reward by its running standard deviation.
        seed: seeds the networks, the policy's streams, the envs and the expert draws.
    """

    total_steps: int = 100_000
    gamma: float = 0.99
    ppo: dict[str, Any] = field(default_factory=dict)
    hidden: tuple[int, ...] = (32, 32)
    activation: str = "relu"
    disc_learning_rate: float = 1e-3
    disc_batch_size: int = 256
    disc_epochs: int = 4
    reward_scale: bool = True
    seed: int = 0

    def check(self) -> None:
        """Refuse bad values, naming the field."""
        check_gamma(self.gamma, "airl")
        for key in ("total_steps", "disc_batch_size", "disc_epochs"):
            v = getattr(self, key)
            if isinstance(v, bool) or not isinstance(v, int) or v < 1:
                raise InvalidParameterError(f"airl: {key} must be a positive int, got {v!r}.")
        lr = self.disc_learning_rate
        if not isinstance(lr, (int, float)) or not math.isfinite(lr) or lr <= 0:
            raise InvalidParameterError(f"airl: disc_learning_rate must be > 0, got {lr!r}.")
        if not self.hidden or any(not isinstance(h, int) or h < 1 for h in self.hidden):
            raise InvalidParameterError(
                f"airl: hidden must be positive layer sizes, e.g. (32, 32), got {self.hidden!r}."
            )
        if self.activation not in ("relu", "tanh"):
            raise InvalidParameterError(
                f"airl: activation must be 'relu' or 'tanh', got {self.activation!r}."
            )

    def ppo_config(self) -> Any:
        """The resolved :class:`~rewardlab.study.trainers.ppo_config.PPOConfig`."""
        from rewardlab.study.trainers.ppo_config import PPOConfig

        return PPOConfig.from_hyperparams({**DEFAULT_PPO, **self.ppo}, self.gamma)


class EnvMaker:
    """``make()`` for a Gymnasium id (``gymnasium.make(id, **kwargs)``) or a factory."""

    def __init__(self, env: Any, kwargs: dict[str, Any] | None = None) -> None:
        self.env, self.kwargs = env, dict(kwargs or {})
        self.label = env if isinstance(env, str) else getattr(env, "__name__", repr(env))

    def make(self) -> Any:
        """A new env."""
        import gymnasium as gym

        if isinstance(self.env, str):
            return gym.make(self.env, **self.kwargs)
        if hasattr(self.env, "make"):
            return self.env.make()
        return self.env(**self.kwargs)


def as_env_maker(env: Any) -> EnvMaker:
    """An env id, an ``rl.study.EnvSpec``, an :class:`EnvMaker` or a zero-argument factory."""
    if isinstance(env, EnvMaker):
        return env
    if isinstance(env, str) or hasattr(env, "make") or callable(env):
        return EnvMaker(env)
    raise InvalidParameterError(
        f"airl: env must be a Gymnasium id, an rl.study.EnvSpec or a factory returning an env "
        f"(several envs are built, one per sub-env), got {env!r}."
    )


@dataclass
class AIRLResult:
    """What :func:`airl` returns.

    Attributes:
        reward: the learned :class:`~rewardlab.irl.airl_nets.AIRLReward` (``g``, ``h``).
        policy: the trained PPO learner state (``PPOBatch``, one run) — :func:`evaluate_airl`
            rolls it out.
        config: the hyperparameters; ``ppo``: the resolved PPO table.
        history: per iteration ``{"step", "disc_loss", "expert_acc", "learner_acc",
            "mean_episode_return"}`` (the env's return of the learner's finished episodes).
        seconds: wall time of the training.
        env: how to build the env; demos: the demonstrations.
    """

    reward: AIRLReward
    policy: Any
    config: AIRLConfig
    ppo: dict[str, Any]
    history: list[dict[str, float]]
    seconds: float
    env: EnvMaker
    demos: TransitionDemos

    def term(self) -> Any:
        """``g`` as a reward term."""
        return self.reward.term()

    def shaping(self) -> Any:
        """``h`` as ``rl.PotentialShaping(h, gamma)``."""
        return self.reward.shaping()

    def save(self, path: Any) -> Any:
        """:meth:`AIRLReward.save` (``PATH.pt`` + ``PATH.json``)."""
        return self.reward.save(path)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready summary (hyperparameters, history, seconds)."""
        cfg = asdict(self.config)
        cfg["hidden"] = list(self.config.hidden)
        return {"config": cfg, "ppo": self.ppo, "history": self.history, "seconds": self.seconds}


def _mlp(torch: Any, sizes: list[int], activation: str) -> Any:
    nn = torch.nn
    layers: list[Any] = []
    for i in range(len(sizes) - 1):
        layers.append(nn.Linear(sizes[i], sizes[i + 1]))
        if i < len(sizes) - 2:
            layers.append(nn.ReLU() if activation == "relu" else nn.Tanh())
    return nn.Sequential(*layers)


def _to_numpy(seq: Any) -> list[tuple[np.ndarray, np.ndarray]]:
    lin = [m for m in seq if hasattr(m, "weight")]
    return [
        (m.weight.detach().double().numpy().T.copy(), m.bias.detach().double().numpy().copy())
        for m in lin
    ]


def ppo_run(cfg: Any, info: Any, seed: int, gamma: float, budget: int, label: str) -> Any:
    """A fresh one-run :class:`~rewardlab.study.trainers.ppo_engine.PPOBatch` (the ``"ppo"``
    trainer's builder: networks and streams from ``seed``)."""
    from rewardlab.study.trainers.ppo import build_batch

    return build_batch(cfg, info, [int(seed)], gamma, int(budget), [label], "cpu")


def airl(
    env: Any,
    demos: TransitionDemos | Any,
    *,
    config: AIRLConfig | None = None,
    progress: Any = None,
    **overrides: Any,
) -> AIRLResult:
    """Learn a reward ``g`` and potential ``h`` from ``demos`` by AIRL (module docstring).

    Args:
        env: a Gymnasium id, an ``rl.study.EnvSpec`` or a zero-argument env factory.
        demos: :class:`~rewardlab.irl.TransitionDemos`, a path to a demo ``.npz``, or a Minari
            dataset id / directory.
        config: :class:`AIRLConfig`; ``overrides`` replace its fields (``total_steps=...``).
        progress: ``progress(step, record)`` after every iteration, if given.

    Example (slow; see docs/irl-continuous.md for a full run)::

        res = rl.irl.airl("Pendulum-v1", demos, total_steps=40_000, gamma=0.9)
        ev = rl.irl.evaluate_airl(res, retrain_steps=40_000)
    """
    torch: Any = require_extra("torch", "torch", "rewardlab.irl.airl")
    from rewardlab.pipeline import RewardPipeline
    from rewardlab.reward import Reward
    from rewardlab.study.trainers.ppo_engine import Rollout
    from rewardlab.study.trainers.ppo_envs import RunEnvs, space_info
    from rewardlab.study.trainers.ppo_networks import log_prob
    from rewardlab.terms.task import EnvReward

    cfg = config or AIRLConfig()
    if overrides:
        unknown = sorted(set(overrides) - set(AIRLConfig.__dataclass_fields__))
        if unknown:
            raise InvalidParameterError(
                f"airl: unknown option(s) {unknown}; the options are "
                f"{sorted(AIRLConfig.__dataclass_fields__)}."
            )
        cfg = AIRLConfig(**{**asdict(cfg), **overrides})
    cfg = AIRLConfig(**{**asdict(cfg), "hidden": tuple(cfg.hidden)})
    cfg.check()
    pcfg = cfg.ppo_config()
    maker = as_env_maker(env)
    demos = load_demos(demos)
    probe = maker.make()
    try:
        demos.check(probe)
        info = space_info(probe, f"env {maker.label}")
    finally:
        probe.close()
    start = time.perf_counter()
    torch.manual_seed(cfg.seed)
    d = demos.obs_dim
    both = np.concatenate([demos.obs, demos.next_obs])
    mean, std = both.mean(0), both.std(0)
    std = np.where(std > 1e-6, std, 1.0)
    sizes = [d, *cfg.hidden, 1]
    g_net, h_net = _mlp(torch, sizes, cfg.activation), _mlp(torch, sizes, cfg.activation)
    opt = torch.optim.Adam([*g_net.parameters(), *h_net.parameters()], lr=cfg.disc_learning_rate)
    mean_t = torch.as_tensor(mean, dtype=torch.float32)
    std_t = torch.as_tensor(std, dtype=torch.float32)

    def f_of(s: Any, s2: Any, term: Any) -> Any:
        x, x2 = (s - mean_t) / std_t, (s2 - mean_t) / std_t
        return shaped_f(g_net(x)[:, 0], h_net(x)[:, 0], h_net(x2)[:, 0], term, cfg.gamma)

    e_obs = torch.as_tensor(demos.obs, dtype=torch.float32)
    e_next = torch.as_tensor(demos.next_obs, dtype=torch.float32)
    e_term = torch.as_tensor(demos.terminated)
    e_act = torch.as_tensor(
        demos.actions, dtype=torch.long if demos.discrete_actions else torch.float32
    )
    rng = np.random.default_rng(np.random.SeedSequence([cfg.seed, 0xA1F1]))
    batch = ppo_run(pcfg, info, cfg.seed, cfg.gamma, cfg.total_steps, f"airl seed {cfg.seed}")
    net = batch.net
    pipe = RewardPipeline(Reward({"env": EnvReward()}))
    envs = RunEnvs(maker, [pipe], [[0]], [cfg.seed], pcfg.n_envs, info)
    history: list[dict[str, float]] = []
    rew_count, rew_mean, rew_m2 = 0, 0.0, 0.0  # running moments of the policy's reward
    bce = torch.nn.functional.binary_cross_entropy_with_logits
    n, T = pcfg.n_envs, pcfg.n_steps
    try:
        for _ in range(pcfg.updates(cfg.total_steps)):
            obs_b = np.zeros((T, n, d), np.float32)
            next_b = np.zeros((T, n, d), np.float32)
            act_b = torch.zeros(
                (T, 1, n, info.n_actions) if info.continuous else (T, 1, n),
                dtype=torch.float32 if info.continuous else torch.long,
            )
            logp_b = torch.zeros(T, 1, n)
            val_b = torch.zeros(T, 1, n)
            term_b = np.zeros((T, n), bool)
            trunc_b = np.zeros((T, n), bool)
            obs = envs.obs
            for t in range(T):
                _, act_t, logp, value, _out = batch.act(obs, batch.steps)
                obs_b[t] = obs[0]
                act_b[t], logp_b[t], val_b[t] = act_t, logp, value
                _, term, trunc, finals, errors = envs.step(_act_np(act_t, info), batch.alive)
                if errors:
                    raise RuntimeError(f"airl: {errors[0]}")
                next_b[t], term_b[t], trunc_b[t] = finals[0], term[0], trunc[0]
                obs = envs.obs
                batch.steps += 1
            if not bool(torch.isfinite(val_b).all()):
                raise RuntimeError(
                    f"airl: the value estimate became non-finite by env step {batch.steps * n}; "
                    "lower ppo learning_rate."
                )
            # -- discriminator ---------------------------------------------------------------
            p_obs = torch.from_numpy(obs_b.reshape(-1, d))
            p_next = torch.from_numpy(next_b.reshape(-1, d))
            p_term = torch.from_numpy(term_b.reshape(-1))
            p_logp = logp_b.reshape(-1)
            m = T * n
            bs = min(cfg.disc_batch_size, m)
            losses, acc_e, acc_p = [], [], []
            for _epoch in range(cfg.disc_epochs):
                perm = rng.permutation(m)
                for s0 in range(0, m - bs + 1, bs):
                    pi = torch.from_numpy(perm[s0 : s0 + bs])
                    ei = torch.from_numpy(rng.integers(0, len(demos), bs))
                    with torch.no_grad():
                        out_e, _ = net.forward(net.params, e_obs[ei][None])
                        logp_e = log_prob(net, net.params, out_e, e_act[ei][None])[0]
                    logit_e = airl_logit(f_of(e_obs[ei], e_next[ei], e_term[ei]), logp_e)
                    logit_p = airl_logit(f_of(p_obs[pi], p_next[pi], p_term[pi]), p_logp[pi])
                    loss = bce(logit_e, torch.ones(bs)) + bce(logit_p, torch.zeros(bs))
                    opt.zero_grad()
                    loss.backward()
                    opt.step()
                    losses.append(float(loss.detach()))
                    acc_e.append(float((logit_e > 0).float().mean()))
                    acc_p.append(float((logit_p < 0).float().mean()))
            # -- policy reward f − log π, PPO update ----------------------------------------
            with torch.no_grad():
                reward = airl_logit(f_of(p_obs, p_next, p_term), p_logp).numpy().astype(np.float64)
            if not np.all(np.isfinite(reward)):
                raise RuntimeError(
                    f"airl: the discriminator's reward became non-finite at env step "
                    f"{batch.steps * n}; lower disc_learning_rate."
                )
            rew_count, rew_mean, rew_m2 = _moments(rew_count, rew_mean, rew_m2, reward)
            if cfg.reward_scale and rew_count > 1:
                reward = reward / (math.sqrt(rew_m2 / rew_count) + 1e-8)
            rew = reward.reshape(T, n)
            boot = trunc_b & ~term_b
            if boot.any():
                with torch.no_grad():
                    v_final = net.value(net.params, torch.from_numpy(next_b[boot])[None])[0]
                rew[boot] += cfg.gamma * v_final.numpy()
            with torch.no_grad():
                last = net.value(net.params, torch.from_numpy(envs.obs))
            ro = Rollout(
                torch.from_numpy(obs_b)[:, None],
                act_b,
                logp_b,
                val_b,
                torch.from_numpy(rew.astype(np.float32))[:, None],
                torch.from_numpy((term_b | trunc_b).astype(np.float32))[:, None],
                last,
            )
            batch.update(ro)
            if not batch.alive[0]:
                raise RuntimeError(f"airl: PPO failed: {batch.errors[0]}")
            eps = [e["env_return"] for e in envs.episodes[0][-20:]]
            rec = {
                "step": float(batch.steps * n),
                "disc_loss": float(np.mean(losses)) if losses else float("nan"),
                "expert_acc": float(np.mean(acc_e)) if acc_e else float("nan"),
                "learner_acc": float(np.mean(acc_p)) if acc_p else float("nan"),
                "mean_episode_return": float(np.mean(eps)) if eps else float("nan"),
            }
            history.append(rec)
            if progress is not None:
                progress(int(batch.steps * n), rec)
    finally:
        envs.close()
    model = AIRLReward(_to_numpy(g_net), _to_numpy(h_net), cfg.activation, cfg.gamma, mean, std)
    ppo = {**asdict(pcfg), "net_arch": list(pcfg.net_arch)}
    return AIRLResult(model, batch, cfg, ppo, history, time.perf_counter() - start, maker, demos)


def _act_np(act_t: Any, info: Any) -> np.ndarray:
    return act_t.double().numpy() if info.continuous else act_t.numpy()


def _moments(count: int, mean: float, m2: float, x: np.ndarray) -> tuple[int, float, float]:
    """Chan et al.'s parallel update of ``(count, mean, M2)`` with a batch ``x``."""
    nb = x.size
    mb = float(x.mean())
    m2b = float(((x - mb) ** 2).sum())
    tot = count + nb
    delta = mb - mean
    return tot, mean + delta * nb / tot, m2 + m2b + delta * delta * count * nb / tot


def load_demos(demos: Any) -> TransitionDemos:
    """:class:`TransitionDemos` as given, from an ``.npz`` path, or a Minari id / directory."""
    from pathlib import Path

    if isinstance(demos, TransitionDemos):
        return demos
    if isinstance(demos, (str, Path)):
        p = Path(demos)
        if p.suffix == ".npz" or p.is_file():
            return TransitionDemos.load(p)
        return TransitionDemos.from_minari(demos)
    if hasattr(demos, "iterate_episodes"):
        return TransitionDemos.from_minari(demos)
    raise InvalidParameterError(
        f"airl: demos must be TransitionDemos, a demo .npz path or a Minari dataset id / "
        f"directory, got {type(demos).__name__}."
    )
