"""Recipe 4: turn a distance reward into a potential and prove it changes nothing optimal.

A reward for being close to the goal, ``0.1 * (d_max - d(s'))``, looks harmless. Paid every step,
it is income, and an agent can collect it forever by staying near the goal without ever entering
it. The same distance used as a potential, ``F = γ·Φ(s') − Φ(s)`` with ``Φ = −d`` (and ``Φ = 0``
at the terminal goal), telescopes over every episode and cannot change an optimal policy.
``rl.verify`` shows both exactly on a gridworld, and EPIC agrees.

Run from the repository root: ``python examples/cookbook/04_distance_to_potential.py``.
Exits 1 if the raw distance reward is judged invariant or the potential is not.
"""

from __future__ import annotations

import sys

import numpy as np

import rewardlab as rl

GAMMA = 0.99
MAP = [  # S start, G goal (terminal), # wall; actions 0 left, 1 down, 2 right, 3 up
    "S..#G",
    ".#.#.",
    ".#...",
    ".....",
]


def fmt_error(x: float) -> str:
    """A float-rounding-sized identity error prints the same on every machine."""
    return "< 1e-9" if x < 1e-9 else f"{x:.3g}"


def main() -> int:
    mdp = rl.mdp.gridworld(MAP, gamma=GAMMA)  # reward: +1 on reaching G
    coords = mdp.meta["coords"]  # (row, col) of every state
    goal = coords[mdp.terminal][0]
    d = np.abs(coords - goal).sum(axis=1).astype(float)  # Manhattan distance, walls ignored
    s, s2 = np.arange(mdp.n_states)[:, None, None], np.arange(mdp.n_states)[None, None, :]

    # 1. The distance as a reward: paid on arriving in s', every step.
    closeness = np.broadcast_to(
        0.1 * (d.max() - d[s2]), (mdp.n_states, mdp.n_actions, mdp.n_states)
    )
    raw = rl.verify.invariance(mdp, shaping=closeness)
    print("distance as a reward, 0.1 * (d_max - d(s')):")
    print(f"  invariant: {raw.invariant}; potential-based: {raw.potential_based}")
    for c in raw.changes:
        r, col = coords[c.state]
        print(
            f"  state {c.state} (row {r}, col {col}, d = {d[c.state]:.0f}): optimal actions "
            f"{list(c.old_actions)} -> {list(c.new_actions)}"
        )
    for cy in raw.cycles:
        print(
            f"  loop: states {list(cy.states)} actions {list(cy.actions)}, "
            f"+{cy.gain_per_cycle:.2f} per cycle, "
            + ("never left" if cy.escape_per_step == 0 else f"left w.p. {cy.escape_per_step:.3g}")
        )
    print(
        f"  true value of its optimal policy: {raw.shaped_policy_value:.4f} of "
        f"{raw.optimal_value:.4f} (regret {raw.regret:.4f})"
    )

    # 2. The same distance as a potential: Phi = -d, and 0 at every terminal state.
    phi = np.where(mdp.terminal, 0.0, -d)
    reports = {
        "Phi = -d": rl.verify.invariance(mdp, potential=phi),
        "Phi = -0.1 d": rl.verify.invariance(mdp, potential=0.1 * phi),
    }
    for name, rep in reports.items():
        print(f"distance as a potential, {name}:")
        print(
            f"  invariant: {rep.invariant}; max|Q_shaped - (Q - Phi)| = "
            f"{fmt_error(rep.identity_error)}; changed states: {rep.changed_states}; "
            f"regret {rep.regret:.4f}"
        )

    # 3. EPIC (Gleave et al. 2021): 0 exactly for a potential shaping (and positive scaling).
    task = np.zeros((mdp.n_states, mdp.n_actions, mdp.n_states))
    task[:, :, mdp.terminal] = 1.0  # +1 on arriving at G, as the gridworld pays it
    shaped = task + GAMMA * phi[s2] - phi[s]
    epic_pot = rl.epic_distance(task, shaped, gamma=GAMMA)
    epic_raw = rl.epic_distance(task, task + closeness, gamma=GAMMA)
    print(f"EPIC(task, task + potential shaping) = {fmt_error(epic_pot)}")
    print(f"EPIC(task, task + distance reward)   = {epic_raw:.3f}")

    ok = (
        not raw.invariant
        and raw.regret > 0.5
        and all(r.invariant and r.identity_error < 1e-9 for r in reports.values())
        and epic_pot < 1e-9 < epic_raw
    )
    print(
        "claim holds: the potential changes nothing optimal, the reward does"
        if ok
        else "CLAIM FAILED"
    )
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
