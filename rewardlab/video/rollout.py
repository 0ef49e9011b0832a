"""Record one episode of a policy through the reward pipeline, with a rendered frame per step.

:func:`record_episode` resets ``rl.wrap(env, reward, learner_gamma=γ, lint=False)`` with ``seed``
and steps ``policy`` until the episode terminates, is truncated, or ``max_steps`` is reached. At
every step ``t`` it keeps what the agent was paid and what the env says, all from the wrapper's
``info`` (the same numbers a study's evaluation sums):

* ``proxy[t] = info["reward_raw"]`` — the variant's weighted total before normalization/clipping;
* ``env_reward[t] = info["reward_env"]`` — the env's own reward (the true reward when the study's
  true metric is ``env_reward``);
* ``terms[name][t] = info["reward_terms"][name]`` — each term's unweighted value.

Frames: ``env.render()`` after the reset and after every step (``rgb_array`` images, scaled at
capture so the longer side is at most ``max_side`` pixels, or ``ansi`` text). At most
``2 · max_frames`` frames are held: when that many are kept, every other one is dropped and the
stride doubles (the kept frames are those of steps ``0, k, 2k, …``, ``k`` a power of two), and the
last frame is always kept. :data:`Rollout.frame_steps` names the step each frame shows.

Replaying a stored run: :func:`action_replay` turns the actions a trainer recorded for its final
evaluation episode (``RunResult.extra["oscillation_signal"][0]``, reset seed
``episode_seed(seed, 0)``) back into a policy; the recorded episode is reproduced exactly when
the env is deterministic given its reset seed and actions, and :func:`record_episode` says so
(``Rollout.note``) when the replay ran out of actions early or the episode outlived them.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import gymnasium as gym
import numpy as np

from rewardlab.errors import EnvInterfaceError, InvalidParameterError
from rewardlab.wrappers.info_keys import INFO_ENV, INFO_RAW, INFO_TERMS

__all__ = [
    "MAX_FRAMES",
    "MAX_SIDE",
    "ActionReplay",
    "Rollout",
    "action_replay",
    "make_render_env",
    "record_episode",
    "table_policy",
]

#: Frames per animation at most (frame skip by powers of two beyond it; the last frame is kept).
MAX_FRAMES = 150
#: The longer side of an ``rgb_array`` frame, in pixels, at most (scaled down at capture).
MAX_SIDE = 240


@dataclass
class Rollout:
    """One recorded episode (see the module docstring).

    Attributes:
        mode: ``"rgb_array"`` or ``"ansi"``.
        frames: the kept frames: ``uint8`` arrays ``(H, W, 3)`` or strings.
        frame_steps: the number of steps done when each frame was rendered (0: after the reset).
        actions: the action of each step (as :func:`~rewardlab.study.trainers.action_signal`).
        proxy: ``info["reward_raw"]`` of each step.
        env_reward: ``info["reward_env"]`` of each step.
        terms: ``{name: [unweighted value of each step]}``.
        weights: ``{name: weight}`` of the reward (``proxy[t] = Σ_k weights[k]·terms[k][t]``).
        terminated: the last step terminated the episode.
        truncated: the last step truncated it (time limit).
        seed: the reset seed.
        stride: the frame skip ``k`` in effect at the end.
        note: why the episode is not the one asked for (replay diverged, cut at ``max_steps``).
    """

    mode: str
    frames: list[Any] = field(default_factory=list)
    frame_steps: list[int] = field(default_factory=list)
    actions: list[Any] = field(default_factory=list)
    proxy: list[float] = field(default_factory=list)
    env_reward: list[float] = field(default_factory=list)
    terms: dict[str, list[float]] = field(default_factory=dict)
    weights: dict[str, float] = field(default_factory=dict)
    terminated: bool = False
    truncated: bool = False
    seed: int | None = None
    stride: int = 1
    note: str | None = None

    @property
    def length(self) -> int:
        """Number of steps."""
        return len(self.proxy)

    @property
    def proxy_return(self) -> float:
        """``Σ_t proxy[t]``, summed in step order as the study's evaluation sums it."""
        return float(sum(self.proxy))

    @property
    def env_return(self) -> float:
        """``Σ_t env_reward[t]``, summed in step order."""
        return float(sum(self.env_reward))

    def record(self, last_info: dict[str, Any] | None = None) -> Any:
        """The episode as an :class:`~rewardlab.study.types.EpisodeRecord` (for a true metric)."""
        from rewardlab.study.trainers.evaluate import plain_info
        from rewardlab.study.types import EpisodeRecord

        return EpisodeRecord(
            env_return=self.env_return,
            proxy_return=self.proxy_return,
            length=self.length,
            terminated=self.terminated,
            truncated=self.truncated,
            term_returns={k: float(sum(v)) for k, v in self.terms.items()},
            last_info=plain_info(last_info or {}),
        )


def make_render_env(env_spec: Any, prefer: str | None = None) -> tuple[gym.Env, str]:
    """Build ``env_spec`` (an :class:`~rewardlab.study.EnvSpec`) with a render mode; return both.

    The mode: ``prefer`` if given; else the spec's own ``kwargs["render_mode"]`` if set; else
    ``"rgb_array"`` when the env's ``metadata["render_modes"]`` lists it and rendering one frame
    works (pygame-drawn envs need pygame), else ``"ansi"`` when listed. Raises
    :class:`~rewardlab.errors.EnvInterfaceError` naming the env and its modes otherwise.
    """
    if prefer is not None and prefer not in ("rgb_array", "ansi"):
        raise InvalidParameterError(f"render mode {prefer!r}: expected 'rgb_array' or 'ansi'.")
    own = env_spec.kwargs.get("render_mode")
    if prefer is None and own in ("rgb_array", "ansi"):
        return env_spec.make(), str(own)
    probe = dataclasses.replace(
        env_spec, kwargs={k: v for k, v in env_spec.kwargs.items() if k != "render_mode"}
    )
    plain = probe.make()
    try:
        modes = list(plain.metadata.get("render_modes") or [])
    finally:
        plain.close()
    wanted = [prefer] if prefer is not None else [m for m in ("rgb_array", "ansi") if m in modes]
    if not wanted or wanted[0] not in modes:
        raise EnvInterfaceError(
            f"{env_spec.label} renders {modes or 'nothing'} (metadata['render_modes']); a video "
            "needs 'rgb_array' or 'ansi'" + (f", and {prefer!r} was asked for." if prefer else ".")
        )
    errors = []
    for mode in wanted:
        spec = dataclasses.replace(probe, kwargs={**probe.kwargs, "render_mode": mode})
        env = spec.make()
        try:
            env.reset(seed=0)
            env.render()
        except Exception as exc:  # e.g. pygame missing: try the next mode
            env.close()
            errors.append(f"{mode}: {type(exc).__name__}: {exc}")
            continue
        return env, mode
    raise EnvInterfaceError(f"{env_spec.label}: rendering failed ({'; '.join(errors)}).")


@dataclass
class ActionReplay:
    """A policy that ignores the observation and returns recorded actions in order.

    ``exhausted`` turns True when it is called after its last action (it then repeats it).
    """

    actions: list[Any]
    space: gym.Space[Any]
    i: int = 0
    exhausted: bool = False

    def __call__(self, obs: Any) -> Any:
        if self.i >= len(self.actions):
            self.exhausted = True
            a = self.actions[-1]
        else:
            a = self.actions[self.i]
        self.i += 1
        return _to_space(a, self.space)


def action_replay(actions: Sequence[Any], space: gym.Space[Any]) -> ActionReplay:
    """A policy replaying ``actions`` (floats or lists of floats, as trainers record them).

    Example:
        >>> p = action_replay([1.0, 2.0], gym.spaces.Discrete(4))
        >>> p(None), p(None), p.exhausted
        (1, 2, False)
    """
    if not len(actions):
        raise InvalidParameterError("action_replay: no recorded actions to replay.")
    return ActionReplay(list(actions), space)


def _to_space(a: Any, space: gym.Space[Any]) -> Any:
    if isinstance(space, gym.spaces.Discrete):
        return round(float(np.asarray(a).reshape(-1)[0]))
    shape = getattr(space, "shape", None)
    dtype = getattr(space, "dtype", None)
    arr = np.asarray(a, dtype=dtype if dtype is not None else np.float64)
    return arr.reshape(shape) if shape is not None else arr


def table_policy(table: Sequence[int] | np.ndarray, where: str = "policy table") -> Callable:
    """``obs -> table[obs]`` for a tabular (greedy) policy over integer states.

    Example:
        >>> table_policy([3, 1])(1)
        1
    """
    t = np.asarray(table)
    if t.ndim != 1 or t.size == 0 or not np.issubdtype(t.dtype, np.integer):
        raise InvalidParameterError(
            f"{where}: expected a non-empty 1-D array of integer actions (one per state), got "
            f"shape {t.shape} dtype {t.dtype}."
        )

    def policy(obs: Any) -> int:
        s = np.asarray(obs)
        if s.size != 1 or not np.issubdtype(s.dtype, np.integer) or not 0 <= int(s) < t.size:
            raise EnvInterfaceError(
                f"{where}: the observation {obs!r} is not a state index in [0, {t.size}); a "
                "table policy needs an env whose observations are integer states."
            )
        return int(t[int(s)])

    return policy


def record_episode(
    env: gym.Env,
    reward: Any,
    policy: Callable[[Any], Any],
    *,
    seed: int,
    mode: str,
    gamma: float | None = None,
    max_steps: int = 1000,
    max_frames: int = MAX_FRAMES,
    max_side: int = MAX_SIDE,
) -> tuple[Rollout, dict[str, Any]]:
    """Run one episode of ``policy`` on ``env`` (made with ``render_mode=mode``) through
    ``rl.wrap(env, reward, learner_gamma=gamma, lint=False)``; return it and the last ``info``.

    See the module docstring for what is kept. ``env`` is reset, not closed.
    """
    import rewardlab as rl

    if isinstance(max_steps, bool) or not isinstance(max_steps, int) or max_steps < 1:
        raise InvalidParameterError(f"max_steps must be a positive int, got {max_steps!r}.")
    if mode not in ("rgb_array", "ansi"):
        raise InvalidParameterError(f"render mode {mode!r}: expected 'rgb_array' or 'ansi'.")
    from rewardlab.study.trainers.evaluate import action_signal

    wrapped = rl.wrap(env, reward, learner_gamma=gamma, lint=False)
    out = Rollout(mode=mode, seed=int(seed), weights=dict(getattr(reward, "weights", {}) or {}))
    obs, info = wrapped.reset(seed=int(seed))
    _keep(out, _frame(wrapped, mode, max_side), 0, max_frames)
    last = None
    step = 0
    while step < max_steps:
        action = policy(obs)
        if isinstance(policy, ActionReplay) and policy.exhausted:
            out.note = (
                f"the replay of the recorded actions ran out after {step} steps while the episode "
                "went on: the env is not deterministic given its reset seed and actions, so this "
                "is not the evaluated episode"
            )
            break
        obs, _, terminated, truncated, info = wrapped.step(action)
        step += 1
        out.actions.append(action_signal(action))
        out.proxy.append(float(info[INFO_RAW]))
        out.env_reward.append(float(info[INFO_ENV]))
        for k, v in info[INFO_TERMS].items():
            out.terms.setdefault(str(k), []).append(float(v))
        frame = _frame(wrapped, mode, max_side)
        last = (frame, step)
        out.terminated, out.truncated = bool(terminated), bool(truncated)
        if not (terminated or truncated):
            _keep(out, frame, step, max_frames)
        if terminated or truncated:
            break
    if last is not None and (not out.frame_steps or out.frame_steps[-1] != last[1]):
        out.frames.append(last[0])
        out.frame_steps.append(last[1])
    if out.note is None and not (out.terminated or out.truncated):
        out.note = f"cut at max_steps = {max_steps} before the episode ended"
    if out.note is None and isinstance(policy, ActionReplay) and policy.i < len(policy.actions):
        out.note = (
            f"the episode ended after {step} steps but {len(policy.actions)} actions were "
            "recorded: the env is not deterministic given its reset seed and actions, so this "
            "is not the evaluated episode"
        )
    return out, info


def _keep(out: Rollout, frame: Any, step: int, max_frames: int) -> None:
    if step % out.stride:
        return
    out.frames.append(frame)
    out.frame_steps.append(step)
    if len(out.frames) >= 2 * max_frames:
        out.stride *= 2
        keep = [i for i, s in enumerate(out.frame_steps) if s % out.stride == 0]
        out.frames = [out.frames[i] for i in keep]
        out.frame_steps = [out.frame_steps[i] for i in keep]


def _frame(env: gym.Env, mode: str, max_side: int) -> Any:
    img = env.render()
    if mode == "ansi":
        if not isinstance(img, str):
            raise EnvInterfaceError(
                f"render() in 'ansi' mode returned {type(img).__name__}, not a string."
            )
        return img
    arr = np.asarray(img)
    if arr.ndim != 3 or arr.shape[2] not in (3, 4) or arr.size == 0:
        raise EnvInterfaceError(
            f"render() in 'rgb_array' mode returned shape {arr.shape}; expected (H, W, 3)."
        )
    arr = arr[..., :3]
    if arr.dtype != np.uint8:
        arr = np.clip(arr, 0, 255).astype(np.uint8)
    h, w = arr.shape[:2]
    scale = max_side / max(h, w)
    if scale < 1.0:
        from rewardlab.video.frames import pillow

        pillow()
        from PIL import Image

        size = (max(1, round(w * scale)), max(1, round(h * scale)))
        arr = np.asarray(
            Image.fromarray(arr).resize(size, Image.Resampling.BILINEAR, reducing_gap=2.0)
        )
    return arr
