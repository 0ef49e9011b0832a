"""The vector wrappers' lean lane (``RewardPipeline.step_vector``) gives ``step()``'s numbers,
state and errors: the autoreset mask kept by the kernel, Φ(s_t) filled after a reset, the env's
own dtypes, and the fallbacks where the lane does not apply."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("numba")

import rewardlab as rl
from rewardlab.errors import EnvInterfaceError, NonFiniteRewardError, TermEvaluationError
from rewardlab.pipeline import RewardPipeline
from rewardlab.shaping.potentials import TimePotential
from rewardlab.transition import InfoView


def lean_reward(costs=(1.0, 3.0)) -> rl.Reward:
    """Every term has a kernel row: two shaping terms (one of them Φ(s, t)) and a table."""
    return rl.Reward(
        {
            "task": rl.terms.EnvReward(),
            "shaping": rl.PotentialShaping(lambda o: -np.abs(o[..., 2]), gamma=0.99),
            "timed": rl.PotentialShaping(TimePotential(lambda o, t: o[..., 1] - 0.1 * t), 0.99),
            "effort": rl.terms.ActionCost(scale=0.01, costs=list(costs)),
        },
        weights={"effort": 2.0, "timed": -0.5},
    )


def one_shaping_reward() -> rl.Reward:
    return rl.Reward(
        {
            "task": rl.terms.EnvReward(),
            "shaping": rl.PotentialShaping(lambda o: -np.abs(o[..., 2]), gamma=0.99),
            "effort": rl.terms.ActionCost(scale=0.01, costs=[1.0, 1.0]),
        }
    )


NORMALIZERS = [
    lambda: None,
    lambda: rl.ReturnScaling(0.99),
    lambda: rl.ReturnScaling(0.9, semantics="gymnasium", clip=(-2.0, 2.0)),
    lambda: rl.ReturnScaling(0.9, semantics="sb3"),
]


def env_steps(seed: int, n: int, steps: int, reward_dtype=np.float32):
    """What a NEXT_STEP vector env returns: random obs, flags, float32 rewards."""
    rng = np.random.default_rng(seed)
    for _ in range(steps):
        obs = rng.standard_normal((n, 4))
        action = rng.integers(0, 2, size=n)
        reward = rng.normal(1.0, 2.0, size=n).astype(reward_dtype)
        terminated = rng.random(n) < 0.1
        truncated = ~terminated & (rng.random(n) < 0.05)
        yield obs, action, reward, terminated, truncated


@pytest.mark.parametrize("make_norm", NORMALIZERS)
@pytest.mark.parametrize("make_reward", [lean_reward, one_shaping_reward])
@pytest.mark.parametrize("n", [1, 6, 300])
def test_the_lane_equals_the_numpy_path_with_next_step_autoreset(make_norm, make_reward, n):
    lane = RewardPipeline(make_reward(), normalize=make_norm(), clip=(-3.0, 3.0), engine="numba")
    plain = RewardPipeline(make_reward(), normalize=make_norm(), clip=(-3.0, 3.0), engine="numpy")
    lane.bind(n)
    plain.bind(n)
    autoreset = np.zeros(n, dtype=bool)  # the wrapper's mask, kept by the kernel
    pending = np.zeros(n, dtype=bool)  # the same, kept here
    obs = np.random.default_rng(n).standard_normal((n, 4))
    ended = 0
    for k, (next_obs, action, r, term, trunc) in enumerate(env_steps(n, n, 80)):
        if k == 30:  # an explicit reset of some envs: Φ(s_t) is missing there (NEED_PHI)
            mask = np.arange(n) % 2 == 0
            lane.reset(mask, returns=True)
            plain.reset(mask, returns=True)
            autoreset[mask] = False
            pending[mask] = False
        if k == 60 and lane.normalizer is not None:
            lane.normalizer.freeze()
            plain.normalizer.freeze()
        got = lane.step_vector(obs, action, next_obs, r, term, trunc, {}, autoreset)
        valid = ~pending if pending.any() else None
        want = plain.step(
            obs, action, next_obs, r.astype(np.float64), term, trunc,
            InfoView({}, "vector", n), valid,
        )  # fmt: skip
        pending = term | trunc
        assert got is not None
        reward, raw, terms, env, done, episode = got
        np.testing.assert_allclose(reward, want.reward, rtol=1e-12, atol=1e-13)
        np.testing.assert_allclose(raw, want.raw, rtol=1e-12, atol=1e-13)
        assert list(terms) == list(want.terms)
        for name in terms:
            np.testing.assert_array_equal(terms[name], want.terms[name])
        np.testing.assert_array_equal(env, r.astype(np.float64))
        assert env.dtype == np.float64
        np.testing.assert_array_equal(autoreset, pending)
        if done is None:
            assert not want.done.any() and episode == {}
        else:
            np.testing.assert_array_equal(done, want.done)
            ended += int(done.sum())
            for name in episode:
                np.testing.assert_allclose(
                    episode[name][done], want.episode_terms[name][done], rtol=1e-12
                )
        obs = next_obs
    assert ended >= 5
    np.testing.assert_array_equal(lane._t, plain._t)
    np.testing.assert_allclose(lane._sums, plain._sums, rtol=1e-12)
    assert lane.global_step == plain.global_step == 80
    if lane.normalizer is not None:
        sa, sb = lane.normalizer.state_dict(), plain.normalizer.state_dict()
        assert sa["stats"] == pytest.approx(sb["stats"], rel=1e-12)
        assert sa["accumulator"] == pytest.approx(sb["accumulator"], rel=1e-12)


def test_without_an_autoreset_mask_every_step_is_a_transition():
    lane = RewardPipeline(lean_reward(), normalize=rl.ReturnScaling(0.99), engine="numba")
    plain = RewardPipeline(lean_reward(), normalize=rl.ReturnScaling(0.99), engine="numpy")
    lane.bind(4)
    plain.bind(4)
    obs = np.zeros((4, 4))
    for next_obs, action, r, term, trunc in env_steps(3, 4, 30, reward_dtype=np.float64):
        got = lane.step_vector(obs, action, next_obs, r, term, trunc, {}, None)
        want = plain.step(obs, action, next_obs, r, term, trunc, InfoView({}, "vector", 4))
        assert got is not None
        np.testing.assert_allclose(got[0], want.reward, rtol=1e-12)
        obs = next_obs


def test_where_the_lane_does_not_apply_it_does_nothing():
    # a Transition term: the lane never applies
    mixed = rl.Reward({"task": rl.terms.EnvReward(), "fn": lambda tr: tr.env_reward * 0.5})
    pipe = RewardPipeline(mixed, engine="numba")
    pipe.bind(2)
    z, f = np.zeros((2, 4)), np.zeros(2, dtype=bool)
    assert pipe.step_vector(z, np.zeros(2, dtype=np.int64), z, np.ones(2), f, f, {}, None) is None
    # the NumPy engine: never
    numpy_pipe = RewardPipeline(lean_reward(), engine="numpy")
    numpy_pipe.bind(2)
    assert numpy_pipe.step_vector(z, np.zeros(2, np.int64), z, np.ones(2), f, f, {}, None) is None
    # an action the tables cannot take as is: None, and no state moved
    pipe = RewardPipeline(lean_reward(), normalize=rl.ReturnScaling(0.9), engine="numba")
    pipe.bind(2)
    mask = np.array([True, False])
    before = (pipe._t.copy(), pipe._sums.copy(), pipe.normalizer.state_dict())
    for action in (np.array([0, 1], dtype=np.int32), [0, 1], np.zeros((2, 1), dtype=np.int64)):
        assert pipe.step_vector(z, action, z, np.ones(2), f, f, {}, mask) is None
    assert mask.tolist() == [True, False] and pipe.global_step == 0
    assert pipe._t.tolist() == before[0].tolist() and (pipe._sums == before[1]).all()
    assert pipe.normalizer.state_dict() == before[2]


def test_bad_shapes_are_named():
    pipe = RewardPipeline(one_shaping_reward(), engine="numba")
    pipe.bind(3)
    z, f = np.zeros((3, 4)), np.zeros(3, dtype=bool)
    a = np.zeros(3, dtype=np.int64)
    with pytest.raises(EnvInterfaceError, match=r"rewards of shape \(2,\).*each must have shape"):
        pipe.step_vector(z, a, z, np.ones(2), f, f, {}, None)
    with pytest.raises(EnvInterfaceError, match=r"truncated of shape \(4,\)"):
        pipe.step_vector(z, a, z, np.ones(3), f, np.zeros(4, dtype=bool), {}, None)


def test_a_failing_potential_is_named_and_the_mask_still_follows_the_env():
    calls = []

    def flaky(obs):
        calls.append(1)
        if len(calls) == 3:
            raise ValueError("boom")
        return -np.abs(obs[..., 2])

    reward = rl.Reward({"task": rl.terms.EnvReward(), "shaping": rl.PotentialShaping(flaky, 0.9)})
    pipe = RewardPipeline(reward, engine="numba")
    pipe.bind(2)
    z, f = np.zeros((2, 4)), np.zeros(2, dtype=bool)
    mask = np.zeros(2, dtype=bool)
    term = np.array([True, False])
    pipe.step_vector(z, None, z, np.ones(2), f, f, {}, mask)
    with pytest.raises(TermEvaluationError, match=r"term 'shaping' \(potential .*\) raised") as e:
        pipe.step_vector(z, None, z, np.ones(2), term, f, {"k": 1}, mask)
    assert isinstance(e.value.__cause__, ValueError)
    assert mask.tolist() == [True, False]  # the env stepped: its next step is a reset step


def test_a_non_finite_value_is_the_numpy_paths_error_and_replacement():
    def spike(obs):
        return np.where(obs[..., 0] > 5.0, np.inf, 0.0)

    messages = []
    for engine in ("numba", "numpy"):
        reward = rl.Reward(
            {"task": rl.terms.EnvReward(), "shaping": rl.PotentialShaping(spike, 0.9)}
        )
        pipe = RewardPipeline(reward, engine=engine)
        pipe.bind(2)
        z, f = np.zeros((2, 4)), np.zeros(2, dtype=bool)
        hot = z.copy()
        hot[1, 0] = 9.0
        info = InfoView({}, "vector", 2)
        if engine == "numba":
            pipe.step_vector(z, None, z, np.ones(2), f, f, {}, None)
            with pytest.raises(NonFiniteRewardError) as err:
                pipe.step_vector(z, None, hot, np.ones(2), f, f, {}, None)
        else:
            pipe.step(z, None, z, np.ones(2), f, f, info)
            with pytest.raises(NonFiniteRewardError) as err:
                pipe.step(z, None, hot, np.ones(2), f, f, info)
        messages.append(str(err.value))
    assert messages[0] == messages[1]
    assert "term 'shaping' returned inf for env 1 at step 1" in messages[0]
    # on_nonfinite="zero": the same replaced values on both paths
    outs = []
    for engine in ("numba", "numpy"):
        reward = rl.Reward(
            {"task": rl.terms.EnvReward(), "shaping": rl.PotentialShaping(spike, 0.9)},
            on_nonfinite="zero",
        )
        pipe = RewardPipeline(reward, normalize=rl.ReturnScaling(0.9), engine=engine)
        pipe.bind(2)
        z, f = np.zeros((2, 4)), np.zeros(2, dtype=bool)
        hot = z.copy()
        hot[1, 0] = 9.0
        if engine == "numba":
            pipe.step_vector(z, None, z, np.ones(2), f, f, {}, None)
            got = pipe.step_vector(z, None, hot, np.ones(2), f, f, {}, None)
            assert got is not None
            outs.append((got[0], got[2]["shaping"]))
        else:
            info = InfoView({}, "vector", 2)
            pipe.step(z, None, z, np.ones(2), f, f, info)
            want = pipe.step(z, None, hot, np.ones(2), f, f, info)
            outs.append((want.reward, want.terms["shaping"]))
        assert pipe.nonfinite_count == 1
    np.testing.assert_array_equal(outs[0][1], [0.0, 0.0])
    np.testing.assert_allclose(outs[0][0], outs[1][0], rtol=1e-12)
    np.testing.assert_array_equal(outs[0][1], outs[1][1])


def test_a_replaced_potential_is_followed_by_the_lane():
    """The lone shaping term's function is re-read each step; a potential of t, set later,
    gets t + 1 (0 on reset steps) as on the NumPy path."""
    lane = RewardPipeline(one_shaping_reward(), engine="numba")
    plain = RewardPipeline(one_shaping_reward(), engine="numpy")
    lane.bind(5)
    plain.bind(5)
    autoreset = np.zeros(5, dtype=bool)
    pending = np.zeros(5, dtype=bool)
    obs = np.zeros((5, 4))
    for k, (next_obs, action, r, term, trunc) in enumerate(env_steps(11, 5, 40)):
        if k == 20:
            for p in (lane, plain):
                p.reward["shaping"].potential = TimePotential(lambda o, t: o[..., 0] + 0.5 * t)
        got = lane.step_vector(obs, action, next_obs, r, term, trunc, {}, autoreset)
        valid = ~pending if pending.any() else None
        want = plain.step(obs, action, next_obs, r.astype(np.float64), term, trunc,
                          InfoView({}, "vector", 5), valid)  # fmt: skip
        pending = term | trunc
        assert got is not None
        np.testing.assert_array_equal(got[2]["shaping"], want.terms["shaping"])
        obs = next_obs


def test_constants_the_fused_step_packs_are_read_only():
    cost = rl.terms.ActionCost(scale=0.5, costs=[1.0, 2.0])
    shaping = rl.PotentialShaping(lambda o: o[..., 0], gamma=0.9)
    with pytest.raises(AttributeError):
        cost.scale = 2.0  # type: ignore[misc]
    with pytest.raises(AttributeError):
        cost.costs = np.array([3.0, 4.0])  # type: ignore[misc]
    with pytest.raises(ValueError, match="read-only"):
        cost.costs[0] = 9.0  # type: ignore[index]
    with pytest.raises(ValueError, match="read-only"):
        cost.action_table()[0] = 9.0
    with pytest.raises(AttributeError):
        shaping.gamma = 0.5  # type: ignore[misc]
    assert cost.action_table().tolist() == [-0.5, -1.0]
    assert (cost.scale, shaping.gamma) == (0.5, 0.9)
    assert rl.terms.ActionCost(scale=2.0).costs is None
    mine = np.array([1.0, 2.0])
    rl.terms.ActionCost(costs=mine)
    mine[0] = 5.0  # the user's own array is copied, not frozen
    with pytest.raises(rl.errors.InvalidParameterError, match="no costs= table"):
        rl.terms.ActionCost(scale=2.0).action_table()
