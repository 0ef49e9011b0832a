"""Demonstrations of a task with continuous observations: transitions ``(s_t, a_t, s_{t+1})``.

What adversarial IRL (:func:`rewardlab.irl.airl`) reads. Sources:

* ``.npz`` archives (:meth:`TransitionDemos.load`; read by :func:`rewardlab.files.load_npz`, no
  pickle is ever loaded). Keys:

  ==================== ============================ ==============================================
  key                  shape                        meaning
  ==================== ============================ ==============================================
  ``observations``     ``(N, obs_dim)`` or          ``s_t`` of each of the ``N`` steps, episode
                       ``(N + E, obs_dim)``         after episode; with ``N + E`` rows each
                                                    episode also holds its final observation
  ``actions``          ``(N, act_dim)`` or ``(N,)`` ``a_t`` (float for a ``Box`` action space,
                                                    integers for ``Discrete``)
  ``lengths``          ``(E,)`` ints ``>= 1``       steps per episode (or ``episode_starts``)
  ``episode_starts``   ``(N,)`` bool                True at each episode's first step
  ``next_observations`` ``(N, obs_dim)``             ``s_{t+1}`` (the real final observation at
                                                    an episode's last step); required when
                                                    ``observations`` has ``N`` rows
  ``terminations``     ``(N,)`` bool, optional      the step entered a terminal state; only an
                                                    episode's last step may be True; default
                                                    all False (episodes end by truncation)
  ``rewards``          ``(N,)``, optional           the env's reward (for the expert's return)
  ==================== ============================ ==============================================

* Minari datasets (:meth:`TransitionDemos.from_minari`, extra ``minari``): a dataset id (local,
  under ``MINARI_DATASETS_PATH``) or a dataset directory; its episodes' observations ``(T+1)``,
  actions, terminations and rewards.

Every malformed input raises :class:`~rewardlab.errors.ConfigError` (files) or
:class:`~rewardlab.errors.InvalidParameterError` (arrays) naming the source, the key and the
index; :meth:`TransitionDemos.check` compares the demos with an env's spaces.

Note:
    ``terminations`` decides the shaping at an episode's end: AIRL's ``h(s')`` is 0 after a
    terminal step and ``h`` of the real final observation after a truncated one. A demo file
    without ``terminations`` says every episode was cut by a time limit; for a task whose episodes
    end at a goal, record them.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rewardlab.errors import ConfigError, InvalidParameterError, require_extra
from rewardlab.files import load_npz

__all__ = ["DEMO_KEYS", "TransitionDemos"]

FloatArray = NDArray[np.float64]

#: The keys an AIRL demo ``.npz`` may hold.
DEMO_KEYS = (
    "observations",
    "actions",
    "lengths",
    "episode_starts",
    "next_observations",
    "terminations",
    "rewards",
)


def _first_bad(mask: np.ndarray) -> int:
    return int(np.flatnonzero(mask.reshape(mask.shape[0], -1).any(axis=1))[0])


@dataclass(frozen=True, init=False)
class TransitionDemos:
    """Expert transitions, episode after episode (see the module docstring).

    Args:
        observations: ``s_t``, ``(N, obs_dim)``, or ``(N + E, obs_dim)`` with each episode's
            final observation after its steps.
        actions: ``a_t``, ``(N, act_dim)`` (``Box``) or ``(N,)`` integers (``Discrete``).
        lengths: steps per episode, ``(E,)`` (or give ``episode_starts``).
        episode_starts: ``(N,)`` bool, True at each episode's first step.
        next_observations: ``s_{t+1}``, ``(N, obs_dim)``; required with ``N`` observations.
        terminations: ``(N,)`` bool; True only at an episode's last step.
        rewards: the env's rewards ``(N,)``, optional.
        source: how errors name the demos (a file path, a dataset id).

    Attributes:
        obs: float64 ``(N, obs_dim)``, the observation at each step.
        next_obs: float64 ``(N, obs_dim)``, the observation after each step.
        actions: float64 ``(N, act_dim)`` (``Box``) or int64 ``(N,)`` (``Discrete``).
        terminated: ``(N,)`` bool.
        lengths: ``(E,)`` steps per episode.
        episode: ``(N,)`` the episode index of each step.
        rewards: ``(N,)`` or None.
        discrete_actions: whether the actions are integers.
        source: how errors name the demos.

    Example:
        >>> import numpy as np
        >>> d = TransitionDemos(np.arange(5.0)[:, None], np.zeros((3, 1)), lengths=[2, 1])
        >>> d.n_episodes, d.next_obs[:, 0].tolist(), d.obs[:, 0].tolist()
        (2, [1.0, 2.0, 4.0], [0.0, 1.0, 3.0])
    """

    obs: FloatArray
    actions: np.ndarray
    next_obs: FloatArray
    terminated: NDArray[np.bool_]
    lengths: NDArray[np.int64]
    episode: NDArray[np.int64]
    rewards: FloatArray | None
    discrete_actions: bool
    source: str

    def __init__(
        self,
        observations: Any,
        actions: Any,
        *,
        lengths: Any = None,
        episode_starts: Any = None,
        next_observations: Any = None,
        terminations: Any = None,
        rewards: Any = None,
        source: str = "demonstrations",
    ) -> None:
        where = source

        def numeric(x: Any, key: str) -> np.ndarray:
            arr = np.asarray(x)
            if arr.dtype.kind not in "biuf":
                raise InvalidParameterError(
                    f"{where}: key {key!r} must hold numbers, got dtype {arr.dtype}."
                )
            if arr.dtype.kind == "f" and not np.all(np.isfinite(arr)):
                bad = _first_bad(~np.isfinite(arr)) if arr.ndim else 0
                raise InvalidParameterError(
                    f"{where}: key {key!r} holds NaN or inf at index {bad}; remove or fix that "
                    "step (a demo must be a real trajectory)."
                )
            return arr

        obs = numeric(observations, "observations")
        if obs.ndim == 1:
            obs = obs[:, None]
        if obs.ndim != 2:
            raise InvalidParameterError(
                f"{where}: key 'observations' must be (N, obs_dim), got shape {obs.shape}; "
                "flatten each observation."
            )
        act = numeric(actions, "actions")
        if act.ndim not in (1, 2):
            raise InvalidParameterError(
                f"{where}: key 'actions' must be (N, act_dim) or (N,), got shape {act.shape}."
            )
        n = act.shape[0]
        if n == 0:
            raise InvalidParameterError(f"{where}: key 'actions' is empty: no demonstrated steps.")
        discrete = act.ndim == 1 and act.dtype.kind in "biu"
        if lengths is not None and episode_starts is not None:
            raise InvalidParameterError(f"{where}: give 'lengths' or 'episode_starts', not both.")
        if lengths is not None:
            lens = numeric(lengths, "lengths")
            if lens.ndim != 1 or lens.dtype.kind not in "iu":
                raise InvalidParameterError(
                    f"{where}: key 'lengths' must be a 1-D integer array (steps per episode), "
                    f"got dtype {lens.dtype} and shape {lens.shape}."
                )
            if lens.size == 0:
                raise InvalidParameterError(f"{where}: key 'lengths' is empty: no episodes.")
            if np.any(lens < 1):
                i = int(np.flatnonzero(lens < 1)[0])
                raise InvalidParameterError(
                    f"{where}: key 'lengths' index {i}: episode {i} has {int(lens[i])} steps; "
                    "every episode needs at least one step (drop empty episodes)."
                )
            lens = lens.astype(np.int64)
        elif episode_starts is not None:
            st = np.asarray(episode_starts)
            if st.shape != (n,) or st.dtype.kind not in "biu":
                raise InvalidParameterError(
                    f"{where}: key 'episode_starts' must be bool ({n},) (one per action), got "
                    f"dtype {st.dtype} and shape {st.shape}."
                )
            st = st.astype(bool)
            if not st[0]:
                raise InvalidParameterError(
                    f"{where}: key 'episode_starts' index 0 is False; the first step starts an "
                    "episode."
                )
            starts = np.flatnonzero(st)
            lens = np.diff(np.append(starts, n)).astype(np.int64)
        else:
            raise InvalidParameterError(
                f"{where}: needs 'lengths' (steps per episode) or 'episode_starts' (bool per "
                "step) to tell the episodes apart."
            )
        total = int(lens.sum())
        if total != n:
            raise InvalidParameterError(
                f"{where}: 'lengths' sum to {total} steps but key 'actions' has {n} rows."
            )
        e = lens.size
        ends = np.cumsum(lens)
        starts = ends - lens
        if obs.shape[0] == n + e:
            if next_observations is not None:
                raise InvalidParameterError(
                    f"{where}: 'observations' has N + E = {n + e} rows (final observations "
                    "included) and 'next_observations' is given too; give one of the two forms."
                )
            rows = np.concatenate(
                [
                    np.arange(s, s + ln) + i
                    for i, (s, ln) in enumerate(zip(starts, lens, strict=True))
                ]
            )
            s_t, s_tp1 = obs[rows], obs[rows + 1]
        elif obs.shape[0] == n:
            if next_observations is None:
                raise InvalidParameterError(
                    f"{where}: 'observations' has N = {n} rows (one per action) and no "
                    f"'next_observations'; add 'next_observations' ({n}, obs_dim) or store each "
                    f"episode's final observation ({n + e} rows in all)."
                )
            nxt = numeric(next_observations, "next_observations")
            nxt = nxt[:, None] if nxt.ndim == 1 else nxt
            if nxt.shape != obs.shape:
                raise InvalidParameterError(
                    f"{where}: key 'next_observations' has shape {nxt.shape}, 'observations' "
                    f"{obs.shape}; they must match."
                )
            s_t, s_tp1 = obs, nxt
        else:
            raise InvalidParameterError(
                f"{where}: key 'observations' has {obs.shape[0]} rows; with {n} actions in {e} "
                f"episodes it needs {n} (with 'next_observations') or {n + e} (each episode's "
                "final observation included)."
            )
        if terminations is None:
            term = np.zeros(n, dtype=bool)
        else:
            term = np.asarray(terminations)
            if term.shape != (n,) or term.dtype.kind not in "biu":
                raise InvalidParameterError(
                    f"{where}: key 'terminations' must be bool ({n},), got dtype {term.dtype} "
                    f"and shape {term.shape}."
                )
            term = term.astype(bool)
            last = np.zeros(n, dtype=bool)
            last[ends - 1] = True
            if np.any(term & ~last):
                i = int(np.flatnonzero(term & ~last)[0])
                raise InvalidParameterError(
                    f"{where}: key 'terminations' index {i} is True but step {i} is not its "
                    "episode's last; an episode ends at its terminal step (check 'lengths')."
                )
        rew = None
        if rewards is not None:
            rew = numeric(rewards, "rewards").astype(np.float64)
            if rew.shape != (n,):
                raise InvalidParameterError(
                    f"{where}: key 'rewards' must be ({n},), got shape {rew.shape}."
                )
        if discrete:
            acts: np.ndarray = act.astype(np.int64)
        else:
            acts = act.astype(np.float64)
            acts = acts[:, None] if acts.ndim == 1 else acts
        set_ = object.__setattr__
        set_(self, "obs", np.ascontiguousarray(s_t, dtype=np.float64))
        set_(self, "next_obs", np.ascontiguousarray(s_tp1, dtype=np.float64))
        set_(self, "actions", acts)
        set_(self, "terminated", term)
        set_(self, "lengths", lens)
        set_(self, "episode", np.repeat(np.arange(e), lens))
        set_(self, "rewards", rew)
        set_(self, "discrete_actions", bool(discrete))
        set_(self, "source", source)

    # -- shape -------------------------------------------------------------------------------
    def __len__(self) -> int:
        return int(self.obs.shape[0])

    @property
    def n_episodes(self) -> int:
        """Number of episodes ``E``."""
        return int(self.lengths.size)

    @property
    def obs_dim(self) -> int:
        """Observation size."""
        return int(self.obs.shape[1])

    def __repr__(self) -> str:
        return (
            f"TransitionDemos({self.n_episodes} episodes, {len(self)} steps, obs_dim "
            f"{self.obs_dim}, {'discrete' if self.discrete_actions else 'Box'} actions, "
            f"source {self.source!r})"
        )

    def episode_returns(self, gamma: float = 1.0) -> FloatArray:
        """``Σ_t γ^t r_t`` per episode from ``rewards`` (raises if the demos have none)."""
        if self.rewards is None:
            raise InvalidParameterError(
                f"{self.source}: the demos hold no 'rewards'; the expert's return cannot be "
                "read from them. Pass expert_return= to the evaluation or record rewards."
            )
        t = np.arange(len(self)) - np.repeat(np.cumsum(self.lengths) - self.lengths, self.lengths)
        sums = np.bincount(self.episode, self.rewards * gamma**t, minlength=self.n_episodes)
        return np.asarray(sums, dtype=np.float64)

    # -- checks ------------------------------------------------------------------------------
    def check(self, env: Any) -> None:
        """Refuse demos that do not fit ``env``'s spaces (raises :class:`InvalidParameterError`
        naming the source, the key and the first bad index)."""
        from gymnasium import spaces

        where = self.source
        obs_space, act_space = env.observation_space, env.action_space
        if not isinstance(obs_space, spaces.Box):
            raise InvalidParameterError(
                f"{where}: the env's observation space is {obs_space}; AIRL here needs a Box "
                "observation space (flatten it with gymnasium.wrappers.FlattenObservation)."
            )
        d = int(np.prod(obs_space.shape))
        if self.obs_dim != d:
            raise InvalidParameterError(
                f"{where}: key 'observations' has {self.obs_dim} values per row but the env's "
                f"observation space {obs_space} has {d}; were the demos recorded on this env?"
            )
        if isinstance(act_space, spaces.Box):
            a = int(np.prod(act_space.shape))
            if self.discrete_actions:
                raise InvalidParameterError(
                    f"{where}: key 'actions' holds integer (discrete) actions of shape "
                    f"{self.actions.shape}, but the env's action space is {act_space}; the demos "
                    f"need float actions of shape (N, {a})."
                )
            if self.actions.shape[1] != a:
                raise InvalidParameterError(
                    f"{where}: key 'actions' has {self.actions.shape[1]} values per row but the "
                    f"env's action space {act_space} has {a}."
                )
            low = np.asarray(act_space.low, np.float64).reshape(-1)
            high = np.asarray(act_space.high, np.float64).reshape(-1)
            out = (self.actions < low - 1e-6) | (self.actions > high + 1e-6)
            if out.any():
                i = _first_bad(out)
                raise InvalidParameterError(
                    f"{where}: key 'actions' index {i} is {self.actions[i].tolist()}, outside the "
                    f"env's bounds [{low.tolist()}, {high.tolist()}]; clip the demos' actions to "
                    "the action space (the env clips what it executes)."
                )
        elif isinstance(act_space, spaces.Discrete):
            if not self.discrete_actions:
                raise InvalidParameterError(
                    f"{where}: key 'actions' holds float actions of shape {self.actions.shape}, "
                    f"but the env's action space is {act_space}; store integer actions (N,)."
                )
            lo, hi = int(act_space.start), int(act_space.start + act_space.n)
            bad = (self.actions < lo) | (self.actions >= hi)
            if bad.any():
                i = int(np.flatnonzero(bad)[0])
                raise InvalidParameterError(
                    f"{where}: key 'actions' index {i} is {int(self.actions[i])}, not an action "
                    f"of {act_space}."
                )
        else:
            raise InvalidParameterError(
                f"{where}: the env's action space is {act_space}; AIRL here supports Box and "
                "Discrete actions."
            )

    # -- files -------------------------------------------------------------------------------
    @classmethod
    def load(cls, path: str | Path) -> TransitionDemos:
        """Read an ``.npz`` (module docstring); unknown keys are refused with the known ones."""
        p = Path(path)
        data = load_npz(p, "AIRL demonstrations")
        unknown = sorted(set(data) - set(DEMO_KEYS))
        if unknown:
            raise ConfigError(
                f"AIRL demonstrations: {p}: unknown key(s) {unknown}; the known keys are "
                f"{list(DEMO_KEYS)}."
            )
        for key in ("observations", "actions"):
            if key not in data:
                raise ConfigError(f"AIRL demonstrations: {p}: the archive has no {key!r} array.")
        try:
            return cls(**data, source=f"AIRL demonstrations {p}")
        except InvalidParameterError as exc:
            raise ConfigError(str(exc)) from None

    def save(self, path: str | Path) -> Path:
        """Write the ``.npz`` form with ``next_observations`` (``np.savez``, plain arrays)."""
        p = Path(path)
        p = p if p.suffix == ".npz" else p.with_name(p.name + ".npz")
        arrays: dict[str, np.ndarray] = {
            "observations": self.obs,
            "actions": self.actions,
            "next_observations": self.next_obs,
            "lengths": self.lengths,
            "terminations": self.terminated,
        }
        if self.rewards is not None:
            arrays["rewards"] = self.rewards
        np.savez(p, **arrays)  # type: ignore[arg-type]
        return p

    @classmethod
    def from_minari(cls, dataset: Any) -> TransitionDemos:
        """From a Minari dataset: an id (local, ``minari.load_dataset``), a dataset directory
        (the one holding ``data/``) or a loaded ``MinariDataset``. Needs the ``minari`` extra."""
        minari: Any = require_extra("minari", "minari", "TransitionDemos.from_minari")
        label = repr(dataset)
        if isinstance(dataset, (str, os.PathLike)):
            p = Path(dataset)
            if p.is_dir():
                data = p / "data" if (p / "data").is_dir() else p
                try:
                    dataset = minari.MinariDataset(data)
                except Exception as exc:
                    raise ConfigError(
                        f"Minari dataset directory {p}: cannot be read as a dataset ({exc})."
                    ) from None
            else:
                root = os.environ.get("MINARI_DATASETS_PATH", "~/.minari/datasets")
                try:
                    dataset = minari.load_dataset(str(dataset))
                except Exception as exc:
                    raise ConfigError(
                        f"Minari dataset {str(dataset)!r}: not found locally (under "
                        f"MINARI_DATASETS_PATH={root}; {type(exc).__name__}: {exc}). List the "
                        "local ones with `minari list local`, download one with `minari "
                        "download ID`, or pass the dataset's directory."
                    ) from None
        if not hasattr(dataset, "iterate_episodes"):
            raise InvalidParameterError(
                f"from_minari: expected a Minari dataset id, directory or MinariDataset, got "
                f"{label}."
            )
        name = f"Minari dataset {getattr(dataset, 'id', None) or label}"
        obs, acts, lens, term, rew = [], [], [], [], []
        for k, ep in enumerate(dataset.iterate_episodes()):
            o = np.asarray(ep.observations)
            a = np.asarray(ep.actions)
            ep_id = getattr(ep, "id", k)
            if o.dtype.kind not in "biuf" or o.ndim < 1:
                raise InvalidParameterError(
                    f"{name}: episode {ep_id} has observations of dtype {o.dtype} and shape "
                    f"{o.shape}; AIRL needs a Box observation space (flat arrays)."
                )
            if a.shape[0] == 0:
                raise InvalidParameterError(f"{name}: episode {ep_id} has no steps.")
            obs.append(o.reshape(o.shape[0], -1))
            acts.append(a if a.ndim == 1 else a.reshape(a.shape[0], -1))
            lens.append(a.shape[0])
            t = np.asarray(ep.terminations, dtype=bool).reshape(-1)
            term.append(t)
            rew.append(np.asarray(ep.rewards, dtype=np.float64).reshape(-1))
        if not lens:
            raise InvalidParameterError(f"{name}: the dataset has no episodes.")
        return cls(
            np.concatenate(obs),
            np.concatenate(acts),
            lengths=np.asarray(lens, dtype=np.int64),
            terminations=np.concatenate(term),
            rewards=np.concatenate(rew),
            source=name,
        )
