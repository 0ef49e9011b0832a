"""Recipe 9: debug an oscillating policy: detect, explain, fix with a smoothness term, confirm.

A corridor (``S....G``, +1 at the goal) with a common kind of "progress" reward: +0.3 whenever a
step brings the agent closer to the goal, nothing when it moves away. The optimal policy for that
reward (solved exactly, so no training noise hides anything) twitches back and forth forever.

1. **detect**: ``rl.detect.oscillation`` on the policy's action trace (the action's horizontal
   component, −1 left / +1 right) and ``rl.detect.loops`` on its states and rewards;
2. **explain**: ``rl.verify`` of the bonus as a shaping: not potential-based, and the loop it pays;
3. **fix**: add ``ActionSmoothness``'s penalty ``−scale·‖a_t − a_{t−1}‖²`` with the previous action
   in the state (``rl.PreviousActionObservation`` does this for a Gymnasium env: without it the
   term is non-Markovian, lint RL005), and solve again;
4. **confirm**: the detectors are quiet and the true (goal) return is back to the optimum.

Run from the repository root: ``python examples/cookbook/09_debug_oscillation.py``.
Exits 1 if the oscillation is not detected before the fix (and with a too-small penalty), or is
still detected after it.
"""

from __future__ import annotations

import sys

import numpy as np

import rewardlab as rl

GAMMA = 0.99
BONUS = 0.3
STEPS = 100
# gridworld actions: 0 left, 1 down, 2 right, 3 up, as 2-D unit vectors (dx, dy)
VECTORS = np.array([[-1.0, 0.0], [0.0, 1.0], [1.0, 0.0], [0.0, -1.0]])


def with_previous_action(
    mdp: rl.mdp.TabularMDP, reward: np.ndarray, smoothness: float
) -> rl.mdp.TabularMDP:
    """The MDP over ``(s, a_prev)`` (``a_prev = A``: none yet), with the smoothness penalty.

    This is what ``rl.PreviousActionObservation`` does to an env's observation, on the table.
    """
    n, k = mdp.n_states, mdp.n_actions
    p = mdp.dense_transitions()  # (S, A, S)
    big_p = np.zeros((n * (k + 1), k, n * (k + 1)))
    big_r = np.zeros((n * (k + 1), k, n * (k + 1)))
    for prev in range(k + 1):
        for a in range(k):
            rows = np.arange(n) * (k + 1) + prev
            cols = np.arange(n) * (k + 1) + a
            big_p[np.ix_(rows, [a], cols)] = p[:, a : a + 1, :]
            change = 0.0 if prev == k else float(np.sum((VECTORS[a] - VECTORS[prev]) ** 2))
            big_r[np.ix_(rows, [a], cols)] = reward[:, a : a + 1, :] - smoothness * change
    initial = np.zeros(n * (k + 1))
    initial[np.arange(n) * (k + 1) + k] = mdp.initial
    return rl.mdp.TabularMDP(
        big_p,
        big_r,
        GAMMA,
        terminal=np.repeat(mdp.terminal, k + 1),
        initial=initial,
        absorb_terminal=True,
    )


def rollout(mdp: rl.mdp.TabularMDP, n_actions: int) -> tuple[list[int], list[int], list[float]]:
    """The optimal policy's deterministic episode: cells visited, actions, rewards."""
    policy = rl.mdp.value_iteration(mdp).policy
    p, r = mdp.dense_transitions(), mdp.dense_reward()
    state = int(np.flatnonzero(mdp.initial)[0])
    cells, actions, rewards = [], [], []
    for _ in range(STEPS):
        a = int(policy[state])
        nxt = int(np.argmax(p[state, a]))
        cells.append(nxt // (n_actions + 1))
        actions.append(a)
        rewards.append(float(r[state, a, nxt]))
        state = nxt
        if mdp.terminal[state]:
            break
    return cells, actions, rewards


def report(name: str, base: rl.mdp.TabularMDP, mdp: rl.mdp.TabularMDP) -> tuple[bool, bool, float]:
    cells, actions, rewards = rollout(mdp, base.n_actions)
    dx = VECTORS[actions, 0]
    loop = rl.detect.loops(cells, rewards)
    goal = any(base.terminal[c] for c in cells)
    true_return = GAMMA ** (len(cells) - 1) if goal else 0.0  # +1 on reaching G
    print(f"{name}:")
    more = " ..." if len(dx) > 16 else ""
    print(f"  actions (dx) {' '.join(f'{x:+.0f}' for x in dx[:16])}{more}")
    print(f"  cells        {' '.join(str(c) for c in cells[:16])}{more}")
    if len(dx) >= 20:  # the oscillation test needs 20 values
        osc = rl.detect.oscillation(dx)
        detected = osc.detected
        print(
            f"  oscillation: detected={osc.detected}, sign-change excess {osc.effect:+.2f}, "
            f"dominant period {osc.details['dominant_period']:.1f} steps"
        )
    else:
        detected = False
        print(f"  oscillation: the episode ends after {len(dx)} steps, too short to test (< 20)")
    print(f"  loops: detected={loop.detected}; {loop.explanation}")
    print(f"  reached the goal: {goal}; true (goal) return {true_return:.4f}")
    return detected, loop.detected, true_return


def main() -> int:
    base = rl.mdp.gridworld(["S....G"], gamma=GAMMA)  # +1 on reaching G
    task = base.dense_reward()  # (S, A, S)
    d = 5.0 - np.arange(base.n_states)
    closer = (d[None, None, :] < d[:, None, None]).astype(float)
    proxy = task + BONUS * np.broadcast_to(closer, task.shape)

    print(f"1. detect: the optimal policy of task + {BONUS} per step closer to the goal")
    osc0, loop0, true0 = report("  before", base, with_previous_action(base, proxy, 0.0))

    print("2. explain: is the bonus a shaping that keeps the optimal policy?")
    rep = rl.verify.invariance(base, shaping=BONUS * np.broadcast_to(closer, task.shape))
    print(f"  invariant: {rep.invariant}; potential-based: {rep.potential_based}")
    for cy in rep.cycles[:1]:
        print(
            f"  loop: states {list(cy.states)} actions {list(cy.actions)}, "
            f"+{cy.gain_per_cycle:.2f} per cycle: stepping back is free, forward pays {BONUS}"
        )
    lint = rl.lint(rl.Reward({"smooth": rl.terms.ActionSmoothness(0.1)}), learner_gamma=GAMMA)
    print(f"  lint of ActionSmoothness without the previous action observed: {lint.codes}")

    # A change of direction costs scale * |(-1,0) - (1,0)|^2 = 4 * scale, and a cycle has two.
    print("3. fix: ActionSmoothness, with the previous action in the state")
    osc1, loop1, _ = report("  scale 0.1", base, with_previous_action(base, proxy, 0.1))
    print("  -> too small: a longer loop (4 bonuses, 2 turns: 1.2 - 0.8 > 0) still pays")
    osc2, loop2, true2 = report("  scale 0.2", base, with_previous_action(base, proxy, 0.2))
    optimum = GAMMA ** (base.n_states - 2)  # 5 steps right: +1 discounted by gamma^4
    print(f"4. confirm: true return {true0:.4f} -> {true2:.4f} (optimum {optimum:.4f})")
    ok = osc0 and loop0 and osc1 and loop1 and not osc2 and not loop2
    ok &= abs(true2 - optimum) < 1e-12
    print("   (the smoothness term stops the twitch; the root cause is the bonus: make it a")
    print("   potential, recipe 4, and the twitch never appears)")
    print("claim holds: detected before the fix, quiet after it" if ok else "CLAIM FAILED")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
