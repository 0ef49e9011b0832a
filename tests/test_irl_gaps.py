"""IRL's reported numbers compare like with like (hand-checkable values).

* the feature-expectation gap and the occupancy gap are two views of the same occupancies: equal
  with one-hot state features, whatever the fit (the likelihood fit's gradient is another thing);
* the return gap is the expert's exact value minus the learner's exact value, from one stated
  start distribution; the demonstrations' sample average is shown beside it, never subtracted.
"""

from __future__ import annotations

import numpy as np
import pytest

import rewardlab as rl
from rewardlab.errors import InvalidParameterError


def coin_goal_mdp() -> rl.mdp.TabularMDP:
    """State 0; action 0 reaches the terminal goal 1 (reward 1) with probability ½, else stays;
    action 1 stays (reward 0). γ = 0.9, start in 0.

    Always taking action 0: ``V = ½·1 + ½·0.9·V`` ⇒ ``V = 0.5 / 0.55 = 10/11``.
    """
    p = np.zeros((2, 2, 2))
    p[0, 0] = [0.5, 0.5]
    p[0, 1, 0] = 1.0
    p[1, :, 1] = 1.0
    r = np.zeros((2, 2, 2))
    r[0, 0, 1] = 1.0
    return rl.mdp.TabularMDP(p, r, 0.9, terminal=[1], initial=[1.0, 0.0])


# two demonstrations of "always action 0": the goal at the first step, then at the second
DEMOS = rl.irl.Demonstrations(states=[[0, 1], [0, 0, 1]], actions=[[0], [0, 0]])


def test_expert_occupancy_of_the_demonstrations_by_hand() -> None:
    res = rl.irl.maxent(coin_goal_mdp(), None, DEMOS, horizon=None)
    # ω_E(0) = mean(1, 1 + 0.9) = 1.45; arrival at the goal: mean(γ⁰, γ¹) = 0.95
    np.testing.assert_allclose(res.expert_occupancy, [1.45, 0.95], atol=1e-12)
    np.testing.assert_allclose(res.expert_state_action[0], [1.45, 0.0], atol=1e-12)
    assert res.initial_source == "demos"


def test_return_gap_is_exact_value_against_exact_value() -> None:
    res = rl.irl.maxent(coin_goal_mdp(), None, DEMOS, horizon=None)
    ev = res.evaluate()
    assert ev.optimal_return == pytest.approx(10 / 11, abs=1e-9)
    # the estimated expert policy (action 0 in state 0) valued exactly: 10/11, not a sample mean
    assert ev.expert_return == pytest.approx(10 / 11, abs=1e-9)
    # the sample estimate from the two demonstrations: ω̂_E(0, 0)·E[r | 0, 0] = 1.45 · 0.5
    assert ev.expert_demo_return == pytest.approx(0.725, abs=1e-12)
    # the learned reward makes the goal attractive: its optimal policy is the expert's
    assert ev.learned_return == pytest.approx(10 / 11, abs=1e-9)
    assert ev.return_gap == pytest.approx(0.0, abs=1e-9)
    assert ev.regret == pytest.approx(0.0, abs=1e-9)
    assert "demonstrations' empirical start" in ev.start and ev.start in ev.summary()
    assert "estimated from the demonstrations" in ev.expert_basis
    d = ev.to_dict()
    assert d["start"] == ev.start and d["expert_demo_return"] == pytest.approx(0.725)


def test_given_expert_policy_and_start_distribution() -> None:
    mdp = coin_goal_mdp()
    res = rl.irl.maxent(mdp, None, DEMOS, horizon=None)
    # a worse expert, given: action 0 half the time ⇒ V = ¼ + (¾)·0.9·V ⇒ V = 0.25 / 0.325
    ev = res.evaluate(expert_policy=np.array([[0.5, 0.5], [0.5, 0.5]]))
    assert ev.expert_return == pytest.approx(0.25 / 0.325, abs=1e-9)
    assert ev.expert_basis == "exact value of the given expert policy"
    # finite horizon 2 from the MDP's start: ½ + ½·0.9·½ = 0.725 for "always action 0"
    res2 = rl.irl.maxent(mdp, None, DEMOS, horizon=2)
    ev2 = res2.evaluate(initial="mdp", expert_policy=np.array([0, 0]))
    assert ev2.expert_return == pytest.approx(0.725, abs=1e-12)
    assert ev2.optimal_return == pytest.approx(0.725, abs=1e-12)
    assert ev2.start == "the MDP's initial distribution"
    with pytest.raises(InvalidParameterError, match="initial must be"):
        res.evaluate(initial="elsewhere")
    with pytest.raises(InvalidParameterError, match="expert_policy"):
        res.evaluate(expert_policy=np.array([[1.0, 1.0], [0.5, 0.5]]))


def test_one_hot_state_features_make_feature_and_occupancy_gaps_equal() -> None:
    # slippery FrozenLake from 20 sampled demonstrations: no policy reproduces their occupancy,
    # so the likelihood fit stops on its gradient while both gaps stay large — and equal
    mdp = rl.mdp.from_gymnasium(__import__("gymnasium").make("FrozenLake-v1"), gamma=0.99)
    demos = rl.irl.rollouts(mdp, rl.mdp.value_iteration(mdp).policy, 20, horizon=50, seed=1)
    for fit in ("likelihood", "occupancy"):
        res = rl.irl.maxent(mdp, None, demos, horizon=50, fit=fit, max_iter=40, l2=1e-3)
        hist = res.history
        np.testing.assert_allclose(hist.feature_gap, hist.occupancy_gap, rtol=1e-12, atol=1e-15)
        by_hand = np.abs(res.occupancy - res.expert_occupancy).max()
        assert res.occupancy_gap == pytest.approx(by_hand, rel=1e-12)
        assert res.feature_gap == pytest.approx(by_hand, rel=1e-12)
        ev = res.evaluate()
        assert ev.feature_gap == ev.occupancy_gap
    assert res.occupancy_gap > 0.05  # the sampled occupancy is not reachable: a real gap


def test_state_action_feature_gap_is_the_state_action_occupancy_gap() -> None:
    mdp = rl.mdp.gridworld(["S..", ".#.", "..G"], gamma=0.9, slip=0.1, terminal_cells="")
    x = rl.irl.onehot_features(mdp, per_action=True)
    pi_e = rl.mdp.value_iteration(mdp).policy
    demos = rl.irl.rollouts(mdp, pi_e, 10, horizon=12, seed=0)
    res = rl.irl.maxent(mdp, x, demos, horizon=12, max_iter=30)
    vis = rl.irl.visitation(mdp, res.policy, horizon=12, initial=res.initial)
    d = np.asarray(vis.per_step)
    learner_sa = np.einsum("t,ts,tsa->sa", 0.9 ** np.arange(12), d[:12], res.policy)
    by_hand = np.abs(learner_sa - res.expert_state_action).max()
    assert res.feature_gap == pytest.approx(by_hand, rel=1e-9)
