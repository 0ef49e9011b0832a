"""``rl.diagnose``: hand-checked statistics on a scripted env, the recommendation rules, errors."""

from __future__ import annotations

import importlib
import json
import math
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from scipy.stats import binomtest

import rewardlab as rl
from rewardlab.diagnose import Episode, default_success, recommend
from rewardlab.diagnose.stats import Distribution, discounted_returns_to_go, gaps_between_nonzero
from rewardlab.errors import EnvInterfaceError, InvalidParameterError, UnknownTermError
from rewardlab.stats import wilson_interval

# --- a tiny scripted env ---------------------------------------------------------------------
# Episode k plays SCRIPTS[k % len]: its env rewards, then how it ends. Actions are ignored.
SCRIPTS: list[tuple[list[float], str]] = [
    ([0.0, 0.0, 1.0], "terminated"),
    ([0.0, 2.0], "truncated"),
    ([0.0, 0.0, 0.0, 0.0], "terminated"),
]


class ScriptedEnv(gym.Env):
    """Plays reward scripts; obs = the step index; ``is_success`` in the last info if given."""

    observation_space = gym.spaces.Box(0.0, 100.0, (1,), np.float64)
    action_space = gym.spaces.Discrete(2)

    def __init__(
        self,
        scripts: list[tuple[list[float], str]] | None = None,
        success_flags: list[bool] | None = None,
    ) -> None:
        self.scripts = SCRIPTS if scripts is None else scripts
        self.success_flags = success_flags
        self.episode = -1
        self.t = 0

    def reset(self, *, seed: int | None = None, options: Any = None) -> tuple[Any, dict]:
        super().reset(seed=seed)
        self.episode += 1
        self.t = 0
        return np.zeros(1), {}

    def step(self, action: Any) -> tuple[Any, float, bool, bool, dict]:
        k = self.episode % len(self.scripts)
        rewards, end = self.scripts[k]
        r = rewards[self.t]
        self.t += 1
        last = self.t == len(rewards)
        info: dict[str, Any] = {}
        if last and self.success_flags is not None:
            info["is_success"] = self.success_flags[k]
        obs = np.array([float(self.t)])
        return obs, r, last and end == "terminated", last and end == "truncated", info


def cost(tr: Any) -> np.ndarray:
    return np.full(tr.num_envs, -0.5)


def scripted_reward() -> rl.Reward:
    return rl.Reward({"task": rl.terms.EnvReward(), "cost": cost}, weights={"cost": 2.0})


@pytest.fixture(scope="module")
def scripted() -> rl.Diagnosis:
    return rl.diagnose(ScriptedEnv(), scripted_reward(), episodes=3, seed=0, gamma=0.5)


# --- tier 1: reference values worked out by hand ----------------------------------------------
def test_per_term_statistics_by_hand(scripted: rl.Diagnosis) -> None:
    # task per step: 0 0 1 | 0 2 | 0 0 0 0 (9 steps). mean 3/9, E[x²] = 5/9, var = 4/9.
    t = scripted.terms["task"]
    assert scripted.steps == 9 and scripted.episodes == 3
    assert t.weight == 1.0
    assert t.mean == pytest.approx(1 / 3, abs=1e-12)
    assert t.std == pytest.approx(2 / 3, abs=1e-12)
    assert (t.min, t.max) == (0.0, 2.0)
    assert t.nonzero_fraction == pytest.approx(2 / 9, abs=1e-12)
    # Σ|task| = 3, Σ|2·(−0.5)| = 9 ⇒ shares 3/12 and 9/12; episode returns (1 + 2 + 0)/3 and
    # 2·(−0.5)·(3 + 2 + 4)/3.
    assert t.abs_share == pytest.approx(0.25, abs=1e-12)
    assert t.episode_return_mean == pytest.approx(1.0, abs=1e-12)
    c = scripted.terms["cost"]
    assert (c.weight, c.mean, c.std, c.min, c.max, c.nonzero_fraction) == (
        2.0, -0.5, 0.0, -0.5, -0.5, 1.0,
    )  # fmt: skip
    assert c.abs_share == pytest.approx(0.75, abs=1e-12)
    assert c.episode_return_mean == pytest.approx(-3.0, abs=1e-12)


def test_lengths_horizon_and_credit_window_by_hand(scripted: rl.Diagnosis) -> None:
    el = scripted.episode_length
    assert (el.n, el.mean, el.median, el.min, el.max) == (3, 3.0, 3.0, 2.0, 4.0)
    assert scripted.truncated_fraction == pytest.approx(1 / 3, abs=1e-12)
    h = scripted.horizon
    assert h.effective_horizon == pytest.approx(2.0, abs=1e-12)  # 1/(1 − 0.5)
    assert h.ratio == pytest.approx(1.5, abs=1e-12)  # 3 / 2
    assert h.discount_at_mean_length == pytest.approx(0.125, abs=1e-12)  # 0.5³
    cw = scripted.credit_window
    # non-zero task rewards at step 3 of episode 0 and step 2 of episode 1; none in episode 2
    assert (cw.gaps.n, cw.gaps.min, cw.gaps.max, cw.gaps.mean) == (2, 2.0, 3.0, 2.5)
    assert cw.fraction_episodes_without == pytest.approx(1 / 3, abs=1e-12)
    assert cw.task_nonzero_fraction == pytest.approx(2 / 9, abs=1e-12)


def test_return_scale_by_hand(scripted: rl.Diagnosis) -> None:
    # raw = task − 1 per step: [-1,-1,0] [-1,1] [-1,-1,-1,-1]; γ = 0.5 returns-to-go:
    rtg = [-1.5, -1.0, 0.0, -0.5, 1.0, -1.875, -1.75, -1.5, -1.0]
    rs = scripted.return_scale
    assert rs.raw_std == pytest.approx(float(np.std(rtg)), abs=1e-12)
    assert rs.raw_episode_std == pytest.approx(float(np.std([-1.5, -0.5, -1.875])), abs=1e-12)
    # ReturnScaling frozen at the end divides every reward by its final scale (no clip).
    assert rs.final_scale is not None and rs.final_scale > 0
    assert rs.normalized_std == pytest.approx(rs.raw_std / rs.final_scale, rel=1e-12)
    assert rs.normalizer == "default ReturnScaling(gamma=0.5)"


def test_success_default_criterion_and_wilson_by_hand(scripted: rl.Diagnosis) -> None:
    # ep 0 terminates on a final +1 above the earlier 0s (success); ep 1 is truncated; ep 2 ends
    # with 0. k = 1, n = 3, z = 1.959964: centre = (1/3 + z²/6)/(1 + z²/3) = 0.426915,
    # half = z/(1 + z²/3)·√(2/27 + z²/36) = 0.365423.
    s = scripted.success
    assert (s.successes, s.episodes, s.rate) == (1, 3, pytest.approx(1 / 3))
    assert s.low == pytest.approx(0.061492, abs=1e-6)
    assert s.high == pytest.approx(0.792340, abs=1e-6)
    assert s.interval == (s.low, s.high)


def test_wilson_reference_values() -> None:
    # 0/10: [0, z²/(n + z²)] = [0, 3.841459/13.841459]; 10/10 is its mirror image. 3/10: centre
    # (0.3 + z²/20)/(1 + z²/10) = 0.355507, half z/(1 + z²/10)·√(0.021 + z²/400) = 0.247716.
    low, high = wilson_interval(0, 10)
    assert low == 0.0 and high == pytest.approx(0.277533, abs=1e-6)
    low, high = wilson_interval(10, 10)
    assert low == pytest.approx(1 - 0.277533, abs=1e-6) and high == 1.0
    low, high = wilson_interval(3, 10)
    assert (low, high) == (pytest.approx(0.107791, abs=1e-6), pytest.approx(0.603222, abs=1e-6))
    low, high = wilson_interval(5, 10, confidence=0.9)  # symmetric about 1/2
    assert low + high == pytest.approx(1.0, abs=1e-12)


@given(n=st.integers(1, 2000), data=st.data())
def test_wilson_matches_scipy_and_contains_estimate(n: int, data: st.DataObject) -> None:
    k = data.draw(st.integers(0, n))
    low, high = wilson_interval(k, n)
    ref = binomtest(k, n).proportion_ci(confidence_level=0.95, method="wilson")
    assert low == pytest.approx(ref.low, abs=1e-12) and high == pytest.approx(ref.high, abs=1e-12)
    assert 0.0 <= low <= k / n <= high <= 1.0


def test_stats_helpers_by_hand() -> None:
    assert discounted_returns_to_go(np.array([1.0, 2.0, 3.0]), 0.5).tolist() == [2.75, 3.5, 3.0]
    assert gaps_between_nonzero(np.array([0.0, 1.0, 0.0, 0.0, -1.0, 1.0])).tolist() == [2, 3, 1]
    assert gaps_between_nonzero(np.array([1e-15, 0.0])).tolist() == []
    d = Distribution.of([])
    assert d.n == 0 and math.isnan(d.mean) and d.to_dict()["mean"] is None


def test_success_from_info_and_custom_success() -> None:
    flags = [False, True, True]  # is_success overrides the terminal-reward rule
    d = rl.diagnose(ScriptedEnv(success_flags=flags), scripted_reward(), episodes=3, gamma=0.5)
    assert d.success.successes == 2
    d = rl.diagnose(
        ScriptedEnv(), scripted_reward(), episodes=6, gamma=0.5, success=lambda ep: ep.length == 4
    )
    assert (d.success.successes, d.success.episodes, d.success.criterion) == (
        2,
        6,
        "custom success()",
    )


def test_default_success_rejects_a_per_step_reward_that_ends() -> None:
    def ep(task: list[float], terminated: bool) -> Episode:
        a = np.array(task)
        return Episode({}, a, a, a, a, terminated, not terminated)

    assert default_success(ep([0.0, 0.0, 1.0], True))
    assert not default_success(ep([1.0, 1.0, 1.0], True))  # CartPole falling
    assert not default_success(ep([0.0, 0.0, 1.0], False))  # truncation is never success
    assert not default_success(ep([-1.0, -1.0, -1.0], True))
    assert default_success(ep([5.0], True))


# --- the recommendation ------------------------------------------------------------------------
def test_frozenlake_8x8_recommends_adding_shaping() -> None:
    env = gym.make("FrozenLake-v1", map_name="8x8")
    d = rl.diagnose(env, rl.Reward({"task": rl.terms.EnvReward()}), episodes=200, seed=0)
    assert d.recommendation == "hybrid"
    assert d.rule == "rule 3: sparse signal and low random success"
    assert d.success.rate < 0.10 and d.success.high < 0.10
    assert d.credit_window.task_nonzero_fraction < 0.01
    first = d.reasons[0]
    # the reasons quote the numbers they used
    assert f"~{d.episode_length.mean:.3g} steps" in first
    assert f"{100 * d.signal_nonzero_fraction:.3g} % of steps" in first
    assert f"random success {100 * d.success.rate:.3g} %" in first
    assert "add potential-based shaping" in first
    assert "hybrid" in str(d).lower() and "potential-based shaping" in str(d)
    # reproducible: a function of the seed
    again = rl.diagnose(
        gym.make("FrozenLake-v1", map_name="8x8"),
        rl.Reward({"task": rl.terms.EnvReward()}),
        episodes=200,
        seed=0,
    )
    assert again.to_dict() == d.to_dict()


def test_cartpole_per_step_reward_is_dense() -> None:
    d = rl.diagnose(gym.make("CartPole-v1"), rl.Reward({"task": rl.terms.EnvReward()}), episodes=50)
    assert d.recommendation == "dense" and d.rule == "rule 1: dense signal"
    assert d.signal_nonzero_fraction == 1.0
    assert d.credit_window.gaps.max == 1.0
    assert d.success.successes == 0  # falling is not success
    assert not any(r.startswith("note:") for r in d.reasons)


def mountain_car_reward() -> rl.Reward:
    progress = rl.PotentialShaping(rl.NegativeDistance(position=[0], goal=[0.45]), gamma=0.99)
    return rl.Reward(
        {"task": rl.terms.EnvReward(), "progress": progress, "effort": rl.terms.ActionCost(0.1)},
        weights={"progress": 10.0},
    )


def test_shaped_mountain_car_is_dense_and_not_told_to_add_shaping() -> None:
    env = gym.make("MountainCarContinuous-v0")
    d = rl.diagnose(env, mountain_car_reward(), episodes=10, seed=0, max_steps=200)
    assert d.recommendation == "dense"
    assert d.signal_terms == ("task", "progress")
    assert d.terms["progress"].nonzero_fraction > 0.9
    assert d.truncated_fraction == 1.0 and d.episode_length.max == 200.0
    assert not any("add potential-based shaping" in r for r in d.reasons)
    assert "RL003" not in d.lint.codes  # shaping γ = learner γ


def test_dense_only_through_a_cost_gets_a_note() -> None:
    env = gym.make("MountainCarContinuous-v0")
    d = rl.diagnose(env, rl.Reward({"task": rl.terms.EnvReward()}), episodes=3, max_steps=300)
    assert d.recommendation == "dense"
    assert any(r.startswith("note:") and "100 % of episodes were truncated" in r for r in d.reasons)


def test_sparse_and_reachable_keeps_the_task_reward_alone() -> None:
    scripts = [([0.0, 0.0, 1.0], "terminated")]  # non-zero on 1/3 of steps, always succeeds
    reward = rl.Reward({"task": rl.terms.EnvReward()})
    d = rl.diagnose(ScriptedEnv(scripts), reward, episodes=20, gamma=0.99)
    assert d.recommendation == "sparse" and d.rule == "rule 2: sparse signal, reachable"
    assert d.success.rate == 1.0
    assert "median 3 steps between task rewards ≤ horizon 1/(1−γ) = 100" in d.reasons[0]
    # the same rewards further apart than the horizon 1/(1 − 0.5) = 2 need shaping
    d = rl.diagnose(ScriptedEnv(scripts), reward, episodes=20, gamma=0.5)
    assert d.recommendation == "hybrid" and d.rule == "rule 3: sparse signal beyond the horizon"
    assert "exceed the horizon 1/(1−γ) = 2" in d.reasons[0]


def test_dense_non_potential_terms_are_named_but_not_signal() -> None:
    reward = rl.Reward({"task": rl.terms.EnvReward(), "cost": cost})
    d = rl.diagnose(ScriptedEnv(), reward, episodes=3, gamma=0.99)
    # the signal is the task alone: non-zero on 2/9 of steps, success 1/3, median gap 2.5 ≤ 100
    assert d.recommendation == "sparse"
    assert d.signal_terms == ("task",) and d.signal_nonzero_fraction == pytest.approx(2 / 9)
    assert any("'cost' is non-zero on 100 % of steps but is not potential-based" in r
               for r in d.reasons)  # fmt: skip


def test_recommend_rules_on_numbers() -> None:
    # γ = 0.75 makes the horizon exactly 1/(1 − γ) = 4; the boundaries are inclusive as documented.
    def label(signal: float, success: float, gap: float) -> str:
        return recommend(
            signal_fraction=signal,
            task_fraction=0.01,
            success_rate=success,
            success_ci=(0.0, 1.0),
            episodes=100,
            mean_length=50.0,
            median_gap=gap,
            fraction_without=0.5,
            gamma=0.75,
        ).label

    assert label(0.5, 0.0, math.inf) == "dense"
    assert label(0.49, 0.1, 4.0) == "sparse"
    assert label(0.49, 0.099, 1.0) == "hybrid"
    assert label(0.49, 0.5, 4.5) == "hybrid"
    assert label(0.49, 0.5, math.inf) == "hybrid"


# --- policies, normalizers, output -------------------------------------------------------------
def test_callable_and_predict_policies() -> None:
    seen: list[float] = []

    def policy(obs: np.ndarray) -> int:
        seen.append(float(obs[0]))
        return 1

    d = rl.diagnose(ScriptedEnv(), scripted_reward(), policy, episodes=3, gamma=0.5)
    assert seen == [0.0, 1.0, 2.0, 0.0, 1.0, 0.0, 1.0, 2.0, 3.0]
    assert d.policy == "test_callable_and_predict_policies.<locals>.policy"

    class Model:
        def __init__(self) -> None:
            self.calls: list[bool] = []

        def predict(self, obs: Any, deterministic: bool = False) -> tuple[int, None]:
            self.calls.append(deterministic)
            return 0, None

    m = Model()
    d = rl.diagnose(ScriptedEnv(), scripted_reward(), m, episodes=3, gamma=0.5)
    assert m.calls == [True] * 9 and d.policy == "Model.predict"


def test_random_policy_is_seeded_and_leaves_env_space_alone() -> None:
    env = gym.make("FrozenLake-v1", map_name="8x8")
    env.action_space.seed(123)
    before = env.action_space.np_random.bit_generator.state
    reward = rl.Reward({"task": rl.terms.EnvReward()})
    a = rl.diagnose(env, reward, episodes=30, seed=3)
    assert env.action_space.np_random.bit_generator.state == before
    b = rl.diagnose(gym.make("FrozenLake-v1", map_name="8x8"), reward, episodes=30, seed=3)
    c = rl.diagnose(gym.make("FrozenLake-v1", map_name="8x8"), reward, episodes=30, seed=4)
    assert a.to_dict() == b.to_dict() and a.to_dict() != c.to_dict()


def test_user_normalizer_is_copied_and_linted() -> None:
    rs = rl.ReturnScaling(gamma=0.9)
    state = rs.state_dict()
    d = rl.diagnose(ScriptedEnv(), scripted_reward(), episodes=3, gamma=0.5, normalize=rs)
    assert rs.state_dict() == state
    assert "RL004" in d.lint.codes  # the normalizer's γ 0.9 differs from the learner's 0.5
    assert d.return_scale.normalizer == "ReturnScaling(gamma=0.9)"
    assert "RL004" in str(d)


def test_max_steps_truncates_and_task_none_uses_env_reward() -> None:
    reward = rl.Reward({"bonus": rl.terms.EnvReward()})
    d = rl.diagnose(ScriptedEnv(), reward, episodes=3, task=None, max_steps=2, gamma=0.5)
    assert d.task is None and d.signal_terms == ("env reward",)
    assert d.episode_length.max == 2.0 and d.truncated_fraction == 1.0
    assert d.credit_window.task_nonzero_fraction == pytest.approx(1 / 6)  # only ep 1's 2.0


def test_to_dict_is_strict_json_and_str_is_readable(scripted: rl.Diagnosis) -> None:
    data = json.loads(json.dumps(scripted.to_dict(), allow_nan=False))
    assert data["recommendation"] in ("sparse", "dense", "hybrid")
    assert data["terms"]["task"]["abs_share"] == pytest.approx(0.25)
    assert data["success"]["successes"] == 1 and data["lint"] == []
    assert data["recommendation_meaning"]
    text = str(scripted)
    for needle in ("task", "cost", "Wilson CI", "1/(1−γ) = 2", "credit window", "return scale",
                   "recommendation", "lint"):  # fmt: skip
        assert needle in text
    gamma1 = rl.diagnose(ScriptedEnv(), scripted_reward(), episodes=3, gamma=1.0)
    assert (
        json.loads(json.dumps(gamma1.to_dict(), allow_nan=False))["horizon"]["effective_horizon"]
        is None
    )  # ∞ is not JSON
    assert "∞" in str(gamma1)


# --- bad input -----------------------------------------------------------------------------------
def test_vector_envs_and_non_envs_are_rejected() -> None:
    reward = rl.Reward({"task": rl.terms.EnvReward()})
    vec = gym.make_vec("CartPole-v1", num_envs=2)
    with pytest.raises(EnvInterfaceError, match=r"single gymnasium\.Env.*2 sub-envs"):
        rl.diagnose(vec, reward)
    vec.close()
    with pytest.raises(EnvInterfaceError, match="got str"):
        rl.diagnose("CartPole-v1", reward)


@pytest.mark.parametrize(
    ("kwargs", "error", "match"),
    [
        ({"episodes": 0}, InvalidParameterError, "episodes must be an integer ≥ 1, got 0"),
        ({"seed": -1}, InvalidParameterError, "seed must be an integer ≥ 0"),
        ({"max_steps": 0}, InvalidParameterError, "max_steps must be None or"),
        ({"gamma": 1.5}, InvalidParameterError, "gamma must be in"),
        ({"task": "goal"}, UnknownTermError, "task='goal' is not a term.*task=None"),
        ({"policy": 42}, InvalidParameterError, "policy must be None"),
        ({"success": "yes"}, InvalidParameterError, "success must be a callable"),
    ],
)
def test_bad_arguments(kwargs: dict[str, Any], error: type[Exception], match: str) -> None:
    with pytest.raises(error, match=match):
        rl.diagnose(ScriptedEnv(), scripted_reward(), **kwargs)


def test_bad_reward_and_endless_env(monkeypatch: pytest.MonkeyPatch) -> None:
    with pytest.raises(InvalidParameterError, match=r"reward must be an rl\.Reward"):
        rl.diagnose(ScriptedEnv(), {"task": rl.terms.EnvReward()})  # type: ignore[arg-type]
    rollouts = importlib.import_module("rewardlab.diagnose.rollouts")
    monkeypatch.setattr(rollouts, "EPISODE_STEP_GUARD", 5)
    endless = ScriptedEnv([([0.0] * 10, "terminated")])
    with pytest.raises(EnvInterfaceError, match=r"still running after 5 steps.*max_steps"):
        rl.diagnose(endless, rl.Reward({"task": rl.terms.EnvReward()}))


def test_mountaincar_constant_reward_carries_no_signal_and_needs_shaping() -> None:
    # -1 on every step, every random episode truncated at 200: the same return -200 each time
    d = rl.diagnose(
        gym.make("MountainCar-v0"), rl.Reward({"task": rl.terms.EnvReward()}), episodes=10, seed=0
    )
    assert d.signal_nonzero_fraction == 1.0 and d.success.rate == 0.0
    assert d.recommendation == "hybrid" and d.rule == "rule 3: sparse signal and low random success"
    assert "takes one value (-1) on 100 % of them" in d.reasons[0]
    assert any("random success 0 %" in r for r in d.reasons)


def test_a_given_policy_is_reported_as_policy_success() -> None:
    d = rl.diagnose(
        gym.make("MountainCar-v0"),
        rl.Reward({"task": rl.terms.EnvReward()}),
        episodes=3,
        seed=0,
        policy=lambda obs: 2,
    )
    text = " ".join(d.reasons)
    assert "policy success 0 %" in text and "random success" not in text
