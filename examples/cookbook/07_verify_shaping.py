"""Recipe 7: verify that a shaping keeps the optimal policy, and read the counterexample if not.

Three shapings on slippery FrozenLake 4x4 (γ = 0.99), each checked exactly by ``rl.verify``:

1. ``Φ = 10·0.99^d`` (d: Manhattan distance to the goal) everywhere, holes and goal included. It
   is a potential, but not zero at the terminal states, so ``verify`` refutes it and names them.
2. The same Φ with ``Φ = 0`` at every terminal state: proved invariant.
3. A progress bonus, ``+0.5`` whenever d decreases: not a potential; ``verify`` finds the loop.

Run from the repository root: ``python examples/cookbook/07_verify_shaping.py``.
Exits 1 if any of the three verdicts differs from the above.
"""

from __future__ import annotations

import sys

import gymnasium as gym
import numpy as np

import rewardlab as rl

ACTIONS = {0: "left", 1: "down", 2: "right", 3: "up"}


def names(actions: tuple[int, ...]) -> str:
    return "/".join(ACTIONS[a] for a in actions)


def main() -> int:
    mdp = rl.mdp.from_gymnasium(gym.make("FrozenLake-v1", map_name="4x4"), gamma=0.99)
    s = np.arange(mdp.n_states)
    d = (np.abs(s % 4 - 3) + np.abs(s // 4 - 3)).astype(float)
    phi = 10.0 * np.power(0.99, d)

    print("1. Phi = 10 * 0.99^d at every state, holes and goal included")
    bad = rl.verify.invariance(mdp, potential=phi)
    print(bad.summary())
    print("   reading it:")
    print(
        f"   - terminal states {sorted(bad.terminal_potentials)} have Phi != 0, so an episode's "
        "shaped return is gamma^T * Phi(s_T) - Phi(s_0):"
    )
    print(
        "     it pays for ending early, and a hole (Phi ~ 9.7) pays almost as much as the goal (10)"
    )
    for c in bad.changes[:3]:
        print(
            f"   - state {c.state} (row {c.state // 4}, col {c.state % 4}): optimal "
            f"{names(c.old_actions)} -> {names(c.new_actions)} under the shaping"
        )
    print(
        f"   - true value of the shaped-optimal policy: {bad.shaped_policy_value:.4f} instead of "
        f"{bad.optimal_value:.4f} (regret {bad.regret:.4f})"
    )

    print("2. the same Phi, set to 0 at every terminal state")
    good = rl.verify.invariance(mdp, potential=np.where(mdp.terminal, 0.0, phi))
    print(
        f"   invariant: {good.invariant}; identity max|Q_shaped - (Q - Phi)| < 1e-6: "
        f"{good.identity_error < 1e-6}; changed states: {good.changed_states}; "
        f"regret: {good.regret:.4f}; terminal potentials: {good.terminal_potentials}"
    )

    print("3. a progress bonus, +0.5 whenever the distance to the goal decreases")
    bonus = rl.verify.invariance(mdp, shaping=lambda s, a, s2: np.where(d[s2] < d[s], 0.5, 0.0))
    print(f"   invariant: {bonus.invariant}; potential-based: {bonus.potential_based}")
    print(f"   fit: {bonus.fit.verdict if bonus.fit is not None else '-'}")
    for cy in bonus.cycles[:2]:
        print(
            f"   loop: states {list(cy.states)} actions {[ACTIONS[a] for a in cy.actions]}: "
            f"+{cy.gain_per_cycle:.3f} shaping per cycle, left with probability "
            f"{cy.escape_per_step:.3f} per step"
        )
    print(f"   regret: {bonus.regret:.4f} of {bonus.optimal_value:.4f}")

    ok = (
        not bad.invariant
        and set(bad.terminal_potentials) == set(np.flatnonzero(mdp.terminal).tolist())
        and good.invariant
        and good.identity_error < 1e-6
        and not bonus.invariant
        and not bonus.potential_based
        and len(bonus.cycles) > 0
    )
    print(
        "claim holds: verify refutes 1 and 3 with their counterexamples, proves 2"
        if ok
        else "CLAIM FAILED"
    )
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
