"""Hyperparameters of the ``"ppo"`` trainer: one frozen dataclass, validated before training.

The names and defaults are Stable-Baselines3's ``PPO`` (Raffin et al., 2021) wherever SB3 has the
same knob, so a ``[trainer]`` table moves between ``"sb3"`` and ``"ppo"`` unchanged; ``gamma`` is
the study's (a different ``trainer.gamma`` is refused).

Example:
    >>> cfg = PPOConfig.from_hyperparams({"n_steps": 32, "batch_size": 64, "n_envs": 8}, 0.99)
    >>> cfg.n_steps * cfg.n_envs // cfg.batch_size, cfg.net_arch
    (4, (64, 64))
    >>> try:
    ...     PPOConfig.from_hyperparams({"n_step": 32}, 0.99)
    ... except ConfigError as exc:
    ...     print(str(exc)[:80])
    trainer 'ppo': unknown hyperparameter 'n_step' (trainer.n_step); did you mean 'n
"""

from __future__ import annotations

import difflib
import math
from collections.abc import Mapping
from dataclasses import dataclass, fields
from typing import Any

from rewardlab.errors import ConfigError

__all__ = ["ACTIVATIONS", "DEVICES", "SCHEDULES", "PPOConfig"]

#: ``activation`` values (SB3's ``activation_fn``: ``nn.Tanh`` by default).
ACTIVATIONS = ("tanh", "relu")
#: ``learning_rate_schedule`` / ``clip_range_schedule`` values.
SCHEDULES = ("constant", "linear")
#: ``device`` values.
DEVICES = ("cpu", "cuda", "auto")


@dataclass(frozen=True)
class PPOConfig:
    """PPO's hyperparameters (Schulman et al., 2017; defaults of SB3 ``PPO``).

    Attributes:
        n_envs: sub-envs per run; a rollout is ``n_steps × n_envs`` transitions per run.
        n_steps: steps per sub-env between updates (SB3: 2048).
        batch_size: minibatch size (transitions of one run); must divide ``n_envs × n_steps``.
        n_epochs: passes over each rollout.
        learning_rate: Adam's step size ``α`` (Adam with ``ε = 1e-5`` as in SB3).
        learning_rate_schedule: ``"constant"`` or ``"linear"``: ``α·(1 − t/T)`` with ``t`` the
            run's env steps before the update and ``T`` the budget (rl-zoo3's ``lin_α``).
        gae_lambda: ``λ`` of generalized advantage estimation (Schulman et al., 2016).
        clip_range: ``ε`` of the clipped surrogate objective.
        clip_range_schedule: ``"constant"`` or ``"linear"`` (as ``learning_rate_schedule``).
        clip_range_vf: clip of the value prediction around the old one (None: no value clipping).
        normalize_advantage: standardize advantages within each minibatch (per run).
        ent_coef: entropy bonus coefficient.
        vf_coef: value-loss coefficient.
        max_grad_norm: global L2 norm the gradient of each run is clipped to.
        target_kl: stop a run's epochs of a rollout once its approximate KL exceeds
            ``1.5·target_kl`` (SB3's rule); None: never.
        net_arch: hidden layer sizes of the policy and of the (separate) value network.
        activation: ``"tanh"`` or ``"relu"``.
        ortho_init: orthogonal initialization (gains √2 hidden, 0.01 policy head, 1 value head).
        log_std_init: initial log standard deviation of the Gaussian policy (Box actions).
        device: ``"cpu"``, ``"cuda"`` or ``"auto"`` (cuda when torch sees a GPU); the envs stay
            on the CPU.
        threads: torch intra-op threads (``torch.set_num_threads``); the study's workers already
            use the cores.
    """

    n_envs: int = 1
    n_steps: int = 2048
    batch_size: int = 64
    n_epochs: int = 10
    learning_rate: float = 3e-4
    learning_rate_schedule: str = "constant"
    gae_lambda: float = 0.95
    clip_range: float = 0.2
    clip_range_schedule: str = "constant"
    clip_range_vf: float | None = None
    normalize_advantage: bool = True
    ent_coef: float = 0.0
    vf_coef: float = 0.5
    max_grad_norm: float = 0.5
    target_kl: float | None = None
    net_arch: tuple[int, ...] = (64, 64)
    activation: str = "tanh"
    ortho_init: bool = True
    log_std_init: float = 0.0
    device: str = "cpu"
    threads: int = 1

    @classmethod
    def from_hyperparams(cls, hp: Mapping[str, Any], gamma: float) -> PPOConfig:
        """Validate a ``[trainer]`` table; every error names the key, the value and the fix.

        ``gamma`` is the study's discount: ``trainer.gamma`` may only repeat it.
        """
        hp = dict(hp)
        known = [f.name for f in fields(cls)]
        if "gamma" in hp:
            g = hp.pop("gamma")
            if isinstance(g, bool) or not isinstance(g, (int, float)) or float(g) != float(gamma):
                raise ConfigError(
                    f"trainer 'ppo': trainer.gamma={g!r} differs from the study's gamma={gamma!r}; "
                    "the learner's discount is the study's gamma (shaping and the linter rely on "
                    "it). Remove trainer.gamma."
                )
        for key in sorted(hp):
            if key not in known:
                close = difflib.get_close_matches(key, known, n=1)
                hint = f"did you mean {close[0]!r}? " if close else ""
                raise ConfigError(
                    f"trainer 'ppo': unknown hyperparameter {key!r} (trainer.{key}); {hint}The "
                    f"known ones are {known}."
                )
        if "net_arch" in hp:
            arch = hp["net_arch"]
            if not isinstance(arch, (list, tuple)) or not all(
                isinstance(h, int) and not isinstance(h, bool) and h >= 1 for h in arch
            ):
                raise ConfigError(
                    f"trainer 'ppo': net_arch must be a list of positive ints (hidden layer "
                    f"sizes, e.g. [64, 64]), got {arch!r} (trainer.net_arch)."
                )
            hp["net_arch"] = tuple(arch)
        cfg = cls(**hp)
        cfg._check()
        return cfg

    def _check(self) -> None:
        def bad(key: str, need: str) -> ConfigError:
            return ConfigError(
                f"trainer 'ppo': {key} must be {need}, got {getattr(self, key)!r} (trainer.{key})."
            )

        for key in ("n_envs", "n_steps", "batch_size", "n_epochs", "threads"):
            v = getattr(self, key)
            if isinstance(v, bool) or not isinstance(v, int) or v < 1:
                raise bad(key, "a positive int")
        floats = ["learning_rate", "gae_lambda", "clip_range", "ent_coef", "vf_coef"]
        floats += ["max_grad_norm", "log_std_init"]
        for key in [*floats, "clip_range_vf", "target_kl"]:
            v = getattr(self, key)
            if v is None and key in ("clip_range_vf", "target_kl"):
                continue
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise bad(key, "a finite number")
        for key in ("learning_rate", "clip_range", "max_grad_norm"):
            if getattr(self, key) <= 0:
                raise bad(key, "> 0")
        for key in ("clip_range_vf", "target_kl"):
            v = getattr(self, key)
            if v is not None and v <= 0:
                raise bad(key, "> 0 (or absent)")
        if not 0.0 <= self.gae_lambda <= 1.0:
            raise bad("gae_lambda", "in [0, 1]")
        for key in ("ent_coef", "vf_coef"):
            if getattr(self, key) < 0:
                raise bad(key, ">= 0")
        for key in ("normalize_advantage", "ortho_init"):
            if not isinstance(getattr(self, key), bool):
                raise bad(key, "true or false")
        if self.activation not in ACTIVATIONS:
            raise bad("activation", f"one of {ACTIVATIONS}")
        for key in ("learning_rate_schedule", "clip_range_schedule"):
            if getattr(self, key) not in SCHEDULES:
                raise bad(key, f"one of {SCHEDULES}")
        if self.device not in DEVICES:
            raise bad("device", f"one of {DEVICES}")
        rollout = self.n_envs * self.n_steps
        if rollout % self.batch_size:
            raise ConfigError(
                f"trainer 'ppo': n_envs × n_steps = {self.n_envs} × {self.n_steps} = {rollout} is "
                f"not divisible by batch_size = {self.batch_size} (trainer.batch_size); pick a "
                f"batch_size that divides {rollout} so every minibatch has the same size."
            )

    @property
    def rollout_size(self) -> int:
        """Transitions per run and rollout: ``n_envs × n_steps``."""
        return self.n_envs * self.n_steps

    def updates(self, budget: int) -> int:
        """Rollouts to reach ``budget`` env steps: ``⌈budget / (n_envs·n_steps)⌉`` (SB3 also
        finishes the rollout that crosses the budget)."""
        return max(1, -(-int(budget) // self.rollout_size))

    def schedule(self, value: float, kind: str, steps_done: int, budget: int) -> float:
        """``value`` (constant) or ``value·(1 − steps_done/budget)`` (linear), SB3's progress."""
        if kind == "constant":
            return float(value)
        return float(value) * (1.0 - steps_done / float(budget))
