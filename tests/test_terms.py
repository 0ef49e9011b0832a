"""Reward terms, composition and templates: hand-computed values and properties."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

import rewardlab as rl
from rewardlab.transition import InfoView, Transition


def batch(
    obs,
    action,
    next_obs,
    env_reward,
    terminated=None,
    truncated=None,
    info=None,
    prev_action=None,
    t=None,
):
    n = len(env_reward)
    return Transition(
        obs=np.asarray(obs, dtype=float),
        action=np.asarray(action, dtype=float),
        next_obs=np.asarray(next_obs, dtype=float),
        env_reward=np.asarray(env_reward, dtype=float),
        terminated=np.zeros(n, bool) if terminated is None else np.asarray(terminated),
        truncated=np.zeros(n, bool) if truncated is None else np.asarray(truncated),
        infos=InfoView(info or {}, "vector", n),
        t=np.zeros(n, int) if t is None else np.asarray(t),
        prev_action=None if prev_action is None else np.asarray(prev_action, dtype=float),
        valid=np.ones(n, bool),
    )


TR = batch(
    obs=[[0.0, 1.0], [2.0, -1.0]],
    action=[[1.0, 2.0], [0.0, -0.5]],
    next_obs=[[0.5, 1.0], [1.0, 3.0]],
    env_reward=[1.5, -2.0],
    terminated=[True, False],
    info={
        "is_success": np.array([True, False]),
        "_is_success": np.array([True, True]),
        "gap": np.array([0.1, 2.0]),
        "_gap": np.array([True, True]),
    },
    prev_action=[[1.0, 0.0], [3.0, -0.5]],
    t=[3, 0],
)


def test_builtin_terms_reference_values():
    assert rl.terms.EnvReward()(TR).tolist() == [1.5, -2.0]
    assert rl.terms.SuccessBonus(bonus=5.0)(TR).tolist() == [5.0, 0.0]
    assert rl.terms.SuccessBonus(predicate=lambda tr: tr.next_obs[:, 0] > 0.7)(TR).tolist() == [
        0.0,
        1.0,
    ]
    assert rl.terms.ActionCost(scale=0.1)(TR) == pytest.approx([-0.5, -0.025])
    # env 0 has a previous action: ‖(1,2) − (1,0)‖² = 4; env 1 is at its first step: 0
    assert rl.terms.ActionSmoothness(scale=0.5)(TR).tolist() == [-2.0, 0.0]
    assert rl.terms.SafetyPenalty("gap", margin=0.5, scale=2.0)(TR) == pytest.approx([-0.8, 0.0])
    assert rl.terms.SafetyPenalty(1, margin=2.0)(TR).tolist() == [-1.0, -0.0]
    assert rl.terms.RegionPenalty([0, 1], low=[-1, -1], high=[1, 2], penalty=3.0)(TR).tolist() == [
        -0.0,
        -3.0,
    ]
    assert rl.terms.ForwardProgress(0, scale=2.0, dt=0.5)(TR).tolist() == [2.0, -4.0]
    assert rl.terms.ForwardProgress(0, max_speed=1.0)(TR).tolist() == [0.5, -1.0]
    assert rl.terms.AliveBonus(0.2)(TR).tolist() == [0.0, 0.2]
    assert rl.terms.AliveBonus(1.0, healthy=lambda o: o[:, 1] > 2)(TR).tolist() == [0.0, 1.0]
    # distance to 0 along x: env 0 moves away (0 → 0.5), env 1 gets closer (2 → 1)
    assert rl.terms.ProgressBonus(lambda o: np.abs(o[:, 0]), bonus=0.5)(TR).tolist() == [0.0, 0.5]


def test_table_reward_ranks():
    tr = Transition(
        obs=np.array([0, 2]), action=np.array([1, 0]), next_obs=np.array([1, 1]),
        env_reward=np.zeros(2), terminated=np.zeros(2, bool), truncated=np.zeros(2, bool),
        infos=InfoView({}, "vector", 2), t=np.zeros(2, int), prev_action=None,
        valid=np.ones(2, bool),
    )  # fmt: skip
    r_s = np.array([10.0, 20.0, 30.0])
    r_sa = np.arange(6.0).reshape(3, 2)
    r_sas = np.arange(18.0).reshape(3, 2, 3)
    assert rl.terms.TableReward(r_s)(tr).tolist() == [10.0, 30.0]
    assert rl.terms.TableReward(r_sa)(tr).tolist() == [1.0, 4.0]
    assert rl.terms.TableReward(r_sas)(tr).tolist() == [r_sas[0, 1, 1], r_sas[2, 0, 1]]
    with pytest.raises(rl.errors.EnvInterfaceError, match="env 1 is 2, outside the table's 2"):
        rl.terms.TableReward(np.zeros(2))(tr)


finite = st.floats(-5, 5, allow_nan=False, allow_infinity=False)


@settings(max_examples=50, deadline=None)
@given(
    w=arrays(np.float64, 3, elements=finite),
    w2=arrays(np.float64, 3, elements=finite),
    c=finite,
)
def test_composition_is_linear_in_the_weights(w, w2, c):
    terms = {
        "task": rl.terms.EnvReward(),
        "effort": rl.terms.ActionCost(0.3),
        "shaping": rl.PotentialShaping(lambda o: o[..., 0] * o[..., 1], gamma=0.9),
    }
    names = list(terms)

    def total(weights):
        return rl.Reward(terms, dict(zip(names, weights, strict=True))).evaluate(TR)[0]

    np.testing.assert_allclose(total(w + c * w2), total(w) + c * total(w2), rtol=1e-9, atol=1e-9)
    _, values = rl.Reward(terms, dict(zip(names, w, strict=True))).evaluate(TR)
    np.testing.assert_allclose(
        total(w), sum(wi * values[n] for wi, n in zip(w, names, strict=True)), atol=1e-12
    )


def test_reward_mapping_helpers():
    reward = rl.Reward(
        {"task": rl.terms.EnvReward(), "effort": rl.terms.ActionCost()}, weights={"effort": 0.5}
    )
    assert reward.names == ["task", "effort"] and len(reward) == 2
    assert reward.with_weights(effort=0.0).weights == {"task": 1.0, "effort": 0.0}
    assert reward.without("effort").names == ["task"]
    with pytest.raises(rl.errors.UnknownTermError, match=r"'efort'.*\['task', 'effort'\]"):
        reward.without("efort")
    func = rl.Reward({"custom": lambda tr: tr.env_reward * 2})
    assert func.evaluate(TR)[0].tolist() == [3.0, -4.0]


def test_templates():
    goal = rl.templates.goal_reaching(
        position=[0, 1], goal=[0.5, 1.0], gamma=0.9, success_bonus=2.0, effort_scale=0.1
    )
    total, values = goal.evaluate(TR)
    # env 0: success 2 + shaping γ·0 (terminated) − (−0.5) + effort −0.1·5
    assert values["success"].tolist() == [2.0, 0.0]
    assert values["distance"][0] == pytest.approx(0.5)
    assert values["distance"][1] == pytest.approx(0.9 * -np.hypot(0.5, 2.0) + np.hypot(1.5, 2.0))
    assert total[0] == pytest.approx(2.0 + 0.5 - 0.5)
    loco = rl.templates.locomotion(
        0, dt=0.5, alive_bonus=0.1, effort_scale=0.01, upright=lambda o: o[:, 1] > 0
    )
    _, values = loco.evaluate(TR)
    assert values["forward"].tolist() == [1.0, -2.0]
    assert values["alive"].tolist() == [0.1, 0.1]
    assert loco.names == ["forward", "alive", "effort"]
    discrete = rl.templates.locomotion(0, effort_scale=None)  # no L2 cost of an action index
    assert discrete.names == ["forward", "alive"]
    with pytest.raises(rl.errors.InvalidParameterError, match=r"\['energy'\] have no weight"):
        rl.templates.multi_objective(
            {"task": rl.terms.EnvReward(), "energy": rl.terms.ActionCost()}, {"task": 1.0}
        )


def test_discrete_action_cost_table():
    tr = Transition.single(0, 2, 0, 0.0, False, False)
    assert rl.terms.ActionCost(0.5, costs=[0.0, 1.0, 3.0])(tr).tolist() == [-1.5]
    with pytest.raises(rl.errors.EnvInterfaceError, match="action 2 of env 0 has no entry"):
        rl.terms.ActionCost(costs=[0.0, 1.0])(tr)
    with pytest.raises(rl.errors.InvalidParameterError, match="costs must be"):
        rl.terms.ActionCost(costs=[-1.0])
