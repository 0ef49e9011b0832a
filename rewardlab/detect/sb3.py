"""Stable-Baselines3 adapter: a callback that feeds a monitor during training.

``stable_baselines3`` is imported only when :func:`sb3_callback` is called; without it the call
raises :class:`~rewardlab.errors.MissingExtraError` naming the ``sb3`` extra.

The callback reads what SB3 hands every callback in ``self.locals`` after each ``env.step``
(``rewards``, ``dones``, ``infos``, ``actions``/``clipped_actions``, ``new_obs``) — the documented
callback interface — and never touches the learner's internals.

Signals (strings) say what to push, in the order the monitor's ``push`` takes them:

* ``per="episode"`` (one push per finished episode of any env): ``"return"`` — the raw episode
  return from SB3's ``Monitor`` wrapper (``info["episode"]["r"]``) when present, else the sum of
  the rewards the learner saw; ``"length"``; ``"info.KEY"`` — ``info[KEY]`` summed over the
  episode (a dict, such as rewardlab's per-term values, is summed key by key).
* ``per="step"`` (one push per step of env ``env_index``): ``"reward"``, ``"action"`` or
  ``"action.I"`` (component I of the executed action), ``"obs"`` (the next observation; the real
  final one at an episode end), ``"info.KEY"``. The monitor's ``end_episode()`` is called when
  that env's episode ends.

Example (needs the ``sb3`` extra; not run as a doctest because it trains)::

    import gymnasium as gym, rewardlab as rl
    from stable_baselines3 import PPO
    monitor = rl.detect.ProxyGapMonitor()
    signals = ("return", "info.true_reward")
    cb = rl.detect.sb3_callback(monitor, signals=signals)
    model = PPO("MlpPolicy", gym.make("rewardlab/BoatRace-v0"))
    model.learn(50_000, callback=cb)
    cb.last_finding.explanation
"""

from __future__ import annotations

import importlib
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from rewardlab.detect.finding import Finding
from rewardlab.detect.monitor import Monitor
from rewardlab.errors import InvalidParameterError, require_extra

_EPISODE_SIGNALS = ("return", "length")
_STEP_SIGNALS = ("reward", "action", "obs")


def _check_signal(signal: str, per: str) -> None:
    allowed = _EPISODE_SIGNALS if per == "episode" else _STEP_SIGNALS
    if not isinstance(signal, str):
        raise InvalidParameterError(f"sb3_callback: each signal must be a string, got {signal!r}.")
    if signal in allowed or (signal.startswith("info.") and len(signal) > 5):
        return
    if per == "step" and signal.startswith("action.") and signal[7:].isdigit():
        return
    extra = "'action.I', " if per == "step" else ""
    raise InvalidParameterError(
        f"sb3_callback: unknown signal {signal!r} for per={per!r}; use one of {list(allowed)}, "
        f"{extra}or 'info.KEY'."
    )


def _add(total: Any, value: Any) -> Any:
    """Accumulate an info value over an episode; dicts are summed key by key."""
    if isinstance(value, Mapping):
        acc = dict(total) if isinstance(total, Mapping) else {}
        for k, v in value.items():
            acc[k] = acc.get(k, 0.0) + float(v)
        return acc
    return (0.0 if total is None else total) + float(value)


def sb3_callback(
    monitor: Monitor,
    signals: Sequence[str] = ("return",),
    *,
    per: str = "episode",
    check_freq: int = 1000,
    env_index: int = 0,
    stop_on_detect: bool = False,
    verbose: int = 0,
) -> Any:
    """Build an SB3 ``BaseCallback`` that feeds ``monitor`` and checks it every few steps.

    Args:
        monitor: any rewardlab monitor, e.g. :class:`~rewardlab.detect.ProxyGapMonitor`.
        signals: what to push, see the module docstring; e.g. ``("return", "info.true_reward")``
            for a proxy-gap monitor on an env that reports the true reward per step.
        per: ``"episode"`` or ``"step"``.
        check_freq: run the detector every this many callback calls (env steps of the vector env),
            and once more at the end of training.
        env_index: the env whose steps feed a ``per="step"`` monitor.
        stop_on_detect: return ``False`` from ``_on_step`` (stop training) once the monitor fires.
        verbose: 1 prints each new detection's explanation.

    The callback records ``rewardlab/<monitor>/detected``, ``.../effect`` and ``.../p_value`` in
    SB3's logger, and keeps ``findings`` (a list of ``(num_timesteps, Finding)``) and
    ``last_finding``.

    Raises:
        MissingExtraError: stable-baselines3 is not installed (``pip install 'rewardlab[sb3]'``).
    """
    require_extra("stable_baselines3", "sb3", "rewardlab.detect.sb3_callback")
    callbacks = importlib.import_module("stable_baselines3.common.callbacks")
    if per not in ("episode", "step"):
        raise InvalidParameterError(f"sb3_callback: per must be 'episode' or 'step', got {per!r}.")
    if isinstance(signals, str):
        signals = (signals,)
    sigs = tuple(signals)
    if not sigs:
        raise InvalidParameterError("sb3_callback: give at least one signal.")
    for s in sigs:
        _check_signal(s, per)
    if not isinstance(monitor, Monitor):
        raise InvalidParameterError(
            "sb3_callback: monitor must be a rewardlab.detect monitor, got "
            f"{type(monitor).__name__}."
        )
    if isinstance(check_freq, bool) or not isinstance(check_freq, int) or check_freq < 1:
        raise InvalidParameterError(
            f"sb3_callback: check_freq must be an int >= 1, got {check_freq!r}."
        )

    class DetectorCallback(callbacks.BaseCallback):  # type: ignore[name-defined]
        """Feeds a rewardlab monitor from SB3's per-step callback locals."""

        def __init__(self) -> None:
            super().__init__(verbose)
            self.monitor = monitor
            self.signals = sigs
            self.per = per
            self.findings: list[tuple[int, Finding]] = []
            self.last_finding: Finding | None = None
            self._acc: list[dict[str, Any]] = []
            self._ret: list[float] = []
            self._len: list[int] = []
            self._was_detected = False

        def _on_training_start(self) -> None:
            n = self.training_env.num_envs
            if self.per == "step" and not 0 <= env_index < n:
                raise InvalidParameterError(
                    f"sb3_callback: env_index={env_index} but the vector env has {n} env(s); "
                    f"pass env_index in 0..{n - 1}."
                )
            self._acc = [{} for _ in range(n)]
            self._ret = [0.0] * n
            self._len = [0] * n

        def _step_values(self, i: int, done: bool) -> list[Any]:
            loc = self.locals
            info = loc["infos"][i]
            out: list[Any] = []
            for s in self.signals:
                if s == "reward":
                    out.append(float(loc["rewards"][i]))
                elif s.startswith("action"):
                    act = np.asarray(loc.get("clipped_actions", loc["actions"]))[i]
                    flat = np.ravel(act)
                    out.append(float(flat[int(s[7:])] if s != "action" else flat[0]))
                elif s == "obs":
                    obs = info.get("terminal_observation") if done else None
                    out.append(np.asarray(loc["new_obs"][i] if obs is None else obs).tolist())
                else:
                    out.append(info.get(s[5:]))
            return out

        def _on_step(self) -> bool:
            loc = self.locals
            dones = np.asarray(loc["dones"], dtype=bool)
            infos = loc["infos"]
            rewards = np.asarray(loc["rewards"], dtype=np.float64)
            if self.per == "step":
                i = env_index
                self.monitor.push(*self._step_values(i, bool(dones[i])))
                if dones[i]:
                    self.monitor.end_episode()
            else:
                for i, info in enumerate(infos):
                    self._ret[i] += float(rewards[i])
                    self._len[i] += 1
                    for s in self.signals:
                        if s.startswith("info.") and s[5:] in info:
                            self._acc[i][s] = _add(self._acc[i].get(s), info[s[5:]])
                    if dones[i]:
                        ep = info.get("episode")
                        values: list[Any] = []
                        for s in self.signals:
                            if s == "return":
                                values.append(float(ep["r"]) if ep else self._ret[i])
                            elif s == "length":
                                values.append(int(ep["l"]) if ep else self._len[i])
                            else:
                                values.append(self._acc[i].get(s, 0.0))
                        self.monitor.push(*values)
                        self._acc[i], self._ret[i], self._len[i] = {}, 0.0, 0
            if self.n_calls % check_freq == 0:
                return self._check()
            return True

        def _check(self) -> bool:
            if not self.monitor.ready:
                return True
            f = self.monitor.finding()
            self.last_finding = f
            self.findings.append((int(self.num_timesteps), f))
            key = f"rewardlab/{self.monitor.name}"
            self.logger.record(f"{key}/detected", float(f.detected))
            self.logger.record(f"{key}/effect", float(f.effect))
            if f.p_value is not None:
                self.logger.record(f"{key}/p_value", float(f.p_value))
            if f.detected and not self._was_detected and self.verbose >= 1:
                print(f"[rewardlab] step {self.num_timesteps}: {f}")
            self._was_detected = f.detected
            return not (stop_on_detect and f.detected)

        def _on_training_end(self) -> None:
            self._check()

    return DetectorCallback()
