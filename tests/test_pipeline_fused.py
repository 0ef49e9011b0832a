"""The fused batched step (one numba kernel per step) gives the NumPy path's numbers and errors."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

pytest.importorskip("numba")

import rewardlab as rl
from rewardlab.errors import (
    EnvInterfaceError,
    InvalidParameterError,
    NonFiniteRewardError,
    NonFiniteRewardWarning,
    TermEvaluationError,
)
from rewardlab.pipeline import RewardPipeline
from rewardlab.pipeline_numba import pairwise_sum
from rewardlab.shaping.potentials import TimePotential
from rewardlab.transition import InfoView


def test_pairwise_sum_is_numpys_sum_bit_for_bit():
    rng = np.random.default_rng(0)
    for n in [*range(1, 140), 255, 256, 257, 300, 1000, 1029, 4096, 70001]:
        x = rng.standard_normal(n) * 10.0 ** rng.uniform(-4, 4, n)
        padded = np.concatenate([np.full(3, np.nan), x])
        assert pairwise_sum(padded, 3, n) == np.add.reduce(x), n


def cartpole_reward() -> rl.Reward:
    """The benchmark's reward: every term has a kernel row (no Transition is built)."""
    return rl.Reward(
        {
            "task": rl.terms.EnvReward(),
            "shaping": rl.PotentialShaping(lambda o: -np.abs(o[..., 2]), gamma=0.99),
            "effort": rl.terms.ActionCost(scale=0.01, costs=[1.0, 3.0]),
        },
        weights={"effort": 2.0},
    )


def mixed_reward() -> rl.Reward:
    """Kernel rows (two shaping terms, one with Φ(s, t), a table) beside Transition terms."""
    return rl.Reward(
        {
            "task": rl.terms.EnvReward(),
            "shaping": rl.PotentialShaping(lambda o: -np.abs(o[..., 0] - 0.5), gamma=0.9),
            "timed": rl.PotentialShaping(TimePotential(lambda o, t: o[..., 1] - 0.1 * t), 0.9),
            "effort": rl.terms.ActionCost(scale=0.5, costs=[0.0, 1.0, 2.5]),
            "alive": rl.terms.AliveBonus(0.01),
            "fn": lambda tr: 0.5 * tr.next_obs[:, 0] * (tr.t + 1),
        },
        weights={"shaping": 3.0, "timed": -0.7, "fn": 0.25},
    )


def batches(seed: int, n: int, steps: int, autoreset: bool):
    """Random steps with episode ends; ``valid`` False on the step after an end (NEXT_STEP)."""
    rng = np.random.default_rng(seed)
    obs = rng.standard_normal((n, 4))
    pending = np.zeros(n, dtype=bool)
    for _ in range(steps):
        next_obs = rng.standard_normal((n, 4))
        action = rng.integers(0, 2, size=n)
        reward = rng.normal(1.0, 2.0, size=n)
        terminated = rng.random(n) < 0.08
        truncated = ~terminated & (rng.random(n) < 0.05)
        valid = ~pending if autoreset and pending.any() else None
        yield obs, action, next_obs, reward, terminated, truncated, valid
        pending = terminated | truncated
        obs = next_obs


NORMALIZERS = [
    lambda: None,
    lambda: rl.ReturnScaling(0.9),
    lambda: rl.ReturnScaling(0.9, semantics="gymnasium"),
    lambda: rl.ReturnScaling(0.9, semantics="sb3", clip=0.5),
    lambda: rl.ReturnScaling(0.99, clip=(-2.0, 3.0)),
]


def assert_same(a, b, rel=1e-12):
    np.testing.assert_allclose(a.reward, b.reward, rtol=rel, atol=1e-13)
    np.testing.assert_allclose(a.raw, b.raw, rtol=rel, atol=1e-13)
    assert list(a.terms) == list(b.terms)
    for name in a.terms:
        np.testing.assert_array_equal(a.terms[name], b.terms[name])  # the terms: bit for bit
    np.testing.assert_array_equal(a.done, b.done)
    assert list(a.episode_terms) == list(b.episode_terms)
    for name in a.episode_terms:
        np.testing.assert_allclose(
            a.episode_terms[name][a.done], b.episode_terms[name][b.done], rtol=rel
        )


@pytest.mark.parametrize("make_norm", NORMALIZERS)
@pytest.mark.parametrize("make_reward", [cartpole_reward, mixed_reward])
@pytest.mark.parametrize("n", [1, 5, 200])
@pytest.mark.parametrize("autoreset", [True, False])
def test_fused_step_equals_the_numpy_path(make_norm, make_reward, n, autoreset):
    fused = RewardPipeline(make_reward(), normalize=make_norm(), clip=(-4.0, 4.0), engine="numba")
    plain = RewardPipeline(make_reward(), normalize=make_norm(), clip=(-4.0, 4.0), engine="numpy")
    fused.bind(n)
    plain.bind(n)
    assert fused.uses_fused_step and not plain.uses_fused_step
    ended = 0
    for k, (obs, action, next_obs, r, term, trunc, valid) in enumerate(
        batches(n, n, 60, autoreset)
    ):
        if k == 40 and fused.normalizer is not None:  # evaluation: frozen statistics
            fused.normalizer.freeze()
            plain.normalizer.freeze()
        info = InfoView({}, "vector", n)
        a = fused.step(obs, action, next_obs, r, term, trunc, info, valid)
        b = plain.step(obs, action, next_obs, r, term, trunc, info, valid)
        assert_same(a, b)
        ended += int(a.done.sum())
    assert ended >= 3
    np.testing.assert_array_equal(fused._t, plain._t)
    np.testing.assert_allclose(fused._sums, plain._sums, rtol=1e-12)
    if fused.normalizer is not None:
        sa, sb = fused.normalizer.state_dict(), plain.normalizer.state_dict()
        assert sa["stats"] == pytest.approx(sb["stats"], rel=1e-12)
        assert sa["accumulator"] == pytest.approx(sb["accumulator"], rel=1e-12)


def test_the_fused_path_is_taken_only_where_it_applies():
    def pipe(normalize, engine="auto"):
        p = RewardPipeline(cartpole_reward(), normalize=normalize, engine=engine)
        p.bind(4)
        return p.uses_fused_step

    assert pipe(None) and pipe(rl.ReturnScaling(0.99))
    assert not pipe(rl.ReturnScaling(0.99), engine="numpy")
    assert not pipe(rl.ReturnScaling(0.99, accumulator_dtype="float32"))
    assert not pipe(rl.RewardZScore())
    with pytest.raises(InvalidParameterError, match="engine must be one of"):
        RewardPipeline(cartpole_reward(), engine="jax")


def test_actions_of_another_dtype_take_the_checked_lookup():
    fused = RewardPipeline(cartpole_reward(), engine="numba")
    plain = RewardPipeline(cartpole_reward(), engine="numpy")
    fused.bind(3)
    plain.bind(3)
    z, f = np.zeros((3, 4)), np.zeros(3, dtype=bool)
    info = InfoView({}, "vector", 3)
    for action in (np.array([0, 1, 1], dtype=np.int32), np.array([1, 0, 1], dtype=np.int64)):
        a = fused.step(z, action, z + 0.1, np.ones(3), f, f, info)
        b = plain.step(z, action, z + 0.1, np.ones(3), f, f, info)
        assert_same(a, b)
        assert a.terms["effort"].tolist() == [-0.01 * (1.0, 3.0)[i] for i in action]


@pytest.mark.parametrize("engine", ["numba", "numpy"])
def test_an_action_outside_the_table_is_the_same_error(engine):
    pipe = RewardPipeline(cartpole_reward(), normalize=rl.ReturnScaling(0.9), engine=engine)
    pipe.bind(3)
    z, f = np.zeros((3, 4)), np.zeros(3, dtype=bool)
    with pytest.raises(EnvInterfaceError, match=r"term 'effort'.*action 2 of env 1 has no entry"):
        pipe.step(z, np.array([0, 2, 1]), z, np.ones(3), f, f, InfoView({}, "vector", 3))
    assert pipe.global_step == 0 and pipe.normalizer.num_envs in (None, 3)
    assert pipe.normalizer.stats.count == pytest.approx(1e-4)  # nothing was updated


def nan_reward(on_nonfinite: str) -> rl.Reward:
    def spiky(tr):
        return np.where(tr.t == 2, np.nan, 1.0)

    return rl.Reward(
        {"task": rl.terms.EnvReward(), "spiky": spiky, "shaping": cartpole_reward()["shaping"]},
        on_nonfinite=on_nonfinite,
    )


@pytest.mark.parametrize("policy", ["zero", "warn"])
def test_non_finite_values_are_replaced_alike(policy):
    fused = RewardPipeline(nan_reward(policy), normalize=rl.ReturnScaling(0.9), engine="numba")
    plain = RewardPipeline(nan_reward(policy), normalize=rl.ReturnScaling(0.9), engine="numpy")
    fused.bind(4)
    plain.bind(4)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", NonFiniteRewardWarning)
        for obs, action, next_obs, r, term, trunc, valid in batches(7, 4, 12, True):
            info = InfoView({}, "vector", 4)
            a = fused.step(obs, action, next_obs, r, term, trunc, info, valid)
            b = plain.step(obs, action, next_obs, r, term, trunc, info, valid)
            assert_same(a, b)
    assert fused.nonfinite_count == plain.nonfinite_count >= 1


def test_a_non_finite_value_raises_the_same_error():
    messages = []
    for engine in ("numba", "numpy"):
        pipe = RewardPipeline(nan_reward("raise"), engine=engine)
        pipe.bind(2)
        z, f = np.zeros((2, 4)), np.zeros(2, dtype=bool)
        info = InfoView({}, "vector", 2)
        pipe.step(z, np.zeros(2, dtype=np.int64), z, np.ones(2), f, f, info)
        pipe.step(z, np.zeros(2, dtype=np.int64), z, np.ones(2), f, f, info)
        with pytest.raises(NonFiniteRewardError) as err:
            pipe.step(z, np.zeros(2, dtype=np.int64), z, np.ones(2), f, f, info)
        messages.append(str(err.value))
    assert messages[0] == messages[1]
    assert "term 'spiky' returned nan for env 0 at step 2 (episode step 2)" in messages[0]


def test_overflowing_statistics_raise_and_change_nothing():
    pipe = RewardPipeline(cartpole_reward(), normalize=rl.ReturnScaling(0.9), engine="numba")
    pipe.bind(2)
    z, f = np.zeros((2, 4)), np.zeros(2, dtype=bool)
    info = InfoView({}, "vector", 2)
    pipe.step(z, np.zeros(2, dtype=np.int64), z, np.ones(2), f, f, info)
    before = pipe.normalizer.state_dict()
    with pytest.raises(NonFiniteRewardError, match="overflowed"):
        pipe.step(z, np.zeros(2, dtype=np.int64), z, np.array([1e300, -1e300]), f, f, info)
    assert pipe.normalizer.state_dict() == before
    assert pipe._t.tolist() == [1, 1]


def test_a_failing_potential_is_named_on_the_fused_path():
    def bad(obs):
        raise ValueError("boom")

    reward = rl.Reward({"task": rl.terms.EnvReward(), "shaping": rl.PotentialShaping(bad, 0.9)})
    pipe = RewardPipeline(reward, engine="numba")
    pipe.bind(2)
    z, f = np.zeros((2, 4)), np.zeros(2, dtype=bool)
    with pytest.raises(TermEvaluationError, match=r"term 'shaping' \(potential .*\) raised"):
        pipe.step(z, np.zeros(2), z, np.ones(2), f, f, InfoView({}, "vector", 2))


def test_the_single_env_path_takes_a_plain_int_action():
    """RewardEnv hands step_single a Discrete action as the int the env took when no term
    needs the batch; the numbers are those of the batched action."""
    plain = RewardPipeline(cartpole_reward(), normalize=rl.ReturnScaling(0.99))
    batched = RewardPipeline(cartpole_reward(), normalize=rl.ReturnScaling(0.99))
    plain.bind(1)
    batched.bind(1)
    assert plain.takes_plain_action
    smooth = rl.Reward({"task": rl.terms.EnvReward(), "fn": lambda tr: tr.env_reward})
    other = RewardPipeline(smooth)
    other.bind(1)
    assert not other.takes_plain_action
    rng = np.random.default_rng(5)
    obs = rng.standard_normal((1, 4))
    for k in range(50):
        a = int(rng.integers(0, 2))
        next_obs = rng.standard_normal((1, 4))
        term, trunc = k % 17 == 16, k % 23 == 22
        got = plain.step_single(obs, a, next_obs, 1.0, term, trunc, {})
        want = batched.step_single(obs, np.array([a]), next_obs, 1.0, term, trunc, {})
        assert got == want
        obs = next_obs
    with pytest.raises(EnvInterfaceError, match="action 2 of env 0 has no entry"):
        plain.step_single(obs, 2, obs, 1.0, False, False, {})


def test_a_single_env_wrapper_never_imports_numba():
    """RewardEnv runs step_single only: the fused step is set up on the first step(), so a
    single env pays no numba import."""
    import subprocess
    import sys

    code = (
        "import sys, gymnasium as gym, numpy as np, rewardlab as rl\n"
        "r = rl.Reward({'task': rl.terms.EnvReward(),"
        " 's': rl.PotentialShaping(lambda o: -np.abs(o[..., 2]), 0.99)})\n"
        "env = rl.wrap(gym.make('CartPole-v1'), r, normalize=rl.ReturnScaling(0.99), lint=False)\n"
        "env.reset(seed=0)\n"
        "for _ in range(30):\n"
        "    _, _, te, tr, _ = env.step(0)\n"
        "    if te or tr: env.reset()\n"
        "print('numba' in sys.modules)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


def test_rl_wrap_takes_the_engine_and_both_give_the_same_numbers():
    import gymnasium as gym

    def make(engine):
        envs = gym.make_vec("CartPole-v1", num_envs=3, vectorization_mode="vector_entry_point")
        wrapped = rl.wrap(
            envs, cartpole_reward(), normalize=rl.ReturnScaling(0.99), lint=False, engine=engine
        )
        wrapped.reset(seed=4)
        return wrapped

    fused, plain = make("auto"), make("numpy")
    assert fused.pipeline.uses_fused_step and not plain.pipeline.uses_fused_step
    actions = np.random.default_rng(4).integers(0, 2, size=(80, 3))
    ends = 0
    for a in actions:
        _, r1, te1, tr1, i1 = fused.step(a)
        _, r2, te2, tr2, i2 = plain.step(a)
        np.testing.assert_allclose(r1, r2, rtol=1e-12)
        np.testing.assert_allclose(i1["reward_raw"], i2["reward_raw"], rtol=1e-12)
        np.testing.assert_array_equal(te1 | tr1, te2 | tr2)
        if "episode_reward_terms" in i1:
            ends += 1
            for name, v in i1["episode_reward_terms"].items():
                m = i1["_episode_reward_terms"]
                np.testing.assert_allclose(v[m], i2["episode_reward_terms"][name][m], rtol=1e-12)
    assert ends >= 2


def test_clip_set_after_the_first_step_reaches_the_fused_step() -> None:
    """``pipeline.clip`` set between steps is applied from the next step, on both paths."""
    rewards = []
    for engine in ("numba", "numpy"):
        pipe = RewardPipeline(rl.Reward({"task": rl.terms.EnvReward()}), engine=engine)
        pipe.bind(3)
        obs = np.zeros((3, 2))
        no = np.zeros(3, dtype=bool)
        env_r = np.array([-5.0, 0.5, 5.0])
        first = pipe.step(
            obs, np.zeros(3, dtype=np.int64), obs, env_r, no, no, InfoView({}, "vector", 3)
        )
        pipe.clip = (-1.0, 1.0)
        second = pipe.step(
            obs, np.zeros(3, dtype=np.int64), obs, env_r, no, no, InfoView({}, "vector", 3)
        )
        assert pipe.uses_fused_step is (engine == "numba")
        rewards.append((first.reward.tolist(), second.reward.tolist()))
    assert rewards[0] == rewards[1] == ([-5.0, 0.5, 5.0], [-1.0, 0.5, 1.0])


def packed_plan_reward() -> rl.Reward:
    """Every per-term constant differs (weights, shaping γ, table sizes): the kernel's packed
    plan must hand each row its own."""
    return rl.Reward(
        {
            "slow": rl.PotentialShaping(lambda o: o[..., 0], gamma=0.5),
            "effort": rl.terms.ActionCost(scale=0.5, costs=[0.0, 1.0]),
            "task": rl.terms.EnvReward(),
            "fast": rl.PotentialShaping(lambda o: -np.abs(o[..., 1]), gamma=0.97),
            "wide": rl.terms.ActionCost(scale=0.25, costs=[3.0, 1.0, 2.0, 7.0]),
        },
        weights={"slow": 1.5, "effort": -2.0, "task": 0.75, "fast": 3.0, "wide": 0.125},
    )


@pytest.mark.parametrize("autoreset", [True, False])
@pytest.mark.parametrize(
    "norm, clip", [(None, None), (lambda: rl.ReturnScaling(0.9, clip=(-1.5, 2.0)), (-0.8, 0.9))]
)
def test_the_packed_plan_gives_each_row_its_constants(autoreset, norm, clip):
    pipes = []
    for engine in ("numba", "numpy"):
        pipe = RewardPipeline(
            packed_plan_reward(), normalize=norm() if norm else None, clip=clip, engine=engine
        )
        pipe.bind(7)
        pipes.append(pipe)
    fused, plain = pipes
    assert fused.uses_fused_step
    rng = np.random.default_rng(5)
    clipped = 0
    for obs, _, next_obs, r, term, trunc, valid in batches(11, 7, 50, autoreset):
        action = rng.integers(0, 2, size=7)
        info = InfoView({}, "vector", 7)
        a = fused.step(obs, action, next_obs, r, term, trunc, info, valid)
        b = plain.step(obs, action, next_obs, r, term, trunc, info, valid)
        assert_same(a, b)
        if clip is not None:
            clipped += int(np.count_nonzero((a.reward == clip[0]) | (a.reward == clip[1])))
    # the hand-checkable rows of the last step: -scale·costs[a] where valid, 0 on reset steps
    ok = np.ones(7, dtype=bool) if valid is None else valid
    np.testing.assert_array_equal(a.terms["effort"], np.where(ok, -0.5 * action, 0.0))
    wide = np.array([3.0, 1.0, 2.0, 7.0])[action]
    np.testing.assert_array_equal(a.terms["wide"], np.where(ok, -0.25 * wide, 0.0))
    if clip is not None:
        assert clipped > 0  # the pipeline clip was reached, so its packed bounds were used
    # an action only the wider table holds is refused by the narrower one, as the NumPy path does
    bad = np.full(7, 3)
    for pipe in (fused, plain):
        with pytest.raises(EnvInterfaceError, match=r"term .effort.*action 3 of env 0"):
            pipe.step(obs, bad, next_obs, r, term, trunc, InfoView({}, "vector", 7), None)
