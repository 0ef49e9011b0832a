"""The reward pipeline: its two loop shapes agree, normalizers by protocol, term failures named."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode, SyncVectorEnv
from scripted import make_drift

import rewardlab as rl
from rewardlab.errors import (
    EnvInterfaceError,
    InvalidParameterError,
    NonFiniteRewardError,
    TermEvaluationError,
    TermShapeError,
)
from rewardlab.normalize import Normalizer
from rewardlab.pipeline import RewardPipeline
from rewardlab.shaping.potentials import TimePotential
from rewardlab.transition import InfoView, batch1


def rich_reward() -> rl.Reward:
    """Every kind of term the single-env loop shape treats differently."""
    return rl.Reward(
        {
            "task": rl.terms.EnvReward(),
            "success": rl.terms.SuccessBonus(bonus=2.0),
            "shaping": rl.PotentialShaping(lambda o: -np.abs(o[..., 0] - 2.0), gamma=0.9),
            "timed": rl.PotentialShaping(TimePotential(lambda o, t: o[..., 1] - 0.1 * t), 0.9),
            "effort": rl.terms.ActionCost(scale=0.1),
            "smooth": rl.terms.ActionSmoothness(scale=0.05),
            "fn": lambda tr: 0.5 * tr.next_obs[:, 0],
        },
        weights={"shaping": 3.0, "effort": 0.5, "timed": -0.7},
    )


def rollout(seed: int, n_steps: int) -> list[tuple]:
    """(obs, action, next_obs, reward, terminated, truncated, info) of a drift env, with resets."""
    env = make_drift()
    obs, _ = env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n_steps):
        a = rng.uniform(-1, 1, size=1)
        next_obs, r, terminated, truncated, info = env.step(a)
        out.append((obs, a, next_obs, float(r), bool(terminated), bool(truncated), info))
        obs = env.reset()[0] if terminated or truncated else next_obs
    return out


NORMALIZERS = [
    lambda: None,
    lambda: rl.ReturnScaling(0.9),
    lambda: rl.ReturnScaling(0.9, semantics="gymnasium"),
    lambda: rl.ReturnScaling(0.9, semantics="sb3", clip=0.5),
    lambda: rl.ReturnScaling(0.9, accumulator_dtype="float32"),
    lambda: rl.RewardZScore(clip=1.0),
]


@pytest.mark.parametrize("make_norm", NORMALIZERS)
def test_single_env_loop_shape_equals_the_batched_one(make_norm):
    """step_single (Python scalars) and step (arrays, N = 1) give the same numbers."""
    fast = RewardPipeline(rich_reward(), normalize=make_norm(), clip=(-3.0, 3.0))
    batched = RewardPipeline(rich_reward(), normalize=make_norm(), clip=(-3.0, 3.0))
    fast.bind(1)
    batched.bind(1)
    ended = 0
    for obs, a, next_obs, r, term, trunc, info in rollout(0, 60):
        reward, raw, terms, episode = fast.step_single(
            batch1(obs), batch1(a), batch1(next_obs), r, term, trunc, info
        )
        out = batched.step(
            batch1(obs),
            batch1(a),
            batch1(next_obs),
            np.array([r]),
            np.array([term]),
            np.array([trunc]),
            InfoView(info, "single", 1),
        )
        assert list(terms) == list(out.terms)  # the names, in the reward's order
        values = list(terms.values())
        assert values == [float(v[0]) for v in out.terms.values()]  # the terms: bit for bit
        # the weighted sum: Python's left-to-right sum against np.dot
        assert raw == pytest.approx(float(out.raw[0]), rel=1e-14, abs=1e-14)
        assert reward == pytest.approx(float(out.reward[0]), rel=1e-12, abs=1e-12)
        assert (episode is not None) == bool(out.done[0])
        if episode is not None:
            ended += 1
            assert list(episode) == list(out.episode_terms)
            assert list(episode.values()) == pytest.approx(
                [float(v[0]) for v in out.episode_terms.values()]
            )
    assert ended >= 5
    if fast.normalizer is not None:
        a, b = fast.normalizer.state_dict(), batched.normalizer.state_dict()
        assert a["stats"] == pytest.approx(b["stats"], rel=1e-12)
        if "accumulator" in a:
            assert a["accumulator"] == pytest.approx(b["accumulator"], rel=1e-12)


def test_single_env_shortcuts_equal_the_batched_terms():
    """The terms step_single evaluates without a Transition (the env reward, potential shaping
    from its cache, a discrete action-cost table) give step()'s values bit for bit, episode
    ends and CartPole's discrete actions included."""

    def make() -> rl.Reward:
        return rl.Reward(
            {
                "task": rl.terms.EnvReward(),
                "shaping": rl.PotentialShaping(lambda o: -np.abs(o[..., 2]), gamma=0.99),
                "effort": rl.terms.ActionCost(scale=0.01, costs=[1.0, 3.0]),
            },
            weights={"effort": 2.0},
        )

    fast = RewardPipeline(make(), normalize=rl.ReturnScaling(0.99))
    batched = RewardPipeline(make(), normalize=rl.ReturnScaling(0.99))
    fast.bind(1)
    batched.bind(1)
    assert not fast._plan1_needs_tr  # every term takes a shortcut: no Transition is built
    env = gym.make("CartPole-v1")
    obs, _ = env.reset(seed=3)
    rng = np.random.default_rng(3)
    ended = 0
    for _ in range(150):
        a = int(rng.integers(0, 2))
        next_obs, r, term, trunc, info = env.step(a)
        reward, raw, terms, episode = fast.step_single(
            batch1(obs), batch1(a), batch1(next_obs), float(r), term, trunc, info
        )
        out = batched.step(
            batch1(obs),
            batch1(a),
            batch1(next_obs),
            np.array([float(r)]),
            np.array([term]),
            np.array([trunc]),
            InfoView(info, "single", 1),
        )
        values = list(terms.values())
        assert values == [float(v[0]) for v in out.terms.values()]
        assert values[2] == -0.01 * (1.0, 3.0)[a]
        assert raw == pytest.approx(float(out.raw[0]), rel=1e-14, abs=1e-14)
        assert reward == pytest.approx(float(out.reward[0]), rel=1e-12, abs=1e-12)
        assert (episode is not None) == bool(out.done[0])
        if episode is not None:
            ended += 1
            assert list(episode) == list(out.episode_terms)
            assert list(episode.values()) == pytest.approx(
                [float(v[0]) for v in out.episode_terms.values()]
            )
        obs = env.reset()[0] if term or trunc else next_obs
    assert ended >= 3


def test_action_cost_one_declines_what_it_cannot_look_up():
    cost = rl.terms.ActionCost(scale=0.5, costs=[0.0, 2.0])
    assert cost.cost_one(np.array([1])) == -1.0
    assert cost.cost_one(np.array([2])) is None  # outside the table: the checked path raises
    assert cost.cost_one(np.array([-1])) is None
    assert cost.cost_one(np.array([1.0])) is None  # not an index
    assert rl.terms.ActionCost(scale=0.5).cost_one(np.array([1])) is None  # no table


@pytest.mark.parametrize("engine", ["numpy", "auto"])
def test_the_two_loop_shapes_share_one_state(engine):
    """Alternating step_single and step on one pipeline equals running step alone: the episode
    step and sums step_single keeps as Python scalars reach step() (the Φ(s, t) term reads t)."""
    mixed = RewardPipeline(rich_reward(), normalize=rl.ReturnScaling(0.9), engine=engine)
    ref = RewardPipeline(rich_reward(), normalize=rl.ReturnScaling(0.9), engine="numpy")
    mixed.bind(1)
    ref.bind(1)
    for k, (obs, a, next_obs, r, term, trunc, info) in enumerate(rollout(1, 40)):
        args = (batch1(obs), batch1(a), batch1(next_obs))
        arrays = (np.array([r]), np.array([term]), np.array([trunc]), InfoView(info, "single", 1))
        out = ref.step(*args, *arrays)
        if k % 3 == 0:
            got = mixed.step(*args, *arrays)
            reward, episode = float(got.reward[0]), got.episode_terms or None
            terms = {name: float(v[0]) for name, v in got.terms.items()}
            if episode is not None:
                episode = {name: float(v[0]) for name, v in episode.items()}
        else:
            reward, _, terms, episode = mixed.step_single(*args, r, term, trunc, info)
        assert terms == pytest.approx({name: float(v[0]) for name, v in out.terms.items()})
        assert reward == pytest.approx(float(out.reward[0]), rel=1e-12)
        if out.done[0]:
            assert list(episode) == list(out.episode_terms)
            assert list(episode.values()) == pytest.approx(
                [float(v[0]) for v in out.episode_terms.values()]
            )
        else:
            assert episode is None


def test_step_single_refuses_a_batch_pipeline():
    pipe = RewardPipeline(rl.Reward({"task": rl.terms.EnvReward()}))
    pipe.bind(2)
    with pytest.raises(EnvInterfaceError, match="bound to 2"):
        z = np.zeros((1, 1))
        pipe.step_single(z, z, z, 0.0, False, False, {})


class Halve:
    """A user normalizer with the protocol: r / 2, counting explicit resets."""

    def __init__(self) -> None:
        self.resets = 0

    def normalize(self, reward, terminated, truncated, valid=None):
        return reward / 2.0

    def reset_returns(self, mask=None):
        self.resets += 1


def test_rewardlab_normalizers_satisfy_the_protocol():
    assert isinstance(rl.ReturnScaling(), Normalizer)
    assert isinstance(rl.RewardZScore(), Normalizer)
    assert isinstance(Halve(), Normalizer)


@pytest.mark.parametrize("vector", [False, True])
def test_a_user_normalizer_with_the_protocol_works(vector):
    reward = rl.Reward({"task": rl.terms.EnvReward()})
    norm = Halve()
    if vector:
        env = rl.wrap(gym.make_vec("CartPole-v1", num_envs=2), reward, normalize=norm, lint=False)
    else:
        env = rl.wrap(gym.make("CartPole-v1"), reward, normalize=norm, lint=False)
    env.reset(seed=0)
    assert norm.resets == 1
    action = env.action_space.sample()
    _, r, *_ = env.step(action)
    np.testing.assert_array_equal(r, 0.5 if not vector else [0.5, 0.5])


def test_a_normalizer_without_the_protocol_is_refused_naming_what_is_missing():
    class NoReset:
        def normalize(self, reward, terminated, truncated, valid=None):
            return reward

    with pytest.raises(InvalidParameterError, match="lacks reset_returns"):
        RewardPipeline(rl.Reward({"task": rl.terms.EnvReward()}), normalize=NoReset())


@pytest.mark.parametrize(
    ("output", "error", "match"),
    [
        (lambda r: np.concatenate([r, r]), TermShapeError, r"returned shape \(2,\) for 1 envs"),
        (lambda r: r * np.nan, NonFiniteRewardError, "returned nan for env 0"),
    ],
)
def test_a_user_normalizers_output_is_checked(output, error, match):
    class Bad(Halve):
        def normalize(self, reward, terminated, truncated, valid=None):
            return output(reward)

    reward = rl.Reward({"task": rl.terms.EnvReward()})
    env = rl.wrap(make_drift(), reward, normalize=Bad(), lint=False)
    env.reset(seed=0)
    with pytest.raises(error, match=match):
        env.step(np.zeros(1))


def failing_reward(where: str, at_step: int) -> rl.Reward:
    def term(tr):
        if tr.t.max() >= at_step:
            raise ZeroDivisionError("boom")
        return np.zeros(tr.num_envs)

    calls = [0]

    def potential(obs):  # evaluated for s_0 and s_1 on step 0, then once per step
        calls[0] += 1
        if where == "potential" and calls[0] == at_step + 2:
            raise ZeroDivisionError("boom")
        return np.zeros(obs.shape[0])

    terms = {"task": rl.terms.EnvReward(), "shaping": rl.PotentialShaping(potential, 0.9)}
    if where == "term":
        terms["mine"] = term
    return rl.Reward(terms)


def _make(kind: str, reward: rl.Reward):
    if kind == "single":
        return rl.wrap(gym.make("CartPole-v1"), reward, lint=False)
    if kind == "vector":
        envs = SyncVectorEnv(
            [lambda: gym.make("CartPole-v1")] * 3, autoreset_mode=AutoresetMode.SAME_STEP
        )
        return rl.wrap(envs, reward, lint=False)
    pytest.importorskip("stable_baselines3")
    from stable_baselines3.common.vec_env import DummyVecEnv

    return rl.wrap(DummyVecEnv([lambda: gym.make("CartPole-v1")] * 3), reward, lint=False)


@pytest.mark.parametrize("kind", ["single", "vector", "sb3"])
@pytest.mark.parametrize("where", ["term", "potential"])
def test_an_exception_in_a_term_names_the_term_the_env_and_the_step(kind, where):
    env = _make(kind, failing_reward(where, at_step=3))
    if kind == "sb3":
        env.reset()
    else:
        env.reset(seed=0)
    actions = [0, 1, 0, 1, 0]
    name = "mine" if where == "term" else "shaping"
    with pytest.raises(TermEvaluationError) as info:
        for a in actions:
            env.step(a if kind == "single" else np.full(3, a))
    msg = str(info.value)
    assert f"term {name!r}" in msg and "ZeroDivisionError" in msg and "boom" in msg
    if where == "potential":
        assert "potential" in msg
    if kind == "single":
        assert "env 0, episode step 3" in msg
    else:
        assert "the batch of 3 envs" in msg and "episode steps [3, 3, 3]" in msg
    assert isinstance(info.value.__cause__, ZeroDivisionError)


def test_a_rewardlab_error_inside_a_term_keeps_its_type_and_gains_where():
    reward = rl.Reward({"effort": rl.terms.ActionCost(costs=[0.0, 1.0])})
    env = rl.wrap(gym.make("CartPole-v1"), reward, lint=False)
    env.reset(seed=0)
    env.step(1)
    env.unwrapped.action_space = gym.spaces.Discrete(3)  # let an out-of-table action through
    where = r"term 'effort' at env 0, episode step 1: .*action 2"
    with pytest.raises(EnvInterfaceError, match=where):
        env.step(2)


def test_one_term_object_in_two_rewards_keeps_both_names():
    shared = rl.PotentialShaping(lambda obs: np.zeros(3), gamma=0.9)  # wrong shape for 1 env
    first = rl.Reward({"first": shared})
    second = rl.Reward({"second": shared})
    for reward, name in ((first, "first"), (second, "second")):
        env = rl.wrap(make_drift(), reward, lint=False)
        env.reset(seed=0)
        where = "at env 0, episode step 0: the potential"
        with pytest.raises(TermShapeError, match=f"^term '{name}' {where}"):
            env.step(np.zeros(1))
    assert first.names == ["first"] and second.names == ["second"]
