"""Expert demonstrations for IRL: (state, action) trajectories and their empirical occupancy.

A trajectory is ``states`` ``(T+1,)`` (the final state included, recommended) or ``(T,)`` and
``actions`` ``(T,)``, integer state and action indices of a tabular MDP. Sources:

* arrays: :class:`Demonstrations` ``(states=[...], actions=[...])``;
* ``.npz`` files (:meth:`Demonstrations.load`, read with ``allow_pickle=False``, never a pickle):
  either flat ``states``, ``actions`` and ``lengths`` (actions per trajectory; ``states`` holds
  ``sum(lengths)`` entries, or ``sum(lengths) + N`` with each final state), or 2-D ``states``
  ``(N, T)`` / ``(N, T+1)`` and ``actions`` ``(N, T)`` for equal lengths;
* rolling out a policy on the MDP (:func:`rollouts`);
* Minari datasets with discrete observations (:meth:`Demonstrations.from_minari`, extra
  ``minari``).

Every malformed input fails with a message naming the trajectory and the index.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rewardlab.errors import ConfigError, InvalidParameterError, require_extra
from rewardlab.files import load_npz
from rewardlab.mdp.tabular import TabularMDP

__all__ = ["Demonstrations", "ExpertOccupancy", "rollouts"]

IntArray = NDArray[np.int64]
FloatArray = NDArray[np.float64]


def _int_array(x: Any, where: str) -> IntArray:
    arr = np.asarray(x)
    if arr.ndim != 1:
        raise InvalidParameterError(f"{where} must be a 1-D array, got shape {arr.shape}.")
    if arr.size and not np.issubdtype(arr.dtype, np.integer):
        if not np.issubdtype(arr.dtype, np.floating):
            raise InvalidParameterError(
                f"{where} must hold integer indices, got dtype {arr.dtype}."
            )
        bad = np.flatnonzero(~np.isfinite(arr) | (arr != np.round(arr)))
        if bad.size:
            raise InvalidParameterError(
                f"{where}: index {int(bad[0])} holds {float(arr[bad[0]])!r}, not an integer."
            )
    return arr.astype(np.int64)


@dataclass(frozen=True)
class ExpertOccupancy:
    """The empirical discounted occupancy of demonstrations (what MaxEnt IRL matches).

    Attributes:
        state: ``D_E(s) = Σ_{t<H} γ^t D_E[t](s)``, ``(S,)``.
        state_action: ``Σ_{t<H} γ^t D_E[t](s, a)``, ``(S, A)``.
        per_step: ``D_E[t](s)`` for ``t ≤ H`` (``(H+1, S)``; infinite horizon: up to the longest
            trajectory; ``nan`` where no trajectory is observed).
        per_step_state_action: ``D_E[t](s, a)`` for ``t < H``, ``(H, S, A)`` (a trajectory
            resting in a terminal state counts with uniform actions); the causal likelihood of
            :func:`rewardlab.irl.maxent` is a sum over it.
        arrival: ``Σ_t γ^t P_E(enter terminal s by the transition at step t)``, ``(S,)`` (0 at
            non-terminal states): IRL learns the reward for entering a terminal state from it.
        initial: the empirical start distribution ``D_E[0]``.
        n_trajectories: number of trajectories.
    """

    state: FloatArray
    state_action: FloatArray
    per_step: FloatArray
    per_step_state_action: FloatArray
    arrival: FloatArray
    initial: FloatArray
    n_trajectories: int


@dataclass(frozen=True, init=False)
class Demonstrations:
    """Trajectories of integer states and actions.

    Args:
        states: one array per trajectory, ``(T+1,)`` (with the final state) or ``(T,)``.
        actions: one array per trajectory, ``(T,)``, ``T >= 1``.

    Example:
        >>> demos = Demonstrations(states=[[0, 1, 2], [0, 2]], actions=[[1, 1], [0]])
        >>> len(demos), demos.lengths.tolist(), demos.n_steps
        (2, [2, 1], 3)
        >>> Demonstrations(states=[[0, 1, 2, 3]], actions=[[1]])  # doctest: +ELLIPSIS
        Traceback (most recent call last):
        ...
        rewardlab.errors.InvalidParameterError: demonstrations: trajectory 0 has 4 states for 1 ...
    """

    states: tuple[IntArray, ...]
    actions: tuple[IntArray, ...]

    def __init__(
        self, states: Sequence[ArrayLike], actions: Sequence[ArrayLike], *, source: str = ""
    ) -> None:
        where = source or "demonstrations"
        if isinstance(states, np.ndarray) and states.ndim == 2:
            states = list(states)
        if isinstance(actions, np.ndarray) and actions.ndim == 2:
            actions = list(actions)
        if len(states) != len(actions):
            raise InvalidParameterError(
                f"{where}: {len(states)} state sequences but {len(actions)} action sequences; "
                "pass one of each per trajectory."
            )
        if len(states) == 0:
            raise InvalidParameterError(f"{where}: no trajectories; pass at least one.")
        ss: list[IntArray] = []
        aa: list[IntArray] = []
        for i, (s, a) in enumerate(zip(states, actions, strict=True)):
            s_arr = _int_array(s, f"{where}: trajectory {i} states")
            a_arr = _int_array(a, f"{where}: trajectory {i} actions")
            if a_arr.size == 0:
                raise InvalidParameterError(
                    f"{where}: trajectory {i} is empty (0 actions); every trajectory needs at "
                    "least one (state, action) step."
                )
            if s_arr.size not in (a_arr.size, a_arr.size + 1):
                raise InvalidParameterError(
                    f"{where}: trajectory {i} has {s_arr.size} states for {a_arr.size} actions; "
                    "a trajectory of T actions needs T states (s_0..s_{T-1}) or T+1 (with the "
                    "final state)."
                )
            for arr, name in ((s_arr, "state"), (a_arr, "action")):
                neg = np.flatnonzero(arr < 0)
                if neg.size:
                    raise InvalidParameterError(
                        f"{where}: trajectory {i}, step {int(neg[0])}: {name} {int(arr[neg[0]])} "
                        "is negative; states and actions are indices >= 0."
                    )
            s_arr.flags.writeable = False
            a_arr.flags.writeable = False
            ss.append(s_arr)
            aa.append(a_arr)
        object.__setattr__(self, "states", tuple(ss))
        object.__setattr__(self, "actions", tuple(aa))
        object.__setattr__(self, "_where", where)  # named in later errors (not a field)

    # ------------------------------------------------------------------------------------------
    def __len__(self) -> int:
        return len(self.actions)

    @property
    def lengths(self) -> IntArray:
        """Number of actions of each trajectory, ``(N,)``."""
        return np.array([a.size for a in self.actions], dtype=np.int64)

    @property
    def n_steps(self) -> int:
        """Total number of (state, action) steps."""
        return int(self.lengths.sum())

    def __repr__(self) -> str:
        return f"Demonstrations(n_trajectories={len(self)}, n_steps={self.n_steps})"

    # ------------------------------------------------------------------------------------------
    def check(self, mdp: TabularMDP, where: str | None = None) -> None:
        """Check the trajectories against ``mdp``; raise naming the trajectory and step.

        ``where`` prefixes the messages (default: the file they were loaded from, or
        ``"demonstrations"``).

        Checked: states in ``[0, S)``, actions in ``[0, A)``, no step taken from a terminal state,
        and every observed transition ``s_t, a_t → s_{t+1}`` possible (``P > 0``).
        """
        where = where or str(getattr(self, "_where", "demonstrations"))
        n_s, n_a = mdp.n_states, mdp.n_actions
        p = mdp.transitions
        for i, (s, a) in enumerate(zip(self.states, self.actions, strict=True)):
            bad = np.flatnonzero(s >= n_s)
            if bad.size:
                raise InvalidParameterError(
                    f"{where}: trajectory {i}, step {int(bad[0])}: state {int(s[bad[0]])} is out "
                    f"of range [0, {n_s}) for this MDP."
                )
            bad = np.flatnonzero(a >= n_a)
            if bad.size:
                raise InvalidParameterError(
                    f"{where}: trajectory {i}, step {int(bad[0])}: action {int(a[bad[0]])} is out "
                    f"of range [0, {n_a}) for this MDP."
                )
            acting = s[: a.size]
            term = np.flatnonzero(mdp.terminal[acting])
            if term.size:
                raise InvalidParameterError(
                    f"{where}: trajectory {i}, step {int(term[0])}: state {int(acting[term[0]])} "
                    "is terminal, but the trajectory takes an action there; cut each trajectory "
                    "at its first terminal state (keep that state as the final state)."
                )
            n_tr = min(a.size, s.size - 1)
            if n_tr > 0:
                rows = acting[:n_tr] * n_a + a[:n_tr]
                nxt = s[1 : n_tr + 1]
                prob = np.asarray(p[rows, nxt]).ravel()
                zero = np.flatnonzero(prob <= 0)
                if zero.size:
                    t = int(zero[0])
                    raise InvalidParameterError(
                        f"{where}: trajectory {i}, step {t}: the transition state {int(acting[t])}"
                        f" --action {int(a[t])}--> state {int(nxt[t])} has probability 0 in the "
                        "MDP; the demonstrations do not come from this MDP (check the state "
                        "numbering)."
                    )

    def occupancy(
        self, mdp: TabularMDP, horizon: int | None, *, where: str | None = None
    ) -> ExpertOccupancy:
        """Empirical discounted occupancy ``Σ_{t<H} γ^t D_E[t]`` (γ = ``mdp.gamma``).

        ``D_E[t]`` is the fraction of trajectories in each state at step ``t`` among those still
        observed at ``t``. A trajectory whose final state is terminal stays there (terminal
        states are absorbing); one that stops in a non-terminal state (truncated, e.g. by a time
        limit) leaves the estimate after its last observed step. Truncation by a time limit does
        not depend on the state, so the per-step estimates stay unbiased.

        A finite horizon needs every step ``t < H`` observed in at least one trajectory. With
        ``horizon=None`` the sum runs to the longest trajectory ``T``: the discounted mass after
        it (at most ``γ^T/(1−γ)``) is unknown and left out, so use trajectories long enough that
        ``γ^T`` is negligible. Entries at terminal states are never matched by IRL (no reward is
        collected there).
        """
        self.check(mdp, where)
        n_s, n_a, g = mdp.n_states, mdp.n_actions, mdp.gamma
        h = int(max(a.size for a in self.actions)) if horizon is None else int(horizon)
        d_state = np.zeros((h + 1, n_s))
        n_state = np.zeros(h + 1)
        d_sa = np.zeros((h, n_s, n_a))
        n_sa = np.zeros(h)
        arrive = np.zeros((h, n_s))
        for s, a in zip(self.states, self.actions, strict=True):
            k = min(s.size, h + 1)
            d_state[np.arange(k), s[:k]] += 1.0
            n_state[:k] += 1.0
            m = min(a.size, h)
            d_sa[np.arange(m), s[:m], a[:m]] += 1.0
            n_sa[:m] += 1.0
            last = int(s[-1])
            if mdp.terminal[last]:
                if k < h + 1:
                    d_state[k:, last] += 1.0
                    n_state[k:] += 1.0
                first = s.size - 1  # the step at which the terminal state is reached
                if first - 1 < h:
                    arrive[first - 1, last] += 1.0  # entered by the transition at step first-1
                if first < h:
                    d_sa[first:, last, :] += 1.0 / n_a
                    n_sa[first:] += 1.0
        missing = np.flatnonzero(n_sa[:h] == 0)
        if missing.size:
            longest = int(max(a.size for a in self.actions))
            raise InvalidParameterError(
                f"{where}: no trajectory has an action at step {int(missing[0])} (the longest "
                f"has {longest} actions) but horizon={h}; pass horizon <= {longest}, or "
                "trajectories that reach the horizon or end in a terminal state."
            )
        d_sa /= n_sa[:, None, None]
        arrive /= n_sa[:, None]
        seen = n_state > 0
        d_state[seen] /= n_state[seen, None]
        d_state[~seen] = np.nan
        disc = g ** np.arange(h, dtype=np.float64)
        sa = np.einsum("t,tsa->sa", disc, d_sa)
        initial = np.bincount([int(s[0]) for s in self.states], minlength=n_s) / len(self)
        return ExpertOccupancy(
            state=sa.sum(axis=1),
            state_action=sa,
            per_step=d_state,
            per_step_state_action=d_sa,
            arrival=disc @ arrive,
            initial=initial.astype(np.float64),
            n_trajectories=len(self),
        )

    # ------------------------------------------------------------------------------------------
    @classmethod
    def from_arrays(
        cls,
        states: ArrayLike,
        actions: ArrayLike,
        lengths: ArrayLike | None = None,
        *,
        source: str = "demonstrations",
    ) -> Demonstrations:
        """From flat arrays and ``lengths`` (actions per trajectory) or 2-D equal-length arrays.

        Example:
            >>> d = Demonstrations.from_arrays([0, 1, 2, 0, 2], [1, 1, 0], lengths=[2, 1])
            >>> [s.tolist() for s in d.states], [a.tolist() for a in d.actions]
            ([[0, 1, 2], [0, 2]], [[1, 1], [0]])
        """
        s = np.asarray(states)
        a = np.asarray(actions)
        if lengths is None:
            if s.ndim == 2 and a.ndim == 2:
                if s.shape[0] != a.shape[0]:
                    raise InvalidParameterError(
                        f"{source}: states has {s.shape[0]} rows (trajectories) but actions has "
                        f"{a.shape[0]}."
                    )
                return cls(list(s), list(a), source=source)
            if s.ndim == 1 and a.ndim == 1:
                return cls([s], [a], source=source)
            raise InvalidParameterError(
                f"{source}: without lengths, states and actions must both be 1-D (one "
                f"trajectory) or 2-D (N, T) (equal lengths); got shapes {s.shape} and {a.shape}."
            )
        n = _int_array(lengths, f"{source}: lengths")
        if s.ndim != 1 or a.ndim != 1:
            raise InvalidParameterError(
                f"{source}: with lengths, states and actions must be flat 1-D arrays of the "
                f"concatenated trajectories; got shapes {s.shape} and {a.shape}."
            )
        bad = np.flatnonzero(n <= 0)
        if bad.size:
            raise InvalidParameterError(
                f"{source}: trajectory {int(bad[0])} is empty (lengths[{int(bad[0])}] = "
                f"{int(n[bad[0]])}); every trajectory needs at least one action."
            )
        total = int(n.sum())
        if a.size != total:
            raise InvalidParameterError(
                f"{source}: lengths sum to {total} actions but actions holds {a.size}; lengths[i] "
                "is the number of actions of trajectory i."
            )
        if s.size == total:
            extra = 0
        elif s.size == total + n.size:
            extra = 1
        else:
            raise InvalidParameterError(
                f"{source}: states holds {s.size} entries; with lengths summing to {total} over "
                f"{n.size} trajectories it must hold {total} (no final states) or "
                f"{total + n.size} (each trajectory's final state included)."
            )
        a_split = np.split(a, np.cumsum(n)[:-1])
        s_split = np.split(s, np.cumsum(n + extra)[:-1])
        return cls(s_split, a_split, source=source)

    @classmethod
    def load(cls, path: str | Path) -> Demonstrations:
        """Read a ``.npz`` file; see the module doc for its keys.

        Read by :func:`rewardlab.files.load_npz`: never unpickled (``allow_pickle=False``), its
        headers checked (numeric dtypes, bounded shapes, not truncated, finite) before reading.
        """
        p = Path(path)
        if not p.is_file():
            raise ConfigError(f"demonstrations file {str(p)!r} does not exist.")
        arrays = load_npz(p, "demonstrations")
        missing = [k for k in ("states", "actions") if k not in arrays]
        if missing:
            raise ConfigError(
                f"{p}: missing key(s) {missing}; found {sorted(arrays)}. Expected 'states', "
                "'actions' and, for trajectories of different lengths, 'lengths'."
            )
        return cls.from_arrays(
            arrays["states"], arrays["actions"], arrays.get("lengths"), source=str(p)
        )

    def save(self, path: str | Path) -> Path:
        """Write flat ``states``, ``actions`` and ``lengths`` to a ``.npz`` file; returns the path.

        Trajectories are stored either all with their final states or all without (when some
        trajectory lacks it, the final states of the others are dropped).
        """
        with_final = all(
            s.size == a.size + 1 for s, a in zip(self.states, self.actions, strict=True)
        )
        states = [
            s if with_final else s[: a.size] for s, a in zip(self.states, self.actions, strict=True)
        ]
        p = Path(path)
        np.savez(
            p,
            states=np.concatenate(states),
            actions=np.concatenate(self.actions),
            lengths=self.lengths,
        )
        return p if p.suffix == ".npz" else p.with_name(p.name + ".npz")

    @classmethod
    def from_minari(
        cls,
        dataset: Any,
        *,
        index: Callable[[Any], Any] | None = None,
        episode_indices: Iterable[int] | None = None,
    ) -> Demonstrations:
        """From a Minari dataset (an id to ``minari.load_dataset`` or a loaded dataset).

        Each episode's ``observations`` (``T+1``) become the states and its ``actions`` (``T``)
        the actions. Observations must be integer state indices (a ``Discrete`` space), or
        ``index`` maps an episode's observation array to them. Needs the ``minari`` extra when
        ``dataset`` is an id.
        """
        if isinstance(dataset, str):
            minari: Any = require_extra("minari", "minari", "Demonstrations.from_minari")
            dataset = minari.load_dataset(dataset)
        if not hasattr(dataset, "iterate_episodes"):
            raise InvalidParameterError(
                f"from_minari: expected a Minari dataset id or a MinariDataset, got {dataset!r}."
            )
        ids = None if episode_indices is None else list(episode_indices)
        states: list[IntArray] = []
        actions: list[IntArray] = []
        for k, ep in enumerate(dataset.iterate_episodes(ids)):
            obs = ep.observations if index is None else index(ep.observations)
            o = np.asarray(obs)
            act = np.asarray(ep.actions)
            label = getattr(ep, "id", k)
            if o.ndim != 1 or not np.issubdtype(o.dtype, np.integer):
                raise InvalidParameterError(
                    f"from_minari: episode {label} has observations of dtype {o.dtype} and shape "
                    f"{o.shape}, not integer state indices; use a dataset with a Discrete "
                    "observation space or pass index=fn mapping observations to states."
                )
            if act.ndim != 1 or not np.issubdtype(act.dtype, np.integer):
                raise InvalidParameterError(
                    f"from_minari: episode {label} has actions of dtype {act.dtype} and shape "
                    f"{act.shape}; IRL on tabular MDPs needs Discrete actions."
                )
            states.append(o.astype(np.int64))
            actions.append(act.astype(np.int64))
        if not states:
            raise InvalidParameterError("from_minari: the dataset has no episodes.")
        return cls(states, actions, source="minari dataset")


def rollouts(
    mdp: TabularMDP,
    policy: ArrayLike,
    n_trajectories: int,
    *,
    horizon: int,
    seed: int | np.random.Generator,
    initial: ArrayLike | None = None,
) -> Demonstrations:
    """Sample trajectories of ``policy`` on ``mdp`` (all at once, vectorized over trajectories).

    ``policy`` is ``(S,)`` action indices, an ``(S, A)`` table or an ``(H, S, A)`` time-indexed
    table (e.g. the ``π`` of :func:`rewardlab.irl.soft_value_iteration`). Each trajectory runs
    ``horizon`` steps or until it enters a terminal state; its final state is included.

    Example:
        >>> import rewardlab as rl
        >>> mdp = rl.mdp.gridworld(["S.G"], gamma=0.9)
        >>> demos = rollouts(mdp, [2, 2, 2], 3, horizon=5, seed=0)   # always "right"
        >>> [s.tolist() for s in demos.states]
        [[0, 1, 2], [0, 1, 2], [0, 1, 2]]
    """
    from rewardlab.irl.forward import policy_table

    if isinstance(n_trajectories, bool) or not isinstance(n_trajectories, (int, np.integer)):
        raise InvalidParameterError(
            f"rollouts: n_trajectories must be an int, got {n_trajectories!r}."
        )
    if n_trajectories < 1 or isinstance(horizon, bool) or int(horizon) < 1:
        raise InvalidParameterError(
            f"rollouts: n_trajectories and horizon must be >= 1, got {n_trajectories} and "
            f"{horizon!r}."
        )
    rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)
    pi = policy_table(mdp, policy, "rollouts")
    h = int(horizon)
    if pi.ndim == 3 and pi.shape[0] < h:
        raise InvalidParameterError(
            f"rollouts: the policy has {pi.shape[0]} steps but horizon={h}."
        )
    mu = np.asarray(mdp.initial if initial is None else initial, dtype=np.float64)
    n = int(n_trajectories)
    s = rng.choice(mdp.n_states, size=n, p=mu / mu.sum())
    states = np.zeros((h + 1, n), dtype=np.int64)
    actions = np.zeros((h, n), dtype=np.int64)
    length = np.full(n, h, dtype=np.int64)
    alive = ~mdp.terminal[s]
    length[~alive] = 0
    states[0] = s
    for t in range(h):
        if not alive.any():
            break
        table = pi[t] if pi.ndim == 3 else pi
        cdf = np.cumsum(table[s], axis=1)
        u = rng.random(n)[:, None]
        a = np.minimum((u >= cdf).sum(axis=1), mdp.n_actions - 1)
        s_next = mdp.sample_next(s, a, rng)
        s_next = np.where(alive, s_next, s)
        actions[t] = a
        states[t + 1] = s_next
        ended = alive & mdp.terminal[s_next]
        length[ended] = t + 1
        alive &= ~ended
        s = s_next
    keep = np.flatnonzero(length > 0)
    if keep.size == 0:
        raise InvalidParameterError(
            "rollouts: every trajectory starts in a terminal state; check the initial distribution."
        )
    return Demonstrations(
        [states[: length[i] + 1, i] for i in keep],
        [actions[: length[i], i] for i in keep],
        source="rollouts",
    )
