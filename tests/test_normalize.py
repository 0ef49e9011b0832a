"""rewardlab.normalize against hand-computed values and the real Gymnasium and SB3 wrappers."""

from __future__ import annotations

import json
import math
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import SyncVectorEnv
from gymnasium.wrappers import NormalizeReward
from gymnasium.wrappers.utils import RunningMeanStd
from gymnasium.wrappers.vector import NormalizeReward as VectorNormalizeReward
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp
from stable_baselines3.common.vec_env import VecEnv, VecNormalize

import rewardlab as rl
from rewardlab.errors import InvalidParameterError, NonFiniteRewardError, TermShapeError
from rewardlab.normalize import ReturnScaling, RewardZScore, RunningStats, merge, update
from rewardlab.normalize.return_scaling import advance_returns

FAST = settings(max_examples=25, deadline=None)
F1 = np.array([False])
T1 = np.array([True])


# --- scripted environments ----------------------------------------------------------------------
class ScriptedEnv(gym.Env[np.ndarray, int]):
    """Replays ``(reward, terminated, truncated)`` one step at a time; reset consumes nothing."""

    observation_space = gym.spaces.Box(-1.0, 1.0, (1,), np.float32)
    action_space = gym.spaces.Discrete(2)

    def __init__(self, rewards: Any, terminated: Any, truncated: Any) -> None:
        self.script = list(zip(rewards, terminated, truncated, strict=True))
        self.t = 0

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> Any:
        super().reset(seed=seed)
        return np.zeros(1, np.float32), {}

    def step(self, action: int) -> Any:
        r, term, trunc = self.script[self.t]
        self.t += 1
        return np.zeros(1, np.float32), float(r), bool(term), bool(trunc), {}


class ScriptedVecEnv(VecEnv):
    """An SB3 VecEnv replaying arrays of shape (T, N); SB3's done = terminated or truncated."""

    def __init__(self, rewards: np.ndarray, terminated: np.ndarray, truncated: np.ndarray) -> None:
        self.rewards = rewards.astype(np.float32)
        self.terminated, self.truncated = terminated, truncated
        self.t = 0
        n = rewards.shape[1]
        super().__init__(n, ScriptedEnv.observation_space, ScriptedEnv.action_space)

    def reset(self) -> np.ndarray:
        return np.zeros((self.num_envs, 1), np.float32)

    def step_async(self, actions: np.ndarray) -> None:
        pass

    def step_wait(self) -> Any:
        t = self.t
        self.t += 1
        dones = self.terminated[t] | self.truncated[t]
        infos = [
            {"TimeLimit.truncated": bool(tr and not te)}
            for te, tr in zip(self.terminated[t], self.truncated[t], strict=True)
        ]
        return self.reset(), self.rewards[t].copy(), dones, infos

    def close(self) -> None:
        pass

    def get_attr(self, attr_name: str, indices: Any = None) -> list[Any]:
        if attr_name == "render_mode":
            return [None] * self.num_envs
        raise AttributeError(attr_name)

    def set_attr(self, attr_name: str, value: Any, indices: Any = None) -> None:
        raise AttributeError(attr_name)

    def env_method(self, method_name: str, *args: Any, indices: Any = None, **kw: Any) -> list:
        raise AttributeError(method_name)

    def env_is_wrapped(self, wrapper_class: Any, indices: Any = None) -> list[bool]:
        return [False] * self.num_envs


# --- scripts -------------------------------------------------------------------------------------
def _script(t: int, n: int, seed: int, p_term: float = 0.15, p_trunc: float = 0.1) -> tuple:
    rng = np.random.default_rng(seed)
    rewards = rng.normal(0.0, 3.0, (t, n))
    rewards[rng.random((t, n)) < 0.1] *= 20.0  # spikes
    rewards = rewards.astype(np.float32).astype(np.float64)  # as SB3's VecEnvs store them
    term = rng.random((t, n)) < p_term
    trunc = rng.random((t, n)) < p_trunc
    return rewards, term, trunc


@st.composite
def scripts(draw: Any, n: int, t_max: int = 30, grid: bool = False) -> tuple:
    t = draw(st.integers(1, t_max))
    reward = st.floats(-50.0, 50.0, width=32)
    if grid:  # multiples of 1/1024: exact in float32, and no float32-subnormal outputs
        reward = st.integers(-51200, 51200).map(lambda k: k / 1024.0)
    rewards = np.array(
        draw(st.lists(st.lists(reward, min_size=n, max_size=n), min_size=t, max_size=t)),
        dtype=np.float64,
    )
    flags = st.lists(st.lists(st.booleans(), min_size=n, max_size=n), min_size=t, max_size=t)
    return rewards, np.array(draw(flags), dtype=bool), np.array(draw(flags), dtype=bool)


FIXED = [  # terminations, truncations, both at once, and back-to-back dones
    (
        np.array([[1.0], [2.0], [-3.0], [0.5], [4.0], [0.0], [-1.0], [2.5], [30.0], [1.0]]),
        np.array([[0], [1], [0], [0], [1], [0], [1], [0], [0], [1]], dtype=bool),
        np.array([[0], [0], [0], [1], [1], [0], [0], [1], [0], [0]], dtype=bool),
    ),
    _script(60, 1, seed=1),
]


# --- reference drivers ---------------------------------------------------------------------------
def gym_single_trace(rewards, term, trunc, gamma, freeze_at=()):
    env = NormalizeReward(ScriptedEnv(rewards[:, 0], term[:, 0], trunc[:, 0]), gamma=gamma)
    env.reset()
    out = []
    for t in range(rewards.shape[0]):
        env.update_running_mean = t not in freeze_at
        _, r, te, tr, _ = env.step(0)
        out.append(r)
        if te or tr:
            env.reset()
    return np.array(out, dtype=np.float64)


def gym_vector_trace(rewards, term, trunc, gamma, steps, freeze_at=()):
    """Run a real SyncVectorEnv (NEXT_STEP autoreset). Returns the wrapper's outputs and the
    (reward, terminated, truncated, valid) the vector env produced; valid = not an autoreset step.
    """
    n = rewards.shape[1]
    fns = [lambda i=i: ScriptedEnv(rewards[:, i], term[:, i], trunc[:, i]) for i in range(n)]
    venv = VectorNormalizeReward(SyncVectorEnv(fns), gamma=gamma)
    raw_venv = SyncVectorEnv(fns)  # an identical unwrapped twin, stepped in lockstep
    venv.reset(seed=0)
    raw_venv.reset(seed=0)
    done = np.zeros(n, dtype=bool)
    outs, seen = [], []
    actions = np.zeros(n, dtype=np.int64)
    for t in range(steps):
        venv.update_running_mean = t not in freeze_at
        _, r, te, tr, _ = venv.step(actions)
        _, raw, raw_te, raw_tr, _ = raw_venv.step(actions)
        assert (raw_te == te).all() and (raw_tr == tr).all()
        outs.append(np.asarray(r, dtype=np.float64))
        seen.append((raw.copy(), te.copy(), tr.copy(), ~done))
        done = te | tr
    return np.array(outs), seen


def sb3_trace(rewards, term, trunc, gamma, freeze_at=()):
    vec = VecNormalize(ScriptedVecEnv(rewards, term, trunc), norm_obs=False, gamma=gamma)
    vec.reset()
    out = []
    for t in range(rewards.shape[0]):
        vec.training = t not in freeze_at
        _, r, _, _ = vec.step(np.zeros(rewards.shape[1], dtype=np.int64))
        out.append(r.astype(np.float64))
    return np.array(out)


def ours(rs, rewards, term, trunc, valid=None, freeze_at=()):
    out = []
    for t in range(rewards.shape[0]):
        rs.freeze() if t in freeze_at else rs.unfreeze()
        v = None if valid is None else valid[t]
        out.append(rs.normalize(rewards[t], term[t], trunc[t], v))
    return np.array(out)


# --- Gymnasium -----------------------------------------------------------------------------------
@pytest.mark.parametrize("script", FIXED)
@pytest.mark.parametrize("gamma", [0.99, 0.5, 1.0])
def test_gymnasium_single_env_trace(script, gamma):
    expected = gym_single_trace(*script, gamma)
    got = ours(ReturnScaling(gamma=gamma, semantics="gymnasium"), *script)[:, 0]
    np.testing.assert_allclose(got, expected, rtol=1e-9, atol=0)


@FAST
@given(scripts(n=1))
def test_gymnasium_single_env_trace_property(script):
    expected = gym_single_trace(*script, 0.9)
    got = ours(ReturnScaling(gamma=0.9, semantics="gymnasium"), *script)[:, 0]
    np.testing.assert_allclose(got, expected, rtol=1e-9, atol=0)


def test_gymnasium_single_env_freeze_keeps_accumulator_running():
    script = _script(40, 1, seed=7)
    freeze_at = set(range(10, 25))
    expected = gym_single_trace(*script, 0.95, freeze_at=freeze_at)
    rs = ReturnScaling(gamma=0.95, semantics="gymnasium")
    got = ours(rs, *script, freeze_at=freeze_at)[:, 0]
    np.testing.assert_allclose(got, expected, rtol=1e-9, atol=0)


def _vector_case(n, seed, gamma, freeze_at=()):
    rewards, term, trunc = _script(80, n, seed=seed)
    expected, seen = gym_vector_trace(rewards, term, trunc, gamma, steps=60, freeze_at=freeze_at)
    r, te, tr, valid = (np.array(x) for x in zip(*seen, strict=True))
    assert (~valid).any() and (te & valid).any() and (tr & valid).any()
    rs = ReturnScaling(gamma=gamma, semantics="gymnasium", accumulator_dtype="float32")
    return ours(rs, r, te, tr, valid, freeze_at=freeze_at), expected, (r, te, tr, valid)


@pytest.mark.parametrize("n", [1, 3])
def test_gymnasium_vector_trace(n):
    got, expected, _ = _vector_case(n, seed=10 + n, gamma=0.99)
    np.testing.assert_allclose(got, expected, rtol=1e-9, atol=0)


def test_gymnasium_vector_trace_freeze():
    got, expected, _ = _vector_case(3, seed=5, gamma=0.9, freeze_at=set(range(20, 40)))
    np.testing.assert_allclose(got, expected, rtol=1e-9, atol=0)


def test_gymnasium_vector_float64_accumulator_differs_only_by_float32_rounding():
    _, expected, (r, te, tr, valid) = _vector_case(3, seed=13, gamma=0.99)
    got = ours(ReturnScaling(gamma=0.99, semantics="gymnasium"), r, te, tr, valid)
    np.testing.assert_allclose(got, expected, rtol=1e-5, atol=0)


# --- Stable-Baselines3 ---------------------------------------------------------------------------
@pytest.mark.parametrize("n", [1, 3])
@pytest.mark.parametrize("gamma", [0.99, 0.7])
def test_sb3_trace_including_clip(n, gamma):
    script = _script(160, n, seed=20 + n)
    # A spike x updates the statistics before it is scaled, so x/σ < √count: only after ~100
    # samples can a spike exceed the ±10 clip.
    script[0][150] = 1e4
    expected = sb3_trace(*script, gamma)
    got = ours(ReturnScaling(gamma=gamma, semantics="sb3"), *script)
    assert (np.abs(expected[100:]) == 10.0).any()  # the ±10 clip is exercised, not only at t=0
    np.testing.assert_allclose(got, expected, rtol=1e-6, atol=0)


def test_sb3_fixed_script_and_valid_is_ignored():
    rewards, term, trunc = FIXED[0]
    expected = sb3_trace(rewards, term, trunc, 0.99)
    got = ours(ReturnScaling(semantics="sb3"), rewards, term, trunc)
    np.testing.assert_allclose(got, expected, rtol=1e-6, atol=0)
    all_invalid = np.zeros_like(term)
    got_invalid = ours(ReturnScaling(semantics="sb3"), rewards, term, trunc, all_invalid)
    np.testing.assert_array_equal(got_invalid, got)


@pytest.mark.parametrize("n", [1, 3])
def test_sb3_freeze_matches_training_false(n):
    script = _script(60, n, seed=30 + n)
    freeze_at = set(range(15, 35))
    expected = sb3_trace(*script, 0.9, freeze_at=freeze_at)
    got = ours(ReturnScaling(gamma=0.9, semantics="sb3"), *script, freeze_at=freeze_at)
    np.testing.assert_allclose(got, expected, rtol=1e-6, atol=0)


@FAST
@given(scripts(n=3, grid=True))
def test_sb3_trace_property(script):
    expected = sb3_trace(*script, 0.95)
    got = ours(ReturnScaling(gamma=0.95, semantics="sb3"), *script)
    np.testing.assert_allclose(got, expected, rtol=1e-6, atol=0)


# --- episodic semantics, by hand ------------------------------------------------------------------
def _prefix_scaled(seen: list[float], rewards: list[float], eps: float = 1e-8) -> list[float]:
    """r_t / sqrt(var_t + eps), var_t the exact variance of {1e-4 pseudo-samples of N(0, 1)} ∪
    {G_0..G_t}: count = t + 1 + 1e-4, E[x²] = (1e-4·1 + Σ G²)/count, var = E[x²] − mean²."""
    out = []
    for t in range(len(seen)):
        g = seen[: t + 1]
        count = len(g) + 1e-4
        mean = sum(g) / count
        var = (1e-4 + sum(x * x for x in g)) / count - mean * mean
        out.append(rewards[t] / math.sqrt(var + eps))
    return out


def test_episodic_reset_timing_by_hand():
    # γ = 0.5, rewards 1..5, terminated at step 1, truncated at step 3.
    rewards = [1.0, 2.0, 3.0, 4.0, 5.0]
    term = [False, True, False, False, False]
    trunc = [False, False, False, True, False]
    # G seen by the statistics:  1 | 0.5·1 + 2 = 2.5 (ends) | 3 | 0.5·3 + 4 = 5.5 (ends) | 5
    seen = [1.0, 2.5, 3.0, 5.5, 5.0]
    carried = [1.0, 0.0, 3.0, 0.0, 5.0]
    rs = ReturnScaling(gamma=0.5, semantics="episodic")
    out = []
    for t in range(5):
        out.append(rs.normalize(np.array([rewards[t]]), np.array([term[t]]), np.array([trunc[t]])))
        assert rs.accumulator is not None
        assert rs.accumulator[0] == carried[t]
    got = np.concatenate(out)
    np.testing.assert_allclose(got, _prefix_scaled(seen, rewards), rtol=1e-9, atol=0)
    # the same numbers, evaluated by hand from the formula above
    np.testing.assert_allclose(
        got,
        [70.7142132106, 2.66625196379, 3.52968544875, 2.46876690028, 3.02050221476],
        rtol=1e-11,
        atol=0,
    )
    s = rs.stats
    assert s.count == pytest.approx(5.0001, rel=1e-15)
    assert s.mean == pytest.approx(17.0 / 5.0001, rel=1e-12)
    assert s.var == pytest.approx((1e-4 + 71.5) / 5.0001 - (17.0 / 5.0001) ** 2, rel=1e-12)


def test_gymnasium_reset_timing_by_hand():
    # Same script; gymnasium resets *before* adding r on the terminating step, never on truncation:
    # G: 1 | 0·… + 2 = 2 | 0.5·2 + 3 = 4 | 0.5·4 + 4 = 6 | 0.5·6 + 5 = 8
    rewards = [1.0, 2.0, 3.0, 4.0, 5.0]
    term = [False, True, False, False, False]
    trunc = [False, False, False, True, False]
    rs = ReturnScaling(gamma=0.5, semantics="gymnasium")
    got = []
    for t in range(5):
        got.append(rs.normalize(np.array([rewards[t]]), np.array([term[t]]), np.array([trunc[t]])))
    assert rs.accumulator is not None and rs.accumulator[0] == 8.0
    expected = _prefix_scaled([1.0, 2.0, 4.0, 6.0, 8.0], rewards)
    np.testing.assert_allclose(np.concatenate(got), expected, rtol=1e-9, atol=0)


def test_episodic_invalid_steps_are_skipped():
    rs = ReturnScaling(gamma=0.9)
    r = np.array([1.0, 2.0, 3.0])
    f3 = np.zeros(3, dtype=bool)
    rs.normalize(r, f3, f3)
    before_g, before_stats = rs.accumulator, rs.stats
    out = rs.normalize(np.array([5.0, 0.0, 7.0]), f3, f3, valid=np.array([True, False, True]))
    assert out[1] == 0.0
    assert rs.accumulator is not None and before_g is not None
    assert rs.accumulator[1] == before_g[1]
    np.testing.assert_array_equal(rs.accumulator[[0, 2]], 0.9 * before_g[[0, 2]] + [5.0, 7.0])
    assert rs.stats == update(before_stats, 0.9 * before_g[[0, 2]] + np.array([5.0, 7.0]))
    stats = rs.stats
    assert rs.normalize(r, f3, f3, valid=f3).tolist() == [0.0, 0.0, 0.0]
    assert rs.stats == stats
    one = ReturnScaling()
    one.normalize(np.array([2.0]), F1, F1)
    s1 = one.stats
    assert one.normalize(np.array([0.0]), T1, F1, valid=F1).tolist() == [0.0]
    assert one.stats == s1 and one.accumulator is not None and one.accumulator[0] == 2.0


# --- the scalar fast path equals an independent reference -----------------------------------------
def reference(semantics, rewards, term, trunc, valid, gamma, clip=None, eps=1e-8):
    """Straight-line reference built on gymnasium's RunningMeanStd (float64)."""
    rms = RunningMeanStd(shape=())
    g = np.zeros(rewards.shape[1])
    out = []
    for t in range(rewards.shape[0]):
        r, te, tr = rewards[t], term[t], trunc[t]
        ok = np.ones_like(te) if valid is None or semantics == "sb3" else valid[t]
        if semantics == "gymnasium":
            new = g * gamma * (1 - te) + r
        else:
            new = g * gamma + r
        if ok.any():
            rms.update(new[ok])
        g = np.where(ok, new, g)
        if semantics != "gymnasium":
            g = np.where(ok & (te | tr), 0.0, g)
        y = r / np.sqrt(rms.var + eps)
        if clip is not None:
            y = np.clip(y, *clip)
        if semantics == "episodic":
            y = np.where(ok, y, 0.0)
        out.append(y)
    return np.array(out)


@FAST
@given(
    st.sampled_from(["episodic", "gymnasium", "sb3"]),
    st.sampled_from([1, 3]),
    st.data(),
)
def test_matches_reference_for_every_semantics(semantics, n, data):
    rewards, term, trunc = data.draw(scripts(n=n))
    valid = data.draw(
        st.lists(
            st.lists(st.booleans(), min_size=n, max_size=n),
            min_size=len(rewards),
            max_size=len(rewards),
        )
    )
    valid = np.array(valid, dtype=bool)
    clip = (-10.0, 10.0) if semantics == "sb3" else None
    expected = reference(semantics, rewards, term, trunc, valid, 0.9, clip)
    got = ours(ReturnScaling(gamma=0.9, semantics=semantics), rewards, term, trunc, valid)
    np.testing.assert_allclose(got, expected, rtol=1e-12, atol=0)


def test_episodic_custom_clip():
    rs = ReturnScaling(clip=(-1.0, 2.0))
    assert rs.clip == (-1.0, 2.0) and ReturnScaling(semantics="sb3").clip == (-10.0, 10.0)
    assert ReturnScaling(semantics="sb3", clip=None).clip is None
    assert rs.normalize(np.array([1.0]), F1, F1).tolist() == [2.0]  # 70.7 clipped
    assert rs.normalize(np.array([-50.0]), F1, F1).tolist() == [-1.0]
    rs3 = ReturnScaling(clip=(-1.0, 2.0))
    f3 = np.zeros(3, dtype=bool)
    out = rs3.normalize(np.array([-50.0, 0.01, 50.0]), f3, f3)
    np.testing.assert_array_equal(out, np.clip(np.array([-50.0, 0.01, 50.0]) / rs3.scale, -1, 2))
    assert out[0] == -1.0 and out[1] == 0.01 / rs3.scale


# --- properties -----------------------------------------------------------------------------------
@FAST
@given(st.sampled_from(["episodic", "gymnasium", "sb3"]), scripts(n=3))
def test_normalize_then_unnormalize_is_identity(semantics, script):
    rs = ReturnScaling(gamma=0.99, semantics=semantics, clip=None)
    for r, te, tr in zip(*script, strict=True):
        np.testing.assert_allclose(rs.unnormalize(rs.normalize(r, te, tr)), r, rtol=1e-15, atol=0)


@FAST
@given(scripts(n=2))
def test_zscore_normalize_then_unnormalize_is_identity(script):
    z = RewardZScore()
    for r, te, tr in zip(*script, strict=True):
        y = z.normalize(r, te, tr)
        # rounding of (r − μ)/s·s + μ is a few ulps of |r| + |μ|
        np.testing.assert_allclose(
            z.unnormalize(y), r, rtol=0, atol=8e-16 * (50 + abs(z.stats.mean))
        )


# values that are multiples of 1/8 in [-1000, 1000]: exactly representable, and either equal or at
# least 1/8 apart, so the variance is well conditioned and 1e-9 relative is a real bound.
values = st.lists(st.integers(-8000, 8000).map(lambda k: k / 8.0), min_size=1, max_size=40)


@FAST
@given(values, values, values)
def test_merge_equals_concatenated_data(a, b, prefix):
    a_, b_, p_ = np.array(a), np.array(b), np.array(prefix)
    both = RunningStats.from_data(np.concatenate([a_, b_]))
    m = merge(RunningStats.from_data(a_), RunningStats.from_data(b_))
    assert m.count == both.count
    assert m.mean == pytest.approx(both.mean, rel=1e-9, abs=1e-12)
    assert m.var == pytest.approx(both.var, rel=1e-9, abs=0)
    # with the 1e-4 priors: s = update(init, prefix) then merge with update(init, b) versus the
    # pooled moments of {prior, prefix, a} ∪ {prior, b}, each prior being 1e-4 pseudo-samples
    # with mean 0 and variance 1, i.e. Σ(x − μ)² gains 1e-4·(1 + μ²) per prior (two-pass form).
    s = update(update(RunningStats.initial(), p_), a_)
    w = merge(s, update(RunningStats.initial(), b_))
    data = np.concatenate([p_, a_, b_])
    count = data.size + 2e-4
    mean = data.sum() / count
    var = (((data - mean) ** 2).sum() + 2e-4 * (1.0 + mean**2)) / count
    assert w.count == pytest.approx(count, rel=1e-15)
    # |mean| can be 0 exactly; its rounding error is a few ulps of max|x| = 1000
    assert w.mean == pytest.approx(mean, rel=1e-9, abs=1e-12)
    assert w.var == pytest.approx(var, rel=1e-9, abs=0)


@FAST
@given(values, values)
def test_update_is_merge_with_batch_stats_and_matches_gymnasium(a, b):
    s = update(RunningStats.initial(), np.array(a))
    assert update(s, np.array(b)) == merge(s, RunningStats.from_data(np.array(b)))
    rms = RunningMeanStd(shape=())
    rms.update(np.array(a))
    rms.update(np.array(b))
    u = update(s, np.array(b))
    assert (u.mean, u.var, u.count) == (float(rms.mean), float(rms.var), rms.count)


def test_running_stats_initial_and_dict_round_trip():
    s = RunningStats.initial()
    assert (s.mean, s.var, s.count) == (0.0, 1.0, 1e-4)
    assert RunningStats.initial(count=2.0).count == 2.0
    s2 = update(s, np.array([1.0, 2.0]))
    assert RunningStats.from_dict(json.loads(json.dumps(s2.to_dict()))) == s2
    # update of float32 data follows RunningMeanStd's float32 batch moments exactly
    x = np.array([0.1, 0.7, 1.3], dtype=np.float32)
    rms = RunningMeanStd(shape=())
    rms.update(x)
    u = update(RunningStats.initial(), x)
    assert (u.mean, u.var) == (float(rms.mean), float(rms.var))


# --- freeze, state_dict, merge_stats --------------------------------------------------------------
@pytest.mark.parametrize("semantics", ["episodic", "gymnasium", "sb3"])
def test_freeze_stops_updates(semantics):
    rs = ReturnScaling(gamma=0.9, semantics=semantics)
    f2 = np.zeros(2, dtype=bool)
    rs.normalize(np.array([1.0, 2.0]), f2, f2)
    rs.freeze()
    assert rs.frozen
    stats, g = rs.stats, rs.accumulator
    out = rs.normalize(np.array([3.0, 4.0]), f2, f2)
    assert rs.stats == stats
    np.testing.assert_array_equal(out, np.array([3.0, 4.0]) / math.sqrt(stats.var + 1e-8))
    assert g is not None and rs.accumulator is not None
    if semantics == "sb3":  # SB3 training=False: G does not advance
        np.testing.assert_array_equal(rs.accumulator, g)
    else:  # gymnasium update_running_mean=False: G keeps running
        np.testing.assert_array_equal(rs.accumulator, 0.9 * g + [3.0, 4.0])
    rs.unfreeze()
    rs.normalize(np.array([3.0, 4.0]), f2, f2)
    assert rs.stats != stats


def test_zscore_freeze_and_valid_mask():
    z = RewardZScore()
    f3 = np.zeros(3, dtype=bool)
    z.normalize(np.array([1.0, 2.0, 6.0]), f3, f3)
    s = z.stats
    assert s == update(RunningStats.initial(), np.array([1.0, 2.0, 6.0]))
    out = z.normalize(np.array([5.0, 0.0, 7.0]), f3, f3, valid=np.array([True, False, True]))
    s2 = update(s, np.array([5.0, 7.0]))
    assert z.stats == s2 and out[1] == 0.0
    np.testing.assert_array_equal(out[[0, 2]], (np.array([5.0, 7.0]) - s2.mean) / z.scale)
    z.freeze()
    z.normalize(np.array([9.0, 9.0, 9.0]), f3, f3)
    assert z.stats == s2
    assert z.normalize(np.array([3.0]), F1, F1, valid=F1).tolist() == [0.0]
    z.unfreeze()
    y = z.normalize(np.array([3.0]), F1, F1)
    s3 = update(s2, np.array([3.0]))
    assert z.stats == s3 and y[0] == (3.0 - s3.mean) / math.sqrt(s3.var + 1e-8)
    assert RewardZScore(clip=1.0).normalize(
        np.array([-100.0, 100.0]), *[np.zeros(2, bool)] * 2
    ).tolist() == [-1.0, 1.0]


@pytest.mark.parametrize(
    "make",
    [
        lambda: ReturnScaling(gamma=0.9, semantics="episodic"),
        lambda: ReturnScaling(gamma=0.9, semantics="gymnasium", accumulator_dtype="float32"),
        lambda: ReturnScaling(gamma=0.9, semantics="sb3", clip=(-3.0, 4.0)),
        lambda: RewardZScore(clip=5.0),
    ],
)
@pytest.mark.parametrize("n", [1, 3])
def test_state_dict_round_trip_reproduces_outputs(make, n):
    rewards, term, trunc = _script(40, n, seed=40 + n)
    a = make()
    ours(a, rewards[:20], term[:20], trunc[:20])
    state = json.loads(json.dumps(a.state_dict()))  # plain data
    b = make()
    b.load_state_dict(state)
    assert b.state_dict() == a.state_dict()
    np.testing.assert_array_equal(
        ours(b, rewards[20:], term[20:], trunc[20:]), ours(a, rewards[20:], term[20:], trunc[20:])
    )


def test_merge_stats_of_two_workers():
    a, b = ReturnScaling(gamma=0.9), ReturnScaling(gamma=0.9)
    ours(a, *_script(20, 2, seed=1))
    ours(b, *_script(20, 3, seed=2))
    expected = merge(a.stats, b.stats)
    a.merge_stats(b)
    assert a.stats == expected and a.scale == math.sqrt(expected.var + 1e-8)
    z = RewardZScore()
    z.merge_stats(RunningStats(mean=2.0, var=4.0, count=10.0))
    assert z.stats == merge(RunningStats.initial(), RunningStats(2.0, 4.0, 10.0))
    with pytest.raises(InvalidParameterError, match=r"gamma=0\.5 but this one has gamma=0\.9"):
        a.merge_stats(ReturnScaling(gamma=0.5))
    with pytest.raises(InvalidParameterError, match="semantics='sb3'"):
        a.merge_stats(ReturnScaling(gamma=0.9, semantics="sb3"))


def test_reset_returns_and_attributes():
    rs = ReturnScaling(gamma=0.9, semantics="gymnasium")
    assert (rs.gamma, rs.semantics, rs.clip, rs.subtracts_mean) == (0.9, "gymnasium", None, False)
    assert rs.num_envs is None and rs.accumulator is None
    rs.reset_returns()
    f2 = np.zeros(2, dtype=bool)
    rs.normalize(np.array([1.0, 2.0]), f2, f2)
    rs.reset_returns(np.array([True, False]))
    assert rs.accumulator is not None and rs.accumulator.tolist() == [0.0, 2.0]
    rs.reset_returns()
    assert rs.accumulator.tolist() == [0.0, 0.0] and rs.num_envs == 2
    z = RewardZScore()
    assert (z.gamma, z.subtracts_mean, z.clip) == (None, True, None)
    assert rl.normalize.ReturnScaling is rl.ReturnScaling
    assert {"ReturnScaling", "RewardZScore", "RunningStats", "normalize"} <= set(rl.__all__)


def test_advance_returns_pure():
    g = np.array([1.0, 1.0, 1.0])
    r = np.array([1.0, 2.0, 3.0])
    te, tr = np.array([True, False, False]), np.array([False, True, False])
    seen, carried = advance_returns(g, r, te, tr, 0.5, "sb3")
    assert seen.tolist() == [1.5, 2.5, 3.5] and carried.tolist() == [0.0, 0.0, 3.5]
    assert g.tolist() == [1.0, 1.0, 1.0]  # inputs untouched


# --- errors ---------------------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("kwargs", "pattern"),
    [
        ({"gamma": 1.5}, r"gamma must be in \[0, 1\], got 1\.5"),
        ({"gamma": -0.1}, r"gamma must be in \[0, 1\], got -0\.1"),
        ({"gamma": "0.9"}, r"gamma must be a real number in \[0, 1\], got '0\.9'"),
        ({"epsilon": 0.0}, r"epsilon must be > 0, got 0\.0"),
        ({"epsilon": -1e-8}, r"epsilon must be > 0, got -1e-08"),
        ({"semantics": "gym"}, r"unknown semantics 'gym'.*'episodic'.*'gymnasium'.*'sb3'"),
        ({"clip": (1.0, -1.0)}, r"low must be < high, got low=1\.0, high=-1\.0"),
        ({"clip": (2.0, 2.0)}, r"low must be < high"),
        ({"clip": -5.0}, r"clip must be > 0 .*got -5\.0"),
        ({"clip": "none"}, r"clip must be 'auto', None.*got 'none'"),
        ({"accumulator_dtype": "float16"}, r"accumulator_dtype must be .*got 'float16'"),
    ],
)
def test_constructor_errors(kwargs, pattern):
    with pytest.raises(InvalidParameterError, match=pattern):
        ReturnScaling(**kwargs)


def test_zscore_constructor_errors():
    with pytest.raises(InvalidParameterError, match=r"RewardZScore: epsilon must be > 0, got 0"):
        RewardZScore(epsilon=0)
    with pytest.raises(InvalidParameterError, match=r"low must be < high"):
        RewardZScore(clip=(3, 1))


def test_num_envs_mismatch():
    rs = ReturnScaling()
    rs.normalize(np.array([1.0]), F1, F1)
    f3 = np.zeros(3, dtype=bool)
    with pytest.raises(TermShapeError, match=r"rewards for 3 envs.*accumulators for 1 envs"):
        rs.normalize(np.array([1.0, 2.0, 3.0]), f3, f3)


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
@pytest.mark.parametrize("make", [ReturnScaling, RewardZScore])
def test_non_finite_reward_names_env(bad, make):
    norm = make()
    f3 = np.zeros(3, dtype=bool)
    norm.normalize(np.array([1.0, 2.0, 3.0]), f3, f3)
    state = norm.state_dict()
    with pytest.raises(NonFiniteRewardError, match=rf"reward of env 2 is {bad!r}"):
        norm.normalize(np.array([1.0, 2.0, bad]), f3, f3)
    assert norm.state_dict() == state  # nothing was changed
    with pytest.raises(NonFiniteRewardError, match=r"reward of env 0 is nan"):
        make().normalize(np.array([np.nan]), F1, F1)


def test_overflowing_statistics_raise_and_leave_state():
    for n in (1, 2):  # G² overflows float64 once G > ~1e154
        rs = ReturnScaling(gamma=1.0)
        f = np.zeros(n, dtype=bool)
        rs.normalize(np.full(n, 1e150), f, f)
        state = rs.state_dict()
        with pytest.raises(NonFiniteRewardError, match=r"overflowed \(mean=.*var=inf\)"):
            rs.normalize(np.full(n, 1e160), f, f)
        assert rs.state_dict() == state


def test_step_input_errors():
    rs = ReturnScaling()
    f2 = np.zeros(2, dtype=bool)
    with pytest.raises(
        InvalidParameterError,
        match=r"terminated must be a boolean array, got "
        r"dtype int64.*astype\(bool\)",
    ):
        rs.normalize(np.array([1.0, 2.0]), np.array([0, 1]), f2)
    with pytest.raises(TermShapeError, match=r"truncated has shape \(3,\) but reward has shape"):
        rs.normalize(np.array([1.0, 2.0]), f2, np.zeros(3, dtype=bool))
    with pytest.raises(TermShapeError, match=r"reward must have shape \(N,\).*got shape \(\)"):
        rs.normalize(np.array(1.0), F1, F1)
    with pytest.raises(
        InvalidParameterError, match=r"reward must be a float array, got dtype bool"
    ):
        rs.normalize(np.array([True]), F1, F1)
    with pytest.raises(InvalidParameterError, match=r"valid must be a boolean array"):
        rs.normalize(np.array([1.0]), F1, F1, valid=np.array([1]))
    assert rs.num_envs is None  # nothing was allocated by the failed calls
    assert rs.normalize(np.array([1]), F1, F1).dtype == np.float64  # integer rewards: lossless


def test_load_state_dict_errors():
    rs = ReturnScaling(gamma=0.99)
    rs.normalize(np.array([1.0]), F1, F1)
    good = rs.state_dict()
    with pytest.raises(
        InvalidParameterError,
        match=r"saved with semantics='sb3' but this "
        r"ReturnScaling has semantics='episodic'",
    ):
        ReturnScaling().load_state_dict(ReturnScaling(semantics="sb3").state_dict())
    with pytest.raises(InvalidParameterError, match=r"saved with gamma=0\.99 .* has gamma=0\.9"):
        ReturnScaling(gamma=0.9).load_state_dict(good)
    with pytest.raises(InvalidParameterError, match=r"missing \['stats'\], unexpected \[\]"):
        ReturnScaling().load_state_dict({k: v for k, v in good.items() if k != "stats"})
    with pytest.raises(InvalidParameterError, match=r"unexpected \['extra'\]"):
        ReturnScaling().load_state_dict({**good, "extra": 1})
    with pytest.raises(InvalidParameterError, match=r"type 'RewardZScore', not 'ReturnScaling'"):
        ReturnScaling().load_state_dict({**good, "type": "RewardZScore"})
    with pytest.raises(InvalidParameterError, match=r"stats: RunningStats: var must be >= 0"):
        ReturnScaling().load_state_dict({**good, "stats": {"mean": 0.0, "var": -1.0, "count": 1}})
    with pytest.raises(InvalidParameterError, match=r"accumulator\[0\] must be a finite float"):
        ReturnScaling().load_state_dict({**good, "accumulator": [float("nan")]})
    f32 = ReturnScaling(semantics="gymnasium", accumulator_dtype="float32")
    with pytest.raises(InvalidParameterError, match=r"not representable in float32"):
        f32.load_state_dict({**f32.state_dict(), "accumulator": [0.1]})
    with pytest.raises(InvalidParameterError, match=r"saved with clip=None .* has clip=\[-1"):
        RewardZScore(clip=1.0).load_state_dict(RewardZScore().state_dict())
    with pytest.raises(InvalidParameterError, match=r"expected the dict returned by state_dict"):
        RewardZScore().load_state_dict([])  # type: ignore[arg-type]


def test_running_stats_errors():
    with pytest.raises(InvalidParameterError, match=r"var must be >= 0, got -1\.0"):
        RunningStats(mean=0.0, var=-1.0, count=1.0)
    with pytest.raises(InvalidParameterError, match=r"count must be > 0, got 0\.0.*initial"):
        RunningStats(mean=0.0, var=1.0, count=0.0)
    with pytest.raises(InvalidParameterError, match=r"mean must be finite, got nan"):
        RunningStats(mean=float("nan"), var=1.0, count=1.0)
    with pytest.raises(NonFiniteRewardError, match=r"sample 1 is"):
        update(RunningStats.initial(), np.array([1.0, np.inf]))
    with pytest.raises(TermShapeError, match=r"non-empty 1-D batch.*shape \(0,\)"):
        update(RunningStats.initial(), np.array([]))
    with pytest.raises(InvalidParameterError, match=r"missing \['count'\]"):
        RunningStats.from_dict({"mean": 0.0, "var": 1.0})


@settings(max_examples=60, deadline=None)
@given(
    hnp.arrays(
        st.sampled_from([np.float64, np.float32]),
        st.integers(1, 300),
        elements=st.floats(-1e6, 1e6, allow_nan=False, width=32),
    )
)
def test_batch_moments_are_bit_identical_to_numpy(x):
    from rewardlab.normalize.running_stats import batch_moments

    mean, m2 = batch_moments(x.copy())
    assert mean == float(np.mean(x, axis=0))
    assert m2 == float(np.var(x, axis=0) * x.shape[0])
