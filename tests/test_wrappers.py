"""The three wrappers (Gymnasium Env, Gymnasium VectorEnv, SB3 VecEnv) agree on the same data."""

from __future__ import annotations

import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode, SyncVectorEnv
from scripted import make_drift

import rewardlab as rl


def full_reward(gamma: float = 0.95) -> rl.Reward:
    return rl.Reward(
        {
            "task": rl.terms.EnvReward(),
            "success": rl.terms.SuccessBonus(bonus=2.0),
            "shaping": rl.PotentialShaping(lambda o: -np.abs(o[..., 0] - 2.0), gamma=gamma),
            "effort": rl.terms.ActionCost(scale=0.1),
            "smooth": rl.terms.ActionSmoothness(scale=0.05),
            "safety": rl.terms.SafetyPenalty("clearance", margin=0.5),
            "alive": rl.terms.AliveBonus(0.01),
        },
        weights={"shaping": 3.0, "effort": 0.5},
    )


def single_env_trace(seed: int, actions: np.ndarray, normalize=None):
    """Per-transition (reward, raw, terms) of one sub-env replayed in a single wrapped env."""
    env = rl.wrap(make_drift(), full_reward(), normalize=normalize, lint=False)
    env.reset(seed=seed)
    out = []
    episodes = []
    for a in actions:
        _, r, terminated, truncated, info = env.step(a)
        out.append((r, info["reward_raw"], info["reward_terms"], info["reward_env"]))
        if terminated or truncated:
            episodes.append(info["episode_reward_terms"])
            env.reset()
    return out, episodes


def _actions(n_steps: int, num_envs: int) -> np.ndarray:
    return np.random.default_rng(1).uniform(-1, 1, size=(n_steps, num_envs, 1))


@pytest.mark.parametrize("num_envs", [1, 3])
@pytest.mark.parametrize("mode", [AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP])
def test_vector_wrapper_matches_single_env(num_envs, mode):
    n_steps = 40
    actions = _actions(n_steps, num_envs)
    envs = SyncVectorEnv([make_drift for _ in range(num_envs)], autoreset_mode=mode)
    wrapped = rl.wrap(envs, full_reward(), lint=False)
    wrapped.reset(seed=10)
    per_env = [[] for _ in range(num_envs)]
    per_env_episodes = [[] for _ in range(num_envs)]
    used_actions = [[] for _ in range(num_envs)]
    pending = np.zeros(num_envs, dtype=bool)
    for k in range(n_steps):
        _, r, terminated, truncated, info = wrapped.step(actions[k])
        for i in range(num_envs):
            if mode == AutoresetMode.NEXT_STEP and pending[i]:
                assert r[i] == 0.0 and all(v[i] == 0.0 for v in info["reward_terms"].values())
                continue
            used_actions[i].append(actions[k, i])
            terms = {name: float(v[i]) for name, v in info["reward_terms"].items()}
            per_env[i].append(
                (float(r[i]), float(info["reward_raw"][i]), terms, float(info["reward_env"][i]))
            )
            if terminated[i] or truncated[i]:
                assert info["_episode_reward_terms"][i]
                per_env_episodes[i].append(
                    {name: float(v[i]) for name, v in info["episode_reward_terms"].items()}
                )
        pending = terminated | truncated
    for i in range(num_envs):
        ref, ref_episodes = single_env_trace(10 + i, np.array(used_actions[i]))
        assert len(ref) == len(per_env[i]) > 10
        for (r1, raw1, t1, e1), (r2, raw2, t2, e2) in zip(ref, per_env[i], strict=True):
            assert r1 == pytest.approx(r2, abs=1e-12)
            assert raw1 == pytest.approx(raw2, abs=1e-12)
            assert e1 == e2
            assert t1 == pytest.approx(t2, abs=1e-12)
        assert len(ref_episodes) >= 2
        assert ref_episodes == [pytest.approx(e, abs=1e-12) for e in per_env_episodes[i]]


@pytest.mark.parametrize("num_envs", [1, 3])
def test_sb3_wrapper_matches_single_env_and_same_step_vector(num_envs):
    pytest.importorskip("stable_baselines3")
    from stable_baselines3.common.vec_env import DummyVecEnv

    n_steps = 40
    actions = _actions(n_steps, num_envs)
    venv = DummyVecEnv([make_drift for _ in range(num_envs)])
    venv.seed(10)
    wrapped = rl.wrap(venv, full_reward(), normalize=rl.ReturnScaling(0.95), lint=False)
    assert type(wrapped).__name__ == "RewardVecEnv"
    wrapped.reset()
    envs = SyncVectorEnv(
        [make_drift for _ in range(num_envs)], autoreset_mode=AutoresetMode.SAME_STEP
    )
    gym_wrapped = rl.wrap(envs, full_reward(), normalize=rl.ReturnScaling(0.95), lint=False)
    gym_wrapped.reset(seed=10)
    per_env = [[] for _ in range(num_envs)]
    for k in range(n_steps):
        _, r, dones, infos = wrapped.step(actions[k])
        _, r2, terminated, truncated, info2 = gym_wrapped.step(actions[k])
        assert r.dtype == np.float32
        np.testing.assert_allclose(r, r2, rtol=1e-6)  # SB3 hands float32 to the learner
        np.testing.assert_array_equal(dones, terminated | truncated)
        for i in range(num_envs):
            # DummyVecEnv stores env rewards in a float32 buffer: agreement to float32 precision
            raw = infos[i]["reward_raw"]
            assert raw == pytest.approx(info2["reward_raw"][i], rel=1e-6)
            per_env[i].append((raw, infos[i]["reward_terms"]))
            if dones[i]:
                assert infos[i]["TimeLimit.truncated"] == bool(truncated[i])
                assert infos[i]["episode_reward_terms"] == pytest.approx(
                    {n: v[i] for n, v in info2["episode_reward_terms"].items()}, rel=1e-6
                )
    for i in range(num_envs):
        ref, _ = single_env_trace(10 + i, actions[:, i])
        for (_, raw1, t1, _), (raw2, t2) in zip(ref, per_env[i], strict=True):
            assert raw1 == pytest.approx(raw2, rel=1e-6)
            assert t1 == pytest.approx(t2, rel=1e-6)


@pytest.mark.parametrize(
    "make_norm",
    [
        lambda: None,
        lambda: rl.ReturnScaling(0.95),
        lambda: rl.ReturnScaling(0.95, semantics="gymnasium"),
        lambda: rl.ReturnScaling(0.95, semantics="sb3"),
        lambda: rl.RewardZScore(clip=2.0),
    ],
)
def test_single_env_fast_path_equals_one_env_vector(make_norm):
    """RewardEnv runs the pipeline's single-env loop shape (Python scalars, step_single); a
    one-env vector wrapper runs the batched one (arrays, step). Same numbers, step by step."""
    n_steps = 40
    actions = _actions(n_steps, 1)
    ref, ref_episodes = single_env_trace(3, actions[:, 0], normalize=make_norm())
    envs = SyncVectorEnv([make_drift], autoreset_mode=AutoresetMode.SAME_STEP)
    wrapped = rl.wrap(envs, full_reward(), normalize=make_norm(), lint=False)
    wrapped.reset(seed=3)
    episodes = []
    for k in range(n_steps):
        _, r, terminated, truncated, info = wrapped.step(actions[k])
        r1, raw1, terms1, env1 = ref[k]
        assert type(r1) is float and type(raw1) is float
        assert r[0] == pytest.approx(r1, rel=1e-12, abs=1e-12)
        assert info["reward_raw"][0] == pytest.approx(raw1, rel=1e-12, abs=1e-12)
        assert {name: float(v[0]) for name, v in info["reward_terms"].items()} == terms1
        assert info["reward_env"][0] == env1
        if terminated[0] or truncated[0]:
            episodes.append({n: float(v[0]) for n, v in info["episode_reward_terms"].items()})
    assert len(episodes) >= 3
    assert ref_episodes[: len(episodes)] == [pytest.approx(e, rel=1e-12) for e in episodes]


def test_disabled_autoreset_with_reset_mask():
    envs = SyncVectorEnv([make_drift, make_drift], autoreset_mode=AutoresetMode.DISABLED)
    wrapped = rl.wrap(envs, full_reward(), lint=False)
    wrapped.reset(seed=0)
    actions = _actions(30, 2)
    ends = 0
    for k in range(30):
        _, _, terminated, truncated, info = wrapped.step(actions[k])
        done = terminated | truncated
        if done.any():
            ends += int(done.sum())
            assert info["_episode_reward_terms"].tolist() == done.tolist()
            wrapped.reset(options={"reset_mask": done})
    assert ends >= 2


def test_sb3_callback_records_each_term_in_the_logger(tmp_path):
    pytest.importorskip("stable_baselines3")
    from stable_baselines3 import A2C
    from stable_baselines3.common.logger import configure
    from stable_baselines3.common.vec_env import DummyVecEnv

    from rewardlab.sb3 import RewardTermsCallback

    venv = rl.wrap(DummyVecEnv([make_drift, make_drift]), full_reward(), lint=False)
    model = A2C("MlpPolicy", venv, n_steps=8, seed=0, device="cpu")
    model.set_logger(configure(str(tmp_path), ["csv"]))
    callback = RewardTermsCallback()
    model.learn(64, callback=callback, log_interval=1)
    assert callback.episodes > 0
    header = (tmp_path / "progress.csv").read_text().splitlines()[0].split(",")
    for name in full_reward():
        assert f"reward_terms/{name}" in header


def test_step_before_reset_is_an_error():
    env = rl.wrap(make_drift(), full_reward(), lint=False)
    with pytest.raises(rl.errors.EnvInterfaceError, match="reset"):
        env.step(np.zeros(1))


def test_wrap_rejects_unknown_env_and_non_reward():
    with pytest.raises(rl.errors.EnvInterfaceError, match=r"gymnasium\.Env"):
        rl.wrap(object(), full_reward())
    with pytest.raises(rl.errors.InvalidParameterError, match=r"rl\.Reward"):
        rl.wrap(gym.make("CartPole-v1"), {"task": rl.terms.EnvReward()})


def test_previous_action_observation_silences_the_markov_warning():
    env = gym.make("MountainCarContinuous-v0")
    reward = rl.Reward({"smooth": rl.terms.ActionSmoothness(0.1)})
    with pytest.warns(rl.errors.LintWarning, match="RL005"):
        rl.wrap(env, reward)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        wrapped = rl.wrap(rl.PreviousActionObservation(env), reward)
    wrapped.reset(seed=0)
    obs, r, *_ = wrapped.step(np.array([0.5], dtype=np.float32))
    assert obs.shape == (3,) and obs[-1] == 0.5 and r == 0.0
    obs, r, *_ = wrapped.step(np.array([-0.5], dtype=np.float32))
    assert r == pytest.approx(-0.1 * 1.0)


@pytest.mark.parametrize(("semantics", "zeroed"), [("episodic", True), ("gymnasium", False)])
def test_explicit_reset_restarts_the_return_accumulator(semantics, zeroed):
    env = rl.wrap(
        make_drift(max_steps=50),
        full_reward(),
        normalize=rl.ReturnScaling(0.95, semantics=semantics),
        lint=False,
    )
    env.reset(seed=0)
    for _ in range(2):
        _, _, terminated, truncated, _ = env.step(np.zeros(1))
        assert not (terminated or truncated)
    g = env.normalizer.accumulator.copy()
    assert g[0] != 0.0
    env.reset()  # mid-episode: Gymnasium's single-env NormalizeReward keeps G; episodic does not
    assert env.normalizer.accumulator.tolist() == ([0.0] if zeroed else g.tolist())
