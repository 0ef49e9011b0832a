"""The tabular engine's view of an env: CSR transitions, sampling CDFs and precomputed rewards.

:class:`TabularModel` holds the arrays the Q-learning kernels read: the CSR structure of
``P(s'|s,a)`` (row ``s·A + a``), the cumulative probabilities within each row, the terminal mask,
the initial distribution as a CDF, the env's own reward ``R(s,a,s')`` per CSR entry and the time
limit of the Gymnasium env. Sampling is inverse-CDF: ``s' = indices[j*]`` with ``j*`` the first
entry of the row whose cumulative probability exceeds ``u ~ U[0, 1)`` (the last entry of a row is
exactly 1, so one always exists). This is how Gymnasium's toy-text envs sample too
(``categorical_sample``), from the same ``P``.

:func:`tabulate_reward` evaluates a variant's :class:`rl.Reward <rewardlab.Reward>` **once** on a
:class:`~rewardlab.transition.Transition` batch holding every CSR entry
(``obs = s, action = a, next_obs = s', env_reward = R(s,a,s'), terminated = terminal[s']``,
``truncated = False``, ``t = 0``, empty info). This equals what ``rl.wrap`` computes on every real
step for terms that depend on ``(s, a, s', env_reward, terminated)`` only — on truncated steps too,
because potential-based shaping uses the real ``Φ(s')`` there, as in the batch. Terms that read
``t``, ``truncated``, ``info`` or the previous action, non-Markovian terms and time-dependent
potentials cannot be tabulated this way and are refused with an error naming the term.

Example:
    >>> import gymnasium as gym, numpy as np, rewardlab as rl
    >>> from rewardlab.study import EnvSpec
    >>> model = TabularModel.from_env_spec(
    ...     EnvSpec(id="FrozenLake-v1", kwargs={"map_name": "4x4", "is_slippery": False}), 0.9)
    >>> model.n_states, model.n_actions, model.time_limit
    (16, 4, 100)
    >>> nxt = model.indices[model.sample_entries(np.array([14]), np.array([2]), np.array([0.5]))]
    >>> nxt.tolist(), bool(model.terminal[15])   # right of state 14 is the goal
    ([15], True)
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np

from rewardlab.errors import (
    EnvInterfaceError,
    InvalidParameterError,
    NonFiniteRewardError,
    NonFiniteRewardWarning,
)
from rewardlab.reward import Reward
from rewardlab.shaping.potential_shaping import PotentialShaping
from rewardlab.terms.base import Term
from rewardlab.transition import InfoView, Transition

__all__ = ["RewardTable", "TabularModel", "env_time_limit", "tabulate_reward"]

_SUGGEST = (
    "Use trainer 'sb3' (or your own trainer), which steps the env through rl.wrap, for this reward."
)


def env_time_limit(env: Any) -> int | None:
    """The step limit an env enforces: the smallest ``TimeLimit`` in its wrapper chain (or None)."""
    limits = []
    e = env
    while e is not None:
        if isinstance(e, gym.wrappers.TimeLimit):
            limits.append(int(e._max_episode_steps))
        e = getattr(e, "env", None)
    return min(limits) if limits else None


@dataclass(frozen=True)
class TabularModel:
    """Arrays of a tabular env for the Q-learning kernels (see the module docstring).

    Attributes:
        n_states: ``S``.
        n_actions: ``A``.
        indptr: CSR row pointers, int64 ``(S·A + 1,)``.
        indices: next state of every entry, int64 ``(E,)``.
        cdf: cumulative probability within its row of every entry, float64 ``(E,)``.
        terminal: bool ``(S,)``.
        init_states: the states with positive initial probability, int64.
        init_cdf: their cumulative probabilities (last exactly 1).
        env_reward: the env's own reward ``R(s,a,s')`` of every entry, float64 ``(E,)``.
        entry_states: ``s`` of every entry; ``entry_actions``: ``a`` of every entry.
        time_limit: episode step limit (0 = none).
        label: the env's name, for messages.
    """

    n_states: int
    n_actions: int
    indptr: np.ndarray
    indices: np.ndarray
    cdf: np.ndarray
    terminal: np.ndarray
    init_states: np.ndarray
    init_cdf: np.ndarray
    env_reward: np.ndarray
    entry_states: np.ndarray
    entry_actions: np.ndarray
    time_limit: int
    label: str

    @classmethod
    def from_mdp(cls, mdp: Any, time_limit: int | None, label: str = "mdp") -> TabularModel:
        """Build from a :class:`rewardlab.mdp.TabularMDP` and the env's time limit."""
        p = mdp.transitions
        indptr = np.asarray(p.indptr, dtype=np.int64)
        lengths = np.diff(indptr)
        cdf = np.array(p.data, dtype=np.float64)
        pos = np.arange(cdf.size, dtype=np.int64) - np.repeat(indptr[:-1], lengths)
        for k in range(1, int(lengths.max(initial=1))):  # running sum within each row
            idx = np.flatnonzero(pos == k)
            cdf[idx] += cdf[idx - 1]
        cdf[indptr[1:] - 1] = 1.0
        init = np.asarray(mdp.initial, dtype=np.float64)
        init_states = np.flatnonzero(init > 0).astype(np.int64)
        init_cdf = np.cumsum(init[init_states])
        init_cdf[-1] = 1.0
        rows = np.repeat(np.arange(indptr.size - 1, dtype=np.int64), lengths)
        if time_limit is not None and (
            isinstance(time_limit, bool) or not isinstance(time_limit, int) or time_limit < 1
        ):
            raise InvalidParameterError(
                f"{label}: the time limit must be a positive int or None, got {time_limit!r}."
            )
        return cls(
            n_states=int(mdp.n_states),
            n_actions=int(mdp.n_actions),
            indptr=indptr,
            indices=np.asarray(p.indices, dtype=np.int64),
            cdf=cdf,
            terminal=np.asarray(mdp.terminal, dtype=np.bool_).copy(),
            init_states=init_states,
            init_cdf=init_cdf,
            env_reward=np.asarray(mdp.transition_reward, dtype=np.float64).copy(),
            entry_states=rows // int(mdp.n_actions),
            entry_actions=rows % int(mdp.n_actions),
            time_limit=0 if time_limit is None else int(time_limit),
            label=label,
        )

    @classmethod
    def from_env_spec(cls, spec: Any, gamma: float, name: str | None = None) -> TabularModel:
        """Build from a study :class:`~rewardlab.study.EnvSpec` (``spec.tabular(gamma)``).

        Checks that observations and actions are ``Discrete`` indices ``0..n-1`` matching the
        model, since the reward terms receive state indices as observations.
        """
        label = spec.label if name is None else f"env variant {name!r} ({spec.label})"
        env = spec.make()
        try:
            spaces = (("observation", env.observation_space), ("action", env.action_space))
            for what, space in spaces:
                if not isinstance(space, gym.spaces.Discrete) or int(space.start) != 0:
                    raise EnvInterfaceError(
                        f"{label}: the tabular engine needs a Discrete {what} space starting at 0 "
                        f"(state/action indices), got {space}. {_SUGGEST}"
                    )
            mdp = spec.tabular(gamma=gamma)
            for (what, space), n in zip(spaces, (mdp.n_states, mdp.n_actions), strict=True):
                if int(space.n) != n:
                    raise EnvInterfaceError(
                        f"{label}: the {what} space has {int(space.n)} values but the tabular "
                        f"model has {n}; they must agree."
                    )
            return cls.from_mdp(mdp, env_time_limit(env), label)
        finally:
            env.close()

    @property
    def n_entries(self) -> int:
        """Number of CSR entries ``E``."""
        return int(self.indices.size)

    def check_same_spaces(self, other: TabularModel) -> None:
        """Raise unless ``other`` has the same numbers of states and actions."""
        if (other.n_states, other.n_actions) != (self.n_states, self.n_actions):
            raise EnvInterfaceError(
                f"{other.label} has {other.n_states} states and {other.n_actions} actions, but the "
                f"training env {self.label} has {self.n_states} and {self.n_actions}; a Q-table "
                "can be evaluated only on envs with the same state and action spaces. Use env "
                "variants of the same size (e.g. FrozenLake maps of the same shape)."
            )

    def sample_entries(self, states: np.ndarray, actions: np.ndarray, u: np.ndarray) -> np.ndarray:
        """CSR entry of ``s' ~ P(·|s, a)`` for each ``(s, a, u)``: the first ``j`` with ``cdf > u``.

        A vectorized binary search within each row (rows are short; the result is the same as a
        linear scan because the CDF increases strictly within a row).
        """
        rows = states * self.n_actions + actions
        lo = self.indptr[rows]
        hi = self.indptr[rows + 1] - 1
        cdf = self.cdf
        while True:
            active = lo < hi
            if not active.any():
                return lo
            mid = (lo + hi) // 2
            right = active & (cdf[mid] <= u)
            lo = np.where(right, mid + 1, lo)
            hi = np.where(active & ~right, mid, hi)

    def sample_initial(self, u: np.ndarray) -> np.ndarray:
        """``s_0 ~ initial`` for each ``u`` (inverse CDF)."""
        j = np.searchsorted(self.init_cdf, u, side="right")
        return self.init_states[np.minimum(j, self.init_states.size - 1)]


@dataclass(frozen=True)
class RewardTable:
    """A variant's reward on every CSR entry of one model.

    Attributes:
        names: the term names (the reward's order).
        raw: ``Σ w_i·term_i`` per entry (what ``info["reward_raw"]`` reports), float64 ``(E,)``.
        total: ``raw`` clipped by the variant's clip: what the learner receives.
        terms: unweighted term values, float64 ``(K, E)``.
    """

    names: tuple[str, ...]
    raw: np.ndarray
    total: np.ndarray
    terms: np.ndarray


_WATCHED = ("t", "truncated", "infos", "prev_action")
_SLOTS: dict[str, Any] = {name: vars(Transition)[name] for name in _WATCHED}


def _watched(name: str) -> Any:
    """A property over ``Transition``'s slot ``name`` that records each read in ``self.reads``."""
    slot = _SLOTS[name]

    def get(self: Any) -> Any:
        self.reads.add(name)
        return slot.__get__(self, type(self))

    def put(self: Any, value: Any) -> None:
        slot.__set__(self, value)

    return property(get, put)


class _ProbeTransition(Transition):
    """A Transition that records which per-step attributes the terms read."""

    __slots__ = ("reads",)
    reads: set[str]
    t = _watched("t")
    truncated = _watched("truncated")
    infos = _watched("infos")
    prev_action = _watched("prev_action")


_READ_WHY = {
    "t": "reads the episode step t",
    "truncated": "reads the truncation flag",
    "infos": "reads the env's info",
    "prev_action": "reads the previous action",
}


def _refuse(where: str, name: str, term: Term, why: str) -> EnvInterfaceError:
    return EnvInterfaceError(
        f"{where}: term {name!r} ({type(term).__name__}) {why}; the tabular Q-learning engine "
        "precomputes the reward of every transition (s, a, s') once, which is exact only for terms "
        f"of (s, a, s', env reward, terminated). {_SUGGEST}"
    )


def tabulate_reward(
    reward: Reward, model: TabularModel, clip: tuple[float, float] | None, where: str
) -> RewardTable:
    """Evaluate ``reward`` on every CSR entry of ``model`` (see the module docstring).

    Entries out of terminal states are never simulated and get 0. Non-finite values follow the
    reward's ``on_nonfinite`` policy, as in the wrappers' pipeline.
    """
    for name, term in reward.items():
        if not getattr(term, "markovian", True):
            raise _refuse(where, name, term, "is non-Markovian (it depends on the previous action)")
        if isinstance(term, PotentialShaping) and getattr(term.potential, "time_dependent", False):
            raise _refuse(where, name, term, "uses a time-dependent potential Φ(s, t)")
    e = model.n_entries
    s, a, s2 = model.entry_states, model.entry_actions, model.indices
    tr = _ProbeTransition(
        obs=s.copy(),
        action=a.copy(),
        next_obs=s2.copy(),
        env_reward=model.env_reward.copy(),
        terminated=model.terminal[s2].copy(),
        truncated=np.zeros(e, dtype=bool),
        infos=InfoView({}, "vector", e),
        t=np.zeros(e, dtype=np.int64),
        prev_action=None,
        valid=np.ones(e, dtype=bool),
    )
    tr.reads = set()

    def compute(name: str, term: Term, batch: Transition) -> np.ndarray:
        tr.reads = set()
        value = np.asarray(term(batch), dtype=np.float64)
        reads = tr.reads - ({"t"} if isinstance(term, PotentialShaping) else set())
        if reads:
            raise _refuse(where, name, term, " and ".join(_READ_WHY[r] for r in sorted(reads)))
        return value

    raw, matrix = reward.evaluate_matrix(tr, compute)
    live = ~model.terminal[s]
    matrix = np.where(live[None, :], matrix, 0.0)
    finite = np.isfinite(matrix)
    if not finite.all():
        k, j = (int(x) for x in np.argwhere(~finite)[0])
        msg = (
            f"{where}: term {reward.names[k]!r} is {float(matrix[k, j])!r} on the transition "
            f"(s={int(s[j])}, a={int(a[j])}, s'={int(s2[j])}) of {model.label}"
        )
        if reward.on_nonfinite == "raise":
            raise NonFiniteRewardError(
                f"{msg}. Fix the term, or build the Reward with on_nonfinite='warn' or 'zero'."
            )
        if reward.on_nonfinite == "warn":
            warnings.warn(f"{msg}; replaced by 0.", NonFiniteRewardWarning, stacklevel=2)
        matrix = np.where(finite, matrix, 0.0)
    wvec = np.array([reward.weights[k] for k in reward.names])
    raw = np.where(live, np.dot(wvec, matrix), 0.0)
    total = raw if clip is None else np.minimum(np.maximum(raw, clip[0]), clip[1])
    return RewardTable(tuple(reward.names), raw, total, np.ascontiguousarray(matrix))


def greedy_rollout(
    model: TabularModel, policy: Any, rewards: np.ndarray, rng: np.random.Generator
) -> dict[str, list[Any]]:
    """One episode of the deterministic ``policy`` (``(S,)`` actions) in ``model``.

    Records, after each step, the state reached, the training reward ``rewards[e]`` of the
    transition taken (``e`` indexes the CSR entries) and the env's own reward — the input of the
    loops detector (:func:`rewardlab.detect.loops`). Stops at a terminal state or at the model's
    time limit (at most 10,000 steps without one). Successors and the initial state are drawn by
    inverse CDF from ``rng``.
    """
    pol = np.asarray(policy, dtype=np.int64)
    u0 = rng.random()
    s = int(
        model.init_states[
            min(int(np.searchsorted(model.init_cdf, u0, side="right")), model.init_states.size - 1)
        ]
    )
    out: dict[str, list[Any]] = {"states": [], "rewards": [], "true_rewards": []}
    for _ in range(model.time_limit or 10_000):
        row = s * model.n_actions + int(pol[s])
        lo, hi = int(model.indptr[row]), int(model.indptr[row + 1])
        k = int(np.searchsorted(model.cdf[lo:hi], rng.random(), side="right"))
        e = lo + min(k, hi - lo - 1)
        s = int(model.indices[e])
        out["states"].append(s)
        out["rewards"].append(float(rewards[e]))
        out["true_rewards"].append(float(model.env_reward[e]))
        if model.terminal[s]:
            break
    return out
