"""One PPO batch: ``K`` runs collected and updated in lockstep, everything per run kept per run.

PPO with the clipped surrogate (Schulman et al., 2017), per run ``k`` and minibatch ``B``::

    ρ = exp(log π_θ(a|s) − log π_old(a|s))
    Â = (A − mean_B A) / (std_B A + 1e-8)                       (normalize_advantage)
    L_clip = −mean_B min(ρ·Â, clip(ρ, 1 − ε, 1 + ε)·Â)
    V̂ = V_θ(s), or V_old + clip(V_θ(s) − V_old, −ε_vf, ε_vf)   (clip_range_vf)
    L = L_clip + c_ent·(−mean_B H[π_θ(·|s)]) + c_vf·mean_B (R − V̂)²

then the gradient of run ``k`` is clipped to global L2 norm ``max_grad_norm``
(``g ← g·min(1, max_norm/(‖g‖ + 1e-6))``, ``torch.nn.utils.clip_grad_norm_``'s rule) and Adam
(Kingma & Ba, 2015; ``β = (0.9, 0.999)``, ``ε = 1e-5`` as SB3) takes a step with run ``k``'s own
moments, step count and learning rate::

    m ← β₁m + (1−β₁)g,  v ← β₂v + (1−β₂)g²,  θ ← θ − α·(m/(1−β₁ᵗ)) / (√(v/(1−β₂ᵗ)) + ε)

With ``target_kl``, a run whose minibatch approximate KL ``mean(ρ − 1 − log ρ)`` exceeds
``1.5·target_kl`` stops its epochs for that rollout before stepping (SB3's rule); the others go on.

The runs share nothing but the batched arithmetic: per-run losses are summed only to take one
backward pass, and the sum's gradient with respect to run ``k``'s parameter row is the gradient of
run ``k``'s loss. Advantage normalization, the gradient norm, Adam's state, the schedules, the
minibatch shuffling (each run's counter-based stream) and the failure state are per run. A run
whose policy output, value, loss or gradient becomes NaN/±inf is marked failed with the step, and
is masked out of every later update; the others finish.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from rewardlab.study.trainers.ppo_config import PPOConfig
from rewardlab.study.trainers.ppo_envs import RunEnvs
from rewardlab.study.trainers.ppo_networks import ActorCritic, entropy, log_prob
from rewardlab.study.trainers.ppo_rollout import (
    gae,
    sample_categorical,
    sample_gaussian,
    stream_uniforms,
)

__all__ = ["ADAM_BETAS", "ADAM_EPS", "PPOBatch", "Rollout"]

#: Adam's ``(β₁, β₂)``.
ADAM_BETAS = (0.9, 0.999)
#: Adam's ``ε`` (SB3's PPO default).
ADAM_EPS = 1e-5


@dataclass
class Rollout:
    """One rollout of every run, tensors ``(T, K, n_envs, ...)``."""

    obs: Any
    actions: Any
    logp: Any
    values: Any
    rewards: Any
    dones: Any
    last_values: Any


class PPOBatch:
    """The learner state of ``K`` runs (see the module docstring).

    Args:
        cfg: the hyperparameters (shared by the batch).
        net: the ``K`` stacked actor-critics.
        sample_keys / shuffle_keys: per-run stream keys ``(K,)`` ``uint64``.
        gamma: the study's discount.
        budget: env steps per run (for the linear schedules).
        labels: per run, how errors name it (``"variant 'v', seed 3"``).
    """

    def __init__(
        self,
        cfg: PPOConfig,
        net: ActorCritic,
        sample_keys: np.ndarray,
        shuffle_keys: np.ndarray,
        gamma: float,
        budget: int,
        labels: list[str],
    ) -> None:
        import torch

        self.torch = torch
        self.cfg, self.net, self.gamma, self.budget = cfg, net, float(gamma), int(budget)
        self.sample_keys, self.shuffle_keys = sample_keys, shuffle_keys
        self.labels = labels
        k = net.k
        self.device = net.flat.device
        self.m = torch.zeros_like(net.flat, requires_grad=False)
        self.v = torch.zeros_like(net.flat, requires_grad=False)
        self.t = torch.zeros(k, 1, device=self.device)
        self.errors: list[str | None] = [None] * k
        self.steps = 0  # env steps per sub-env collected (the same for every run)
        self.updates = 0

    # -- state -----------------------------------------------------------------------------
    @property
    def alive(self) -> np.ndarray:
        """Runs that have not failed, ``(K,)`` bool."""
        return np.array([e is None for e in self.errors])

    def fail(self, k: int, message: str) -> None:
        """Mark run ``k`` failed (first failure wins)."""
        if self.errors[k] is None:
            self.errors[k] = f"{self.labels[k]}: {message}"

    def _check_finite(self, tensor: Any, what: str) -> None:
        torch = self.torch
        tensor = tensor.reshape(-1, 1) if tensor.dim() == 1 else tensor
        ok = torch.isfinite(tensor.reshape(tensor.shape[0], -1)).all(dim=1).cpu().numpy()
        for k in np.flatnonzero(~ok & self.alive):
            self.fail(
                int(k),
                f"{what} became non-finite (NaN/inf) at env step {self.steps * self.cfg.n_envs} "
                f"(update {self.updates}). Lower learning_rate, check the reward's scale "
                "(normalize it), or set max_grad_norm.",
            )

    # -- acting ----------------------------------------------------------------------------
    def act(
        self,
        obs: np.ndarray,
        counter: int,
        deterministic: bool = False,
        keys: np.ndarray | None = None,
    ) -> tuple[Any, ...]:
        """Actions for observations ``(K, B, obs_dim)``: ``(actions np, actions tensor, logp,
        value, raw policy output)``; draws use block ``counter`` of each run's stream (the
        training streams unless ``keys`` are given)."""
        keys = self.sample_keys if keys is None else keys
        torch = self.torch
        net = self.net
        with torch.no_grad():
            obs_t = torch.as_tensor(obs, device=self.device)
            out, value = net.forward(net.params, obs_t)
            k, b = obs.shape[0], obs.shape[1]
            if net.continuous:
                mean = out.double().cpu().numpy()
                if deterministic:
                    act = mean
                else:
                    std = np.exp(net.params["log_std"].double().cpu().numpy())
                    u = stream_uniforms(keys, counter, 2 * b * mean.shape[-1])
                    u1, u2 = u.reshape(k, 2, b, -1).transpose(1, 0, 2, 3)
                    act = sample_gaussian(mean, std, u1, u2)
                act_t = torch.as_tensor(act, dtype=torch.float32, device=self.device)
            else:
                if deterministic:
                    act = out.argmax(-1).cpu().numpy()
                else:
                    probs = torch.softmax(out.double(), dim=-1).cpu().numpy()
                    act = sample_categorical(probs, stream_uniforms(keys, counter, b))
                act_t = torch.as_tensor(act, device=self.device)
            logp = log_prob(net, net.params, out, act_t)
        return act, act_t, logp, value, out

    def collect(self, envs: RunEnvs) -> Rollout:
        """``n_steps`` steps of every live run (failed runs' envs are left alone)."""
        torch = self.torch
        cfg, net = self.cfg, self.net
        k, n, d = net.k, cfg.n_envs, envs.info.obs_dim
        T = cfg.n_steps
        dev = self.device
        obs_buf = torch.zeros(T, k, n, d, device=dev)
        act_shape = (T, k, n, envs.info.n_actions) if net.continuous else (T, k, n)
        act_dtype = torch.float32 if net.continuous else torch.long
        act_buf = torch.zeros(act_shape, device=dev, dtype=act_dtype)
        logp_buf = torch.zeros(T, k, n, device=dev)
        val_buf = torch.zeros(T, k, n, device=dev)
        rew = np.zeros((T, k, n), dtype=np.float32)
        dones = np.zeros((T, k, n), dtype=np.float32)
        obs = envs.obs
        for t in range(T):
            act, act_t, logp, value, out = self.act(obs, self.steps)
            self._check_finite(out, "the policy output")
            obs_buf[t] = torch.from_numpy(obs)
            act_buf[t] = act_t
            logp_buf[t] = logp
            val_buf[t] = value
            reward, term, trunc, finals, errors = envs.step(act, self.alive)
            for r, err in errors.items():
                self.fail(r, err)
            rew[t] = reward
            dones[t] = term | trunc
            boot = trunc & ~term
            if boot.any():  # truncated: bootstrap from the value of the real final observation
                with torch.no_grad():
                    v_final = net.value(net.params, torch.from_numpy(finals).to(dev)).cpu().numpy()
                rew[t][boot] += self.gamma * v_final[boot]
            obs = envs.obs
            self.steps += 1
        self._check_finite(val_buf.transpose(0, 1), "the value estimate")
        with torch.no_grad():
            last = net.value(net.params, torch.from_numpy(envs.obs).to(dev))
        return Rollout(
            obs_buf,
            act_buf,
            logp_buf,
            val_buf,
            torch.from_numpy(rew).to(dev),
            torch.from_numpy(dones).to(dev),
            last,
        )

    # -- learning --------------------------------------------------------------------------
    def losses(self, flat: Any, batch: dict[str, Any], clip: float) -> tuple[Any, Any]:
        """Per-run PPO losses ``(K,)`` and approximate KLs ``(K,)`` of one minibatch."""
        torch = self.torch
        cfg, net = self.cfg, self.net
        params = net.params if flat is net.flat else net.views(flat)
        out, value = net.forward(params, batch["obs"])
        logp = log_prob(net, params, out, batch["actions"])
        ent = entropy(net, params, out)
        adv = batch["adv"]
        if cfg.normalize_advantage and adv.shape[1] > 1:
            adv = (adv - adv.mean(dim=1, keepdim=True)) / (adv.std(dim=1, keepdim=True) + 1e-8)
        log_ratio = logp - batch["logp"]
        ratio = torch.exp(log_ratio)
        pg = -torch.min(adv * ratio, adv * torch.clamp(ratio, 1.0 - clip, 1.0 + clip)).mean(1)
        if cfg.clip_range_vf is not None:
            c = cfg.clip_range_vf
            value = batch["values"] + torch.clamp(value - batch["values"], -c, c)
        vf = ((batch["returns"] - value) ** 2).mean(1)
        loss = pg + cfg.ent_coef * (-ent.mean(1)) + cfg.vf_coef * vf
        with torch.no_grad():
            kl = ((ratio - 1.0) - log_ratio).mean(1)
        return loss, kl

    def update(self, ro: Rollout) -> None:
        """``n_epochs`` passes of minibatch updates on a rollout (module docstring)."""
        torch = self.torch
        cfg, net = self.cfg, self.net
        k = net.k
        adv, ret = gae(
            ro.rewards, ro.values, ro.last_values, ro.dones, gamma=self.gamma, lam=cfg.gae_lambda
        )

        def flat(x: Any) -> Any:  # (T, K, n, ...) -> (K, T·n, ...)
            x = x.transpose(0, 1)
            return x.reshape(k, -1, *x.shape[3:])

        acts = flat(ro.actions).float()
        acts = acts if acts.dim() == 3 else acts[..., None]
        cols = [flat(ro.obs), acts] + [flat(x)[..., None] for x in (ro.logp, ro.values, adv, ret)]
        table = torch.cat(cols, dim=2)  # (K, N, F): one gather per minibatch
        d, na = ro.obs.shape[-1], acts.shape[-1]
        split = [d, na, 1, 1, 1, 1]
        size = cfg.rollout_size
        done_steps = self.steps * cfg.n_envs
        progress = max(0.0, 1.0 - done_steps / float(self.budget))
        lr = cfg.learning_rate * (progress if cfg.learning_rate_schedule == "linear" else 1.0)
        clip = cfg.clip_range * (progress if cfg.clip_range_schedule == "linear" else 1.0)
        stopped = torch.zeros(k, dtype=torch.bool, device=self.device)
        rows = torch.arange(k, device=self.device)[:, None]
        for epoch in range(cfg.n_epochs):
            u = stream_uniforms(self.shuffle_keys, self.updates * cfg.n_epochs + epoch, size)
            perm = torch.from_numpy(np.argsort(u, axis=1, kind="stable")).to(self.device)
            for start in range(0, size, cfg.batch_size):
                idx = perm[:, start : start + cfg.batch_size]
                parts = table[rows, idx].split(split, dim=2)
                actions = parts[1] if net.continuous else parts[1][..., 0]
                batch = {"obs": parts[0], "actions": actions}
                batch.update(
                    {
                        n: x[..., 0]
                        for n, x in zip(
                            ("logp", "values", "adv", "returns"), parts[2:], strict=True
                        )
                    }
                )
                loss, kl = self.losses(net.flat, batch, clip)
                alive = torch.as_tensor(self.alive, device=self.device)
                active = alive & ~stopped
                if cfg.target_kl is not None:
                    stop = active & (kl > 1.5 * cfg.target_kl)
                    stopped |= stop
                    active &= ~stop
                self._check_finite(loss[:, None], "the PPO loss")
                active &= torch.as_tensor(self.alive, device=self.device)
                if not bool(active.any()):
                    continue
                total = torch.where(active, loss, torch.zeros_like(loss)).sum()
                (grad,) = torch.autograd.grad(total, [net.flat])
                self._check_finite(grad.norm(dim=1, keepdim=True), "the gradient")
                active &= torch.as_tensor(self.alive, device=self.device)
                self._adam(grad, active, lr)
            if bool(stopped.all()):
                break
        self.updates += 1

    def _adam(self, grad: Any, active: Any, lr: float) -> None:
        """Clip each active run's gradient to ``max_grad_norm`` and take its Adam step; inactive
        runs keep their parameters and moments (per-row coefficients, all in place)."""
        torch = self.torch
        b1, b2 = ADAM_BETAS
        with torch.no_grad():
            a = active[:, None].to(grad.dtype)
            norm = grad.norm(dim=1, keepdim=True)
            grad = grad * (torch.clamp(self.cfg.max_grad_norm / (norm + 1e-6), max=1.0) * a)
            self.t += a
            self.m.mul_(1.0 - (1.0 - b1) * a).add_(grad, alpha=1.0 - b1)  # β₁ on active rows
            self.v.mul_(1.0 - (1.0 - b2) * a).addcmul_(grad, grad, value=1.0 - b2)
            tt = torch.clamp(self.t, min=1.0)
            denom = (self.v / (1.0 - b2**tt)).sqrt_().add_(ADAM_EPS)
            self.net.flat.sub_(self.m / denom * (lr * a / (1.0 - b1**tt)))
