"""Ways to build a :class:`TabularMDP`: Gymnasium toy-text envs, ASCII grids, random MDPs.

(From arrays: call :class:`TabularMDP` directly.)
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import scipy.sparse as sp
from numpy.typing import ArrayLike

from rewardlab.checks import check_gamma
from rewardlab.errors import ConfigError, EnvInterfaceError, InvalidParameterError
from rewardlab.files import read_text_file
from rewardlab.mdp.tabular import TabularMDP

__all__ = [
    "GRID_ACTIONS",
    "MAX_MAP_CELLS",
    "from_gymnasium",
    "gridworld",
    "load_gridworld",
    "random_mdp",
]

MAX_MAP_CELLS = 250_000
"""Most cells of a grid map read from a file (e.g. 500 × 500); the file is also bounded by
:data:`rewardlab.files.MAX_TEXT_BYTES`."""

#: Action order of :func:`gridworld` (the same as FrozenLake's): 0 left, 1 down, 2 right, 3 up.
GRID_ACTIONS: tuple[str, ...] = ("left", "down", "right", "up")
_MOVES = ((0, -1), (1, 0), (0, 1), (-1, 0))


def _merge(
    rows: np.ndarray,
    cols: np.ndarray,
    probs: np.ndarray,
    rewards: np.ndarray,
    shape: tuple[int, int],
) -> tuple[sp.csr_matrix, np.ndarray]:
    """Sum duplicate (row, col) entries; the merged reward is the probability-weighted mean."""
    n_cols = shape[1]
    keys = rows.astype(np.int64) * n_cols + cols.astype(np.int64)
    uniq, inv = np.unique(keys, return_inverse=True)
    p = np.bincount(inv, weights=probs, minlength=uniq.size)
    pr = np.bincount(inv, weights=probs * rewards, minlength=uniq.size)
    keep = p > 0
    uniq, p, pr = uniq[keep], p[keep], pr[keep]
    r = pr / p
    urows, ucols = uniq // n_cols, uniq % n_cols
    indptr = np.concatenate(([0], np.cumsum(np.bincount(urows, minlength=shape[0]))))
    m = sp.csr_matrix((p, ucols, indptr), shape=shape)
    m.has_sorted_indices = True
    return m, r


def from_gymnasium(
    env: Any,
    *,
    gamma: float,
    initial: ArrayLike | None = None,
    **make_kwargs: Any,
) -> TabularMDP:
    """Build the MDP of a Gymnasium toy-text env from its model ``env.unwrapped.P``.

    ``P[s][a]`` is a list of ``(probability, next_state, reward, terminated)``. Duplicate
    ``(s, a, s')`` entries (FrozenLake's slippery lists repeat some) are merged: probabilities are
    summed and the reward becomes their probability-weighted mean, so ``r(s, a)`` is exact.

    Args:
        env: a Gymnasium env (FrozenLake any map and slipperiness, CliffWalking, Taxi, or any env
            with a ``P`` model) or an env id, made with ``gymnasium.make(env, **make_kwargs)``.
        gamma: the learner's discount.
        initial: initial distribution; default ``env.unwrapped.initial_state_distrib``.

    Note:
        Every next state of a terminating transition becomes a terminal state of the MDP (made
        absorbing, zero reward out of it). FrozenLake's holes and goal, CliffWalking's goal and
        Taxi's delivered states are terminal this way. If such a state is also entered by a
        non-terminating transition from a state reachable from ``initial``, the model cannot be
        expressed with terminal states and :class:`~rewardlab.errors.EnvInterfaceError` is raised
        (Taxi's delivered states are entered that way only from states no episode reaches).

    Example:
        >>> import gymnasium as gym
        >>> mdp = from_gymnasium(gym.make("FrozenLake-v1", is_slippery=False), gamma=0.9)
        >>> mdp.n_states, mdp.n_actions, int(mdp.terminal.sum())
        (16, 4, 5)
    """
    env_id = None
    if isinstance(env, str):
        import gymnasium

        env_id = env
        env = gymnasium.make(env, **make_kwargs)
    elif make_kwargs:
        raise InvalidParameterError(
            f"from_gymnasium: keyword arguments {sorted(make_kwargs)} are only used when env is an "
            "env id string; pass them to gymnasium.make yourself."
        )
    g = check_gamma(gamma, "from_gymnasium")
    unwrapped = getattr(env, "unwrapped", env)
    model = getattr(unwrapped, "P", None)
    if not isinstance(model, Mapping) and not isinstance(model, Sequence):
        raise EnvInterfaceError(
            f"from_gymnasium: {type(unwrapped).__name__} has no tabular model env.unwrapped.P "
            "(dict s -> a -> [(p, s', r, terminated)]). Use a toy-text env (FrozenLake, "
            "CliffWalking, Taxi) or build TabularMDP(transitions, rewards, gamma) from arrays."
        )
    obs_space, act_space = (
        getattr(env, "observation_space", None),
        getattr(env, "action_space", None),
    )
    n_states = int(getattr(obs_space, "n", len(model)))
    n_actions = int(getattr(act_space, "n", len(model[0])))
    rows, cols, probs, rews, dones = [], [], [], [], []
    for s in range(n_states):
        try:
            by_action = model[s]
        except (KeyError, IndexError) as exc:
            raise EnvInterfaceError(
                f"from_gymnasium: env.unwrapped.P has no entry for state {s}."
            ) from exc
        for a in range(n_actions):
            try:
                outcomes = by_action[a]
            except (KeyError, IndexError) as exc:
                raise EnvInterfaceError(
                    f"from_gymnasium: env.unwrapped.P[{s}] has no entry for action {a}."
                ) from exc
            for item in outcomes:
                p, s2, r, done = item[0], item[1], item[2], item[3]
                rows.append(s * n_actions + a)
                cols.append(int(s2))
                probs.append(float(p))
                rews.append(float(r))
                dones.append(bool(done))
    r_arr, c_arr = np.asarray(rows, np.int64), np.asarray(cols, np.int64)
    p_arr, w_arr, d_arr = np.asarray(probs), np.asarray(rews), np.asarray(dones, bool)
    bad = np.flatnonzero((c_arr < 0) | (c_arr >= n_states))
    if bad.size:
        j = int(bad[0])
        raise EnvInterfaceError(
            f"from_gymnasium: P[{r_arr[j] // n_actions}][{r_arr[j] % n_actions}] lists next state "
            f"{c_arr[j]}, outside [0, {n_states})."
        )
    terminal = np.zeros(n_states, dtype=bool)
    terminal[c_arr[d_arr]] = True
    if initial is None:
        if not hasattr(unwrapped, "initial_state_distrib"):
            raise EnvInterfaceError(
                f"from_gymnasium: {type(unwrapped).__name__} has no initial_state_distrib; pass "
                "initial=<(S,) distribution>."
            )
        initial = np.asarray(unwrapped.initial_state_distrib, dtype=np.float64)
    _check_terminal_entries(r_arr, c_arr, d_arr, terminal, np.asarray(initial), n_states, n_actions)
    # rows of terminal states become self-loops; their listed outcomes are dropped
    keep = ~terminal[r_arr // n_actions]
    t_rows = np.flatnonzero(np.repeat(terminal, n_actions))
    rows_all = np.concatenate([r_arr[keep], t_rows])
    cols_all = np.concatenate([c_arr[keep], t_rows // n_actions])
    p_all = np.concatenate([p_arr[keep], np.ones(t_rows.size)])
    w_all = np.concatenate([w_arr[keep], np.zeros(t_rows.size)])
    p_mat, entries = _merge(rows_all, cols_all, p_all, w_all, (n_states * n_actions, n_states))
    meta: dict[str, Any] = {"source": "gymnasium"}
    spec = getattr(env, "spec", None)
    meta["env_id"] = env_id or getattr(spec, "id", None)
    desc = getattr(unwrapped, "desc", None)
    if desc is not None:
        meta["shape"] = tuple(np.asarray(desc).shape)
    elif hasattr(unwrapped, "shape"):
        meta["shape"] = tuple(unwrapped.shape)
    mdp = TabularMDP(p_mat, np.zeros((n_states, n_actions)), g, terminal, initial, meta=meta)
    return mdp.with_reward(entries)


def _check_terminal_entries(
    rows: np.ndarray,
    cols: np.ndarray,
    dones: np.ndarray,
    terminal: np.ndarray,
    initial: np.ndarray,
    n_states: int,
    n_actions: int,
) -> None:
    clash = np.flatnonzero(~dones & terminal[cols] & ~terminal[rows // n_actions])
    if clash.size == 0:
        return
    # states reachable from the initial distribution without passing through a terminal state
    src = rows // n_actions
    live = ~terminal[src]
    graph = sp.csr_matrix(
        (np.ones(int(live.sum())), (src[live], cols[live])), shape=(n_states, n_states)
    )
    reached = initial > 0
    frontier = reached & ~terminal
    while frontier.any():
        nxt = (graph.T @ frontier.astype(np.float64)) > 0
        frontier = nxt & ~reached
        reached |= nxt
        frontier &= ~terminal
    hits = clash[reached[src[clash]]]
    if hits.size:
        j = int(hits[0])
        raise EnvInterfaceError(
            f"from_gymnasium: next state {int(cols[j])} ends the episode on some transitions but "
            f"not on P[{int(src[j])}][{int(rows[j] % n_actions)}], which is reachable from the "
            "initial distribution; it cannot be a terminal state. Build the MDP from arrays with "
            "an extra absorbing state for the terminating transitions."
        )


def load_gridworld(path: str | Path, *, gamma: float, **options: Any) -> TabularMDP:
    """:func:`gridworld` from an ASCII map file; every error names the file.

    The file is read by :func:`rewardlab.files.read_text_file` (UTF-8, at most
    :data:`~rewardlab.files.MAX_TEXT_BYTES`) and holds at most :data:`MAX_MAP_CELLS` cells.
    ``options`` are :func:`gridworld`'s (``slip``, ``rewards``, ``step_reward``,
    ``terminal_cells``).
    """
    p = Path(path)
    text = read_text_file(p, "grid map file")
    lines = [ln for ln in text.splitlines() if ln.strip()]
    cells = sum(len(ln) for ln in lines)
    if cells > MAX_MAP_CELLS:
        raise ConfigError(
            f"{p}: the grid map has {cells} cells, more than the limit of {MAX_MAP_CELLS}; build "
            "a map this large with rewardlab.mdp.gridworld in Python, or a TabularMDP from arrays."
        )
    try:
        return gridworld(lines, gamma=gamma, **options)
    except InvalidParameterError as exc:
        raise ConfigError(f"{p}: {exc}") from exc


def gridworld(
    map_lines: Sequence[str] | str,
    *,
    gamma: float,
    slip: float = 0.0,
    rewards: Mapping[str, float] | None = None,
    step_reward: float = 0.0,
    terminal_cells: str = "GH",
) -> TabularMDP:
    """An MDP from an ASCII map, one state per non-wall cell (numbered row-major).

    Cells: ``#`` wall, ``S`` start (the initial distribution is uniform over them; without any,
    uniform over non-terminal cells), ``G`` goal, ``H`` hazard, ``.`` free; any other letter is a
    free cell that can carry a reward. Cells whose letter is in ``terminal_cells`` are terminal.
    Actions (as FrozenLake): 0 left, 1 down, 2 right, 3 up. A move into a wall or off the map
    stays in place. With probability ``1 − slip`` the agent moves as intended, with ``slip/2``
    each to one of the two perpendicular directions (FrozenLake's slippery ice is ``slip=2/3``).

    The reward of a transition is ``rewards[cell(s')] + step_reward`` (``rewards`` defaults to
    ``{"G": 1.0}``), i.e. it is paid on arriving in (or staying in) a cell.
    ``mdp.meta["coords"]`` holds the (row, col) of every state and ``mdp.meta["shape"]`` the map.

    Example:
        >>> mdp = gridworld(["S.G", ".#H"], gamma=0.9)
        >>> mdp.n_states, mdp.meta["coords"][4].tolist(), mdp.terminal.nonzero()[0].tolist()
        (5, [1, 2], [2, 4])
    """
    g = check_gamma(gamma, "gridworld")
    lines = map_lines.splitlines() if isinstance(map_lines, str) else list(map_lines)
    lines = [ln.rstrip("\n") for ln in lines if ln.strip()]
    if not lines:
        raise InvalidParameterError("gridworld: the map is empty; pass lines such as ['S.G'].")
    width = max(len(ln) for ln in lines)
    if any(len(ln) != width for ln in lines):
        lens = [len(ln) for ln in lines]
        raise InvalidParameterError(
            f"gridworld: all map lines must have the same length, got lengths {lens}."
        )
    if not 0.0 <= float(slip) <= 1.0:
        raise InvalidParameterError(f"gridworld: slip must be in [0, 1], got {slip!r}.")
    cell_rewards = {"G": 1.0} if rewards is None else dict(rewards)
    for key, value in cell_rewards.items():
        if not isinstance(key, str) or len(key) != 1:
            raise InvalidParameterError(
                f"gridworld: rewards keys must be single map characters, got {key!r}."
            )
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise InvalidParameterError(
                f"gridworld: the reward of cell {key!r} must be a number, got {value!r}."
            )
        if not np.isfinite(float(value)):
            raise InvalidParameterError(
                f"gridworld: the reward of cell {key!r} must be finite, got {value!r}."
            )
    for r, ln in enumerate(lines):
        for c, ch in enumerate(ln):
            if not (ch in "#." or ch.isalpha()):
                raise InvalidParameterError(
                    f"gridworld: unknown map character {ch!r} at row {r}, column {c}. Use '#' "
                    "wall, '.' free, 'S' start, 'G' goal, 'H' hazard, or another letter."
                )
    coords = [(r, c) for r, ln in enumerate(lines) for c, ch in enumerate(ln) if ch != "#"]
    if not coords:
        raise InvalidParameterError("gridworld: the map has no free cell.")
    index = {rc: i for i, rc in enumerate(coords)}
    cells = [lines[r][c] for r, c in coords]
    n_states, n_actions = len(coords), 4
    terminal = np.array([ch in terminal_cells for ch in cells], dtype=bool)
    cell_r = np.array([cell_rewards.get(ch, 0.0) for ch in cells], dtype=np.float64) + step_reward
    rows, cols, probs = [], [], []
    for s, (r, c) in enumerate(coords):
        for a in range(n_actions):
            outcomes = [(a, 1.0 - slip), ((a - 1) % 4, slip / 2), ((a + 1) % 4, slip / 2)]
            for move, prob in outcomes:
                if prob <= 0.0:
                    continue
                dr, dc = _MOVES[move]
                target = index.get((r + dr, c + dc), s)
                rows.append(s * n_actions + a)
                cols.append(target)
                probs.append(prob)
    r_arr, c_arr = np.asarray(rows, np.int64), np.asarray(cols, np.int64)
    p_arr = np.asarray(probs)
    p_mat, entries = _merge(r_arr, c_arr, p_arr, cell_r[c_arr], (n_states * n_actions, n_states))
    start = np.array([ch == "S" for ch in cells], dtype=bool)
    initial = start / start.sum() if start.any() else None
    meta = {
        "source": "gridworld",
        "shape": (len(lines), width),
        "coords": np.asarray(coords, dtype=np.int64),
        "cells": "".join(cells),
        "map": list(lines),
        "actions": GRID_ACTIONS,
    }
    mdp = TabularMDP(
        p_mat,
        np.zeros((n_states, n_actions)),
        g,
        terminal,
        initial,
        absorb_terminal=True,
        meta=meta,
    )
    # terminal rows were rewritten as self-loops: pass the rewards by (row, column), not position
    return mdp.with_reward(sp.csr_matrix((entries, p_mat.indices, p_mat.indptr), p_mat.shape))


def random_mdp(
    n_states: int,
    n_actions: int,
    n_successors: int,
    seed: int | np.random.Generator,
    *,
    gamma: float = 0.99,
    n_terminal: int = 0,
    transition_rewards: bool = False,
) -> TabularMDP:
    """A random MDP: each ``(s, a)`` has ``n_successors`` distinct successors drawn uniformly.

    Successor probabilities are Dirichlet(1, …, 1); rewards are standard normal, ``r(s, a)`` or,
    with ``transition_rewards=True``, ``R(s, a, s')`` per stored transition. The last
    ``n_terminal`` states are terminal (absorbing). The initial distribution is uniform over
    non-terminal states. Generation is vectorized and O(S·A·n_successors) in time and memory.

    Example:
        >>> mdp = random_mdp(100, 4, 5, seed=0)
        >>> mdp.n_transitions
        2000
    """
    for name, v in (
        ("n_states", n_states),
        ("n_actions", n_actions),
        ("n_successors", n_successors),
    ):
        if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 1:
            raise InvalidParameterError(f"random_mdp: {name} must be an integer >= 1, got {v!r}.")
    if n_successors > n_states:
        raise InvalidParameterError(
            f"random_mdp: n_successors={n_successors} exceeds n_states={n_states}; successors are "
            "distinct states."
        )
    if not 0 <= n_terminal < n_states:
        raise InvalidParameterError(
            f"random_mdp: n_terminal must be in [0, n_states), got {n_terminal!r}."
        )
    rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)
    n_rows, k = n_states * n_actions, n_successors
    succ = _distinct_successors(rng, n_rows, n_states, k)
    probs = rng.exponential(size=(n_rows, k))
    probs /= probs.sum(axis=1, keepdims=True)
    indptr = np.arange(0, n_rows * k + 1, k, dtype=np.int64)
    p_mat = sp.csr_matrix((probs.ravel(), succ.ravel(), indptr), shape=(n_rows, n_states))
    p_mat.has_sorted_indices = True
    del probs, succ
    terminal = np.zeros(n_states, dtype=bool)
    if n_terminal:
        terminal[n_states - n_terminal :] = True
    if transition_rewards:
        reward: Any = rng.standard_normal(p_mat.nnz)
    else:
        reward = rng.standard_normal((n_states, n_actions))
    mdp = TabularMDP(
        p_mat,
        np.zeros((n_states, n_actions)),
        gamma,
        terminal,
        absorb_terminal=True,
        meta={"source": "random_mdp"},
    )
    if transition_rewards:
        return mdp.with_reward(sp.csr_matrix((reward, p_mat.indices, p_mat.indptr), p_mat.shape))
    return mdp.with_reward(reward)


def _distinct_successors(
    rng: np.random.Generator, n_rows: int, n_states: int, k: int
) -> np.ndarray:
    """(n_rows, k) sorted arrays of distinct states in [0, n_states)."""
    if 4 * k > n_states or n_states <= 64:
        out = np.empty((n_rows, k), dtype=np.int32 if n_states < 2**31 else np.int64)
        chunk = max(1, 2**22 // n_states)
        for lo in range(0, n_rows, chunk):
            hi = min(n_rows, lo + chunk)
            keys = rng.random((hi - lo, n_states))
            out[lo:hi] = np.sort(np.argpartition(keys, k - 1, axis=1)[:, :k], axis=1)
        return out
    dtype = np.int32 if n_states < 2**31 else np.int64
    succ = np.sort(rng.integers(0, n_states, size=(n_rows, k), dtype=dtype), axis=1)
    while True:
        dup = np.flatnonzero((np.diff(succ, axis=1) == 0).any(axis=1))
        if dup.size == 0:
            return succ
        succ[dup] = np.sort(rng.integers(0, n_states, size=(dup.size, k), dtype=dtype), axis=1)
