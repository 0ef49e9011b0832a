"""Potential-based shaping: hand-computed values, and the telescoping identity at episode ends."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode, SyncVectorEnv
from hypothesis import given, settings
from hypothesis import strategies as st
from scripted import ReplayEnv

import rewardlab as rl
from rewardlab.transition import Transition

GAMMA = 0.9


def phi(obs):
    return obs[..., 0]


def shaping_reward_only(gamma: float = GAMMA) -> rl.Reward:
    return rl.Reward({"shaping": rl.PotentialShaping(phi, gamma=gamma)})


def test_shaping_arithmetic_is_0505_not_0495():
    term = rl.PotentialShaping(phi, gamma=0.99)
    tr = Transition.single(np.array([-1.0]), 0, np.array([-0.5]), 0.0, False, False)
    assert term(tr)[0] == pytest.approx(0.505, abs=1e-12)


def test_terminal_potential_is_zero_and_truncation_uses_final_obs():
    term = rl.PotentialShaping(phi, gamma=0.5)
    s, s2 = np.array([2.0]), np.array([8.0])
    terminated = Transition.single(s, 0, s2, 0.0, True, False)
    truncated = Transition.single(s, 0, s2, 0.0, False, True)
    assert term(terminated)[0] == pytest.approx(-2.0)  # 0.5·0 − 2
    assert term(truncated)[0] == pytest.approx(2.0)  # 0.5·8 − 2


def test_nan_potential_at_terminal_state_is_ignored():
    term = rl.PotentialShaping(lambda o: np.where(o[..., 0] > 5, np.nan, o[..., 0]), gamma=0.5)
    tr = Transition.single(np.array([2.0]), 0, np.array([8.0]), 0.0, True, False)
    assert term(tr)[0] == pytest.approx(-2.0)


def test_time_dependent_potential_uses_t_and_t_plus_1():
    pot = rl.TimePotential(lambda obs, t: obs[..., 0] + 10.0 * t)
    term = rl.PotentialShaping(pot, gamma=0.5)
    tr = Transition.single(np.array([1.0]), 0, np.array([3.0]), 0.0, False, False, t=2)
    # 0.5·(3 + 10·3) − (1 + 10·2) = 16.5 − 21
    assert term(tr)[0] == pytest.approx(-4.5)


def test_table_and_distance_potentials():
    table = rl.TablePotential([0.0, -1.0, -3.0])
    term = rl.PotentialShaping(table, gamma=0.9)
    tr = Transition.single(2, 0, 1, 0.0, False, False)
    assert term(tr)[0] == pytest.approx(0.9 * -1.0 + 3.0)
    dist = rl.NegativeDistance(position=[0, 1], goal=[0.0, 0.0], ord=1, scale=2.0)
    assert dist(np.array([[1.0, -2.0]]), np.zeros(1, int)).tolist() == [-6.0]
    goal_in_obs = rl.NegativeDistance(position=[0, 1], goal=lambda o: o[..., 2:4])
    assert goal_in_obs(np.array([[0.0, 0.0, 3.0, 4.0]]), np.zeros(1, int)).tolist() == [-5.0]


# --- the telescoping identity, property-tested -------------------------------------------------

episodes_st = st.lists(
    st.fixed_dictionaries(
        {
            "length": st.integers(1, 6),
            "values": st.lists(st.floats(-10, 10, allow_nan=False), min_size=7, max_size=7),
            "rewards": st.lists(st.floats(-1, 1, allow_nan=False), min_size=6, max_size=6),
            "end": st.sampled_from(["terminated", "truncated"]),
        }
    ),
    min_size=1,
    max_size=3,
)


def _episodes(spec):
    return [
        {
            "obs": e["values"][: e["length"] + 1],
            "rewards": e["rewards"][: e["length"]],
            "end": e["end"],
        }
        for e in spec
    ]


def expected_shaped_return(ep, gamma=GAMMA):
    """−Φ(s_0) if terminated, γ^T·Φ(s_T) − Φ(s_0) if truncated at T."""
    t_len = len(ep["rewards"])
    if ep["end"] == "terminated":
        return -ep["obs"][0]
    return gamma**t_len * ep["obs"][t_len] - ep["obs"][0]


@settings(max_examples=60, deadline=None)
@given(episodes_st)
def test_telescoping_single_env(spec):
    eps = _episodes(spec)
    env = rl.wrap(ReplayEnv(eps), shaping_reward_only(), learner_gamma=GAMMA)
    for ep in eps:
        env.reset()
        total, undiscounted, t, done = 0.0, 0.0, 0, False
        while not done:
            _, r, terminated, truncated, info = env.step(np.zeros(1))
            assert info["reward_terms"]["shaping"] == r
            total += GAMMA**t * r
            undiscounted += r
            t += 1
            done = terminated or truncated
        assert total == pytest.approx(expected_shaped_return(ep), abs=1e-9)
        assert info["episode_reward_terms"]["shaping"] == pytest.approx(undiscounted, abs=1e-12)


@pytest.mark.parametrize("mode", [AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP])
@settings(max_examples=40, deadline=None)
@given(data=st.data())
def test_telescoping_vector_env_autoreset(mode, data):
    """Each sub-env replays several episodes back to back through the vector env's autoreset."""
    per_env = [_episodes(data.draw(episodes_st)) for _ in range(3)]
    envs = SyncVectorEnv([lambda e=e: ReplayEnv(e) for e in per_env], autoreset_mode=mode)
    wrapped = rl.wrap(envs, shaping_reward_only(), learner_gamma=GAMMA)
    wrapped.reset()
    returns = [[] for _ in range(3)]
    acc = np.zeros(3)
    t = np.zeros(3, dtype=int)
    pending_reset = np.zeros(3, dtype=bool)
    target = [len(e) for e in per_env]
    for _ in range(200):
        if all(len(returns[i]) >= target[i] for i in range(3)):
            break
        _, r, terminated, truncated, info = wrapped.step(np.zeros((3, 1)))
        for i in range(3):
            if mode == AutoresetMode.NEXT_STEP and pending_reset[i]:
                assert r[i] == 0.0  # the autoreset step carries no transition and no shaping
                continue
            acc[i] += GAMMA ** t[i] * r[i]
            t[i] += 1
            if terminated[i] or truncated[i]:
                returns[i].append(acc[i])
                assert info["_episode_reward_terms"][i]
                acc[i], t[i] = 0.0, 0
        pending_reset = terminated | truncated
    for i in range(3):
        expected = [expected_shaped_return(ep) for ep in per_env[i]]
        assert returns[i][: len(expected)] == pytest.approx(expected, abs=1e-9)


def test_learned_potential_changing_during_training_still_telescopes():
    """Each state keeps the potential it had when reached (dynamic shaping)."""
    calls = {"n": 0}

    def drifting(obs):
        calls["n"] += 1
        return obs[..., 0] + calls["n"]  # a different function at every call

    eps = [{"obs": [1.0, 2.0, 3.0, 4.0], "rewards": [0.0, 0.0, 0.0], "end": "truncated"}]
    env = rl.wrap(ReplayEnv(eps), rl.Reward({"s": rl.PotentialShaping(drifting, 0.9)}))
    env.reset()
    total = 0.0
    for t in range(3):
        _, r, *_ = env.step(np.zeros(1))
        total += 0.9**t * r
    # potentials evaluated once each: Φ(s0) = 1+1, Φ(s1) = 2+2, Φ(s2) = 3+3, Φ(s3) = 4+4
    assert calls["n"] == 4
    assert total == pytest.approx(0.9**3 * 8.0 - 2.0, abs=1e-12)


def test_wrong_shape_potential_fails_at_first_step_with_shapes():
    env = rl.wrap(
        gym.make("CartPole-v1"),
        rl.Reward({"progress": rl.PotentialShaping(lambda o: o[..., :2], gamma=0.99)}),
        learner_gamma=0.99,
    )
    env.reset(seed=0)
    with pytest.raises(rl.errors.TermShapeError, match=r"'progress'.*shape \(1, 2\).*\(1,\)"):
        env.step(0)
