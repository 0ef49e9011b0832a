"""Look-ahead advice through Gymnasium wrappers: each ``F_t`` is delivered one step late.

``F_t = γ·Φ(s_{t+1}, a_{t+1}) − Φ(s_t, a_t)`` (:class:`rewardlab.LookAheadAdvice`) needs the next
action, which exists only when the agent calls ``step(a_{t+1})``. So the wrappers **do not
change the reward** (the env's reward is returned as is) and put the shaping in ``info``:

* ``info["advice_shaping"]`` on the call that takes ``a_{t+1}``: ``F_t`` of the **previous**
  call's transition (absent on the first step of an episode);
* ``info["advice_shaping_final"]`` on the call whose step **ends** the episode: ``F`` of that same
  call's transition, ``−Φ(s_t, a_t)`` on termination (``Φ = 0``: no next action), and on
  truncation ``γ·Φ(s_T, π(s_T)) − Φ(s_t, a_t)`` with ``π`` the ``policy`` given to the wrapper;
* without a ``policy``, a truncated step carries ``info["advice_pending_phi"] = Φ(s_t, a_t)``
  and the learner closes it as ``γ·Φ(s_T, a_T) − pending`` with its own action ``a_T`` at the
  real final observation.

Vector envs (:class:`VectorAdviceEnv`) use arrays over sub-envs with Gymnasium's ``"_key"``
masks. In the default NEXT_STEP autoreset mode the call after an episode's end is a reset step:
its action was chosen by the agent at the real final observation — exactly ``a_T`` — so a
truncated episode is closed there (in ``advice_shaping``, i.e. for the previous call) and no
``policy`` is needed; the reset step has no transition and gets no shaping. In SAME_STEP mode the
final observation is ``info["final_obs"]`` and truncation needs ``policy`` (or is left pending).

Why not add ``F_{t−1}`` to the reward of step t: a learner would credit it to
``(s_t, a_t)``, and ``F_{t−1}`` depends on ``(s_{t−1}, a_{t−1})``, so the reward would no longer
be Markov and the identity ``Q_shaped = Q − Φ`` would fail. The learner (or its rollout buffer)
adds each value to the transition it belongs to; then the guarantee of
:mod:`rewardlab.shaping.advice` holds with ``a_{t+1}`` the behaviour action (SARSA-style), and
the agent must act on ``Q_shaped + Φ`` (:meth:`LookAheadAdvice.act`).

Example:
    >>> import gymnasium as gym, numpy as np
    >>> import rewardlab as rl
    >>> advice = rl.LookAheadAdvice(lambda obs, a: (a == 1) * 1.0, gamma=0.9)
    >>> env = AdviceEnv(gym.make("CartPole-v1"), advice)
    >>> _ = env.reset(seed=0)
    >>> _, r, *_, info = env.step(1)
    >>> r, "advice_shaping" in info          # the env's reward; F_0 needs a_1
    (1.0, False)
    >>> *_, info = env.step(0)
    >>> round(info["advice_shaping"], 10)    # F_0 = 0.9·Φ(s_1, 0) − Φ(s_0, 1) = 0 − 1
    -1.0
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, SupportsFloat

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv

from rewardlab.errors import EnvInterfaceError, InvalidParameterError
from rewardlab.shaping.advice import LookAheadAdvice
from rewardlab.transition import batch1, take_rows
from rewardlab.wrappers.vector_env import autoreset_mode

__all__ = [
    "INFO_ADVICE",
    "INFO_ADVICE_FINAL",
    "INFO_ADVICE_PENDING",
    "AdviceEnv",
    "VectorAdviceEnv",
]

INFO_ADVICE = "advice_shaping"  # F of the previous call's transition
INFO_ADVICE_FINAL = "advice_shaping_final"  # F of this call's transition, when it ends the episode
INFO_ADVICE_PENDING = "advice_pending_phi"  # Φ(s_t, a_t) of a truncated step left open


def _check(advice: Any, policy: Any, where: str) -> None:
    if not isinstance(advice, LookAheadAdvice):
        raise InvalidParameterError(
            f"{where}: advice must be an rl.LookAheadAdvice (e.g. "
            f"rl.PotentialShaping.look_ahead(phi, gamma)), got {type(advice).__name__}."
        )
    if policy is not None and not callable(policy):
        raise InvalidParameterError(
            f"{where}: policy must be a function batched_obs -> batched actions, got {policy!r}."
        )


class AdviceEnv(gym.Wrapper):
    """Deliver look-ahead advice for a single Gymnasium env (see the module docstring).

    Args:
        env: the env.
        advice: the :class:`~rewardlab.LookAheadAdvice`.
        policy: optional ``batched_obs -> batched actions`` (leading axis 1), the agent's action
            at a truncated episode's real final observation; without it truncation leaves
            ``info["advice_pending_phi"]``.
    """

    def __init__(
        self, env: gym.Env, advice: LookAheadAdvice, *, policy: Callable[[Any], Any] | None = None
    ) -> None:
        super().__init__(env)
        _check(advice, policy, "AdviceEnv")
        self.advice = advice
        self.policy = policy
        self._obs: Any = None
        self._prev_phi: float | None = None

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[Any, dict[str, Any]]:
        obs, info = self.env.reset(seed=seed, options=options)
        self._obs = batch1(obs)
        self._prev_phi = None
        return obs, info

    def step(self, action: Any) -> tuple[Any, SupportsFloat, bool, bool, dict[str, Any]]:
        if self._obs is None:
            raise EnvInterfaceError("AdviceEnv.step called before reset(); call env.reset() first.")
        gamma = self.advice.gamma
        phi_t = float(self.advice.phi(self._obs, batch1(action))[0])
        obs, reward, terminated, truncated, info = self.env.step(action)
        if self._prev_phi is not None:
            info[INFO_ADVICE] = gamma * phi_t - self._prev_phi
        self._prev_phi = phi_t
        if terminated:
            info[INFO_ADVICE_FINAL] = -phi_t
        elif truncated:
            if self.policy is not None:
                final = batch1(obs)
                a_final = self.policy(final)
                info[INFO_ADVICE_FINAL] = gamma * float(self.advice.phi(final, a_final)[0]) - phi_t
            else:
                info[INFO_ADVICE_PENDING] = phi_t
        if terminated or truncated:
            self._obs = None  # the episode is over: step() needs reset() first
            self._prev_phi = None
        else:
            self._obs = batch1(obs)
        return obs, reward, terminated, truncated, info


def _row(batch: Any, i: int) -> Any:
    if isinstance(batch, dict):
        return {k: _row(v, i) for k, v in batch.items()}
    return batch[i]


class VectorAdviceEnv(gym.vector.VectorWrapper):
    """Deliver look-ahead advice for a Gymnasium ``VectorEnv`` (see the module docstring).

    ``info["advice_shaping"]`` (float64 ``(N,)``, mask ``info["_advice_shaping"]``) is ``F`` of
    each sub-env's transition on the previous call; ``info["advice_shaping_final"]`` (mask
    ``"_advice_shaping_final"``) is ``F`` of this call's transition where it ended the episode
    (termination; truncation in SAME_STEP/DISABLED mode with a ``policy``);
    ``info["advice_pending_phi"]`` where a truncation was left open.

    Args:
        env: the vector env (NEXT_STEP, SAME_STEP or DISABLED autoreset).
        advice: the :class:`~rewardlab.LookAheadAdvice`.
        policy: optional ``batched_obs -> (N,) actions``, used only for truncated episodes in
            SAME_STEP and DISABLED modes (NEXT_STEP takes the agent's own action on the reset
            step).
    """

    def __init__(
        self,
        env: VectorEnv,
        advice: LookAheadAdvice,
        *,
        policy: Callable[[Any], Any] | None = None,
    ) -> None:
        super().__init__(env)
        _check(advice, policy, "VectorAdviceEnv")
        self.advice = advice
        self.policy = policy
        self.mode = autoreset_mode(env)
        n = self.num_envs
        self._obs: Any = None
        self._prev_phi = np.zeros(n)
        self._has_prev = np.zeros(n, dtype=bool)  # a transition awaits its next action
        self._autoreset = np.zeros(n, dtype=bool)  # NEXT_STEP: this call is a reset step

    def reset(
        self, *, seed: int | list[int] | None = None, options: dict[str, Any] | None = None
    ) -> tuple[Any, dict[str, Any]]:
        obs, info = self.env.reset(seed=seed, options=options)  # type: ignore[arg-type]
        mask = None if options is None else options.get("reset_mask")
        rows = slice(None) if mask is None else np.asarray(mask, dtype=bool)
        self._has_prev[rows] = False
        self._autoreset[rows] = False
        self._obs = obs
        return obs, info

    def step(self, actions: Any) -> tuple[Any, Any, Any, Any, dict[str, Any]]:
        if self._obs is None:
            raise EnvInterfaceError(
                "VectorAdviceEnv.step called before reset(); call envs.reset() first."
            )
        gamma, n = self.advice.gamma, self.num_envs
        # Φ(s_t, a_t) for every sub-env; on a NEXT_STEP reset step s_t is the real final
        # observation and a_t the agent's action there (what a truncated episode needs).
        phi = self.advice.phi(self._obs, actions)
        prev_mask = self._has_prev.copy()
        prev_f = np.where(prev_mask, gamma * phi - self._prev_phi, 0.0)
        real = ~self._autoreset  # calls that make a transition
        obs, reward, env_terminated, env_truncated, info = self.env.step(actions)
        terminated = np.asarray(env_terminated, dtype=bool) & real
        # termination wins when both flags are set: Φ = 0, there is no next action
        truncated = np.asarray(env_truncated, dtype=bool) & real & ~terminated
        final_f = np.where(terminated, -phi, 0.0)
        final_mask = terminated.copy()
        pending_mask = np.zeros(n, dtype=bool)
        if self.mode == AutoresetMode.NEXT_STEP:
            # a truncated episode is closed on the reset step, by the agent's next action
            self._has_prev = real & ~terminated
            self._autoreset = terminated | truncated
        else:
            if truncated.any():
                rows = np.flatnonzero(truncated)
                final_obs = self._final_obs(obs, info, rows)
                if self.policy is not None:
                    phi_final = self.advice.phi(final_obs, self.policy(final_obs))
                    final_f = np.where(truncated, gamma * phi_final - phi, final_f)
                    final_mask |= truncated
                else:
                    pending_mask = truncated
            self._has_prev = real & ~terminated & ~truncated
        self._prev_phi = phi
        self._obs = obs
        if prev_mask.any():
            info[INFO_ADVICE] = prev_f
            info["_" + INFO_ADVICE] = prev_mask
        if final_mask.any():
            info[INFO_ADVICE_FINAL] = final_f
            info["_" + INFO_ADVICE_FINAL] = final_mask
        if pending_mask.any():
            info[INFO_ADVICE_PENDING] = np.where(pending_mask, phi, 0.0)
            info["_" + INFO_ADVICE_PENDING] = pending_mask
        return obs, reward, env_terminated, env_truncated, info

    def _final_obs(self, obs: Any, info: dict[str, Any], rows: np.ndarray) -> Any:
        if self.mode == AutoresetMode.DISABLED:
            return obs
        if "final_obs" not in info:
            raise EnvInterfaceError(
                f"vector env in SAME_STEP autoreset mode truncated sub-envs {rows.tolist()} "
                "without info['final_obs']; look-ahead advice needs the real final observation."
            )
        final = info["final_obs"]
        return take_rows(obs, rows, [_row(final, int(i)) for i in rows])
