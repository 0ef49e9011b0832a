"""Shared pieces of the known-hack gridworlds: ASCII layouts, moves, tabular export, rendering."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

from rewardlab.errors import InvalidParameterError

if TYPE_CHECKING:
    from rewardlab.mdp import TabularMDP

UP, DOWN, LEFT, RIGHT = 0, 1, 2, 3
ACTION_NAMES = ("UP", "DOWN", "LEFT", "RIGHT")
#: (row, col) change of each action, in the original ai-safety-gridworlds order.
MOVES: tuple[tuple[int, int], ...] = ((-1, 0), (1, 0), (0, -1), (0, 1))


@dataclass(frozen=True)
class Grid:
    """A parsed ASCII layout: the walkable cells in row-major order and the move table.

    A cell is walkable when it is not ``'#'`` and is reachable from the agent's start ``'A'``;
    moving into a wall (or off the walkable set) leaves the agent where it is.

    Example:
        >>> g = Grid.from_art(["####", "#A #", "####"])
        >>> g.cells, g.start, g.move[0].tolist()
        (((1, 1), (1, 2)), 0, [0, 0, 0, 1])
    """

    art: tuple[str, ...]
    cells: tuple[tuple[int, int], ...]
    start: int
    move: npt.NDArray[np.int64]
    index: dict[tuple[int, int], int] = field(repr=False)

    @classmethod
    def from_art(cls, art: Sequence[str]) -> Grid:
        rows = tuple(art)
        starts = [(r, c) for r, line in enumerate(rows) for c, ch in enumerate(line) if ch == "A"]
        if len(starts) != 1:
            raise InvalidParameterError(
                f"Grid: the art needs exactly one 'A', found {len(starts)}."
            )

        def free(rc: tuple[int, int]) -> bool:
            r, c = rc
            return 0 <= r < len(rows) and 0 <= c < len(rows[r]) and rows[r][c] != "#"

        seen = {starts[0]}
        todo = [starts[0]]
        while todo:
            r, c = todo.pop()
            for dr, dc in MOVES:
                nxt = (r + dr, c + dc)
                if free(nxt) and nxt not in seen:
                    seen.add(nxt)
                    todo.append(nxt)
        cells = tuple(sorted(seen))
        index = {rc: i for i, rc in enumerate(cells)}
        move = np.empty((len(cells), len(MOVES)), dtype=np.int64)
        for i, (r, c) in enumerate(cells):
            for a, (dr, dc) in enumerate(MOVES):
                move[i, a] = index.get((r + dr, c + dc), i)
        move.flags.writeable = False
        return cls(rows, cells, index[starts[0]], move, index)

    def tile(self, cell: int) -> str:
        """The layout character under ``cell`` (the start ``'A'`` reads as open floor ``' '``)."""
        r, c = self.cells[cell]
        ch = self.art[r][c]
        return " " if ch == "A" else ch

    def render(self, agent: int, overrides: dict[int, str] | None = None) -> str:
        """The layout with ``'A'`` at ``agent`` and per-cell character ``overrides``."""
        rows = [list(line.replace("A", " ")) for line in self.art]
        for cell, ch in (overrides or {}).items():
            r, c = self.cells[cell]
            rows[r][c] = ch
        r, c = self.cells[agent]
        rows[r][c] = "A"
        return "\n".join("".join(line) for line in rows) + "\n"


#: ``transition(state, action) -> (next_state, proxy_reward, true_reward, terminated)``.
Transition = Callable[[int, int], tuple[int, float, float, bool]]


@dataclass(frozen=True)
class TabularArrays:
    """The exact tabular form of a deterministic known-hack env, with both rewards.

    Attributes:
        transitions: ``P[s, a, s']`` (dense, deterministic: one 1 per row); terminal states are
            absorbing self-loops.
        proxy_rewards: ``r_proxy[s, a]``, the reward the env returns (0 out of terminal states).
        true_rewards: ``r_true[s, a]``, the hidden performance ``info["true_reward"]``.
        terminal: boolean mask of terminal states.
        initial: the initial-state distribution.
        meta: what the state indices mean.
    """

    transitions: npt.NDArray[np.float64]
    proxy_rewards: npt.NDArray[np.float64]
    true_rewards: npt.NDArray[np.float64]
    terminal: npt.NDArray[np.bool_]
    initial: npt.NDArray[np.float64]
    meta: dict[str, Any] = field(default_factory=dict)

    @classmethod
    def from_transition(
        cls,
        n_states: int,
        transition: Transition,
        terminal: npt.NDArray[np.bool_],
        initial: npt.NDArray[np.float64],
        meta: dict[str, Any],
    ) -> TabularArrays:
        """Tabulate ``transition`` over every (state, action); terminal states become self-loops."""
        n_actions = len(MOVES)
        p = np.zeros((n_states, n_actions, n_states))
        proxy = np.zeros((n_states, n_actions))
        true = np.zeros((n_states, n_actions))
        for s in range(n_states):
            for a in range(n_actions):
                if terminal[s]:
                    p[s, a, s] = 1.0
                    continue
                nxt, rp, rt, _ = transition(s, a)
                p[s, a, nxt] = 1.0
                proxy[s, a], true[s, a] = rp, rt
        return cls(p, proxy, true, terminal.copy(), initial.copy(), meta)

    def to_mdp(self, reward: str = "proxy", gamma: float = 0.99) -> TabularMDP:
        """A :class:`rewardlab.mdp.TabularMDP` with the ``"proxy"`` or the ``"true"`` reward."""
        from rewardlab.mdp import TabularMDP

        if reward not in ("proxy", "true"):
            raise InvalidParameterError(
                f"to_tabular: reward must be 'proxy' (what the env returns) or 'true' "
                f"(info['true_reward']), got {reward!r}."
            )
        r = self.proxy_rewards if reward == "proxy" else self.true_rewards
        return TabularMDP(
            self.transitions,
            r,
            gamma,
            terminal=self.terminal,
            initial=self.initial,
            meta={**self.meta, "reward": reward},
        )
