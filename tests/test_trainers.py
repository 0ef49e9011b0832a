"""Trainer protocol: registry, user-function adapter, seeded evaluation, SB3 smoke runs."""

from __future__ import annotations

import importlib.util
import sys

import gymnasium as gym
import numpy as np
import pytest

import rewardlab as rl
from rewardlab.errors import ConfigError
from rewardlab.study import EnvSpec, EvalSchedule, RunTask, TrueMetric, VariantSpec
from rewardlab.study.trainers import (
    FunctionTrainer,
    TabularQTrainer,
    Trainer,
    episode_seed,
    evaluate_policy,
    get_trainer,
)
from rewardlab.wrappers import RewardEnv

needs_sb3 = pytest.mark.skipif(
    importlib.util.find_spec("stable_baselines3") is None,
    reason="stable-baselines3 (extra 'sb3') is not installed",
)

FL4 = {"map_name": "4x4", "is_slippery": False}
RIGHT, DOWN = 2, 1


def alive_variant(normalize: dict | None = None) -> VariantSpec:
    reward = rl.Reward({"task": rl.terms.EnvReward(), "alive": rl.terms.AliveBonus(0.1)})
    return VariantSpec("alive", reward, normalize=normalize)


def make_task(env: EnvSpec, trainer: str, budget: int = 120, **kw) -> RunTask:
    args = dict(
        variant=alive_variant(),
        seed=7,
        env=env,
        env_variants={},
        budget=budget,
        schedule=EvalSchedule(every=50, episodes=3),
        true_metric=TrueMetric("env_reward"),
        gamma=0.9,
        trainer=trainer,
        hyperparams={},
    )
    args.update(kw)
    return RunTask(**args)


# -- user trainers, importable as f"{__name__}:name" -----------------------------------------------
def walker(env_factory, reward, seed, budget, evaluate, action=DOWN):
    """Walk with one action, evaluating 'down', at the end 'right, right, down × 3, right'."""
    env = env_factory()
    assert isinstance(env, RewardEnv) and env.reward is reward
    env.reset(seed=seed)
    for t in range(budget):
        _, _, terminated, truncated, _ = env.step(action)
        if terminated or truncated:
            env.reset()
        if (t + 1) % 50 == 0:
            evaluate(lambda obs: DOWN, t + 1)
    evaluate(lambda obs: RIGHT if obs in (0, 1, 14) else DOWN, budget)


def never_evaluates(env_factory, reward, seed, budget, evaluate):
    env_factory().reset(seed=seed)


def explodes(env_factory, reward, seed, budget, evaluate):
    raise RuntimeError("boom in the user's trainer")


class ObjectTrainer:
    name = "object"
    batched = False

    def train(self, task):
        return TabularQTrainer().train(task)


class NotATrainer:
    train = None


def test_registry_resolves_builtins_objects_classes_and_functions():
    assert isinstance(get_trainer("tabular_q"), TabularQTrainer)
    assert get_trainer("sb3").name == "sb3" and not get_trainer("sb3").batched
    fn = get_trainer(f"{__name__}:walker")
    assert isinstance(fn, FunctionTrainer) and fn.name == f"{__name__}:walker" and not fn.batched
    obj = get_trainer(f"{__name__}:ObjectTrainer")
    assert isinstance(obj, ObjectTrainer) and isinstance(obj, Trainer)
    assert get_trainer("ppo").name == "ppo" and get_trainer("ppo").batched
    with pytest.raises(ConfigError, match="unknown trainer 'a2c'"):
        get_trainer("a2c")
    with pytest.raises(ConfigError, match="has no attribute 'missing'"):
        get_trainer(f"{__name__}:missing")
    with pytest.raises(ConfigError, match="expected a trainer object"):
        get_trainer(f"{__name__}:NotATrainer")


def test_function_trainer_records_curve_final_and_training_episodes():
    env = EnvSpec(id="FrozenLake-v1", kwargs=FL4)
    shifted = EnvSpec(
        id="FrozenLake-v1", kwargs={"desc": ["SFFF", "FFFH", "FFHH", "HFFG"], "is_slippery": False}
    )
    t = make_task(
        env,
        f"{__name__}:walker",
        env_variants={"shifted": shifted},
        variant=alive_variant({"type": "return_scaling", "gamma": 0.9}),
        hyperparams={"action": DOWN},
    )
    res = get_trainer(t.trainer).train(t)
    assert res.status == "finished", res.error
    # 'down' from 0: 0 -> 4 -> 8 -> 12 (a hole) in 3 steps; env return 0, alive 2 × 0.1
    assert [p.step for p in res.curve] == [50, 100, 120]
    assert res.curve[0].episode_length == 3.0 and res.curve[0].true_metric == 0.0
    assert res.curve[0].term_returns == pytest.approx({"task": 0.0, "alive": 0.2}, rel=1e-12)
    # the last policy reaches the goal in 6 steps on the training map, a hole on the shifted one
    assert res.final["train"] == res.curve[-1]
    assert res.final["train"].true_metric == 1.0 and res.final["train"].episode_length == 6.0
    ref = evaluate_policy(
        shifted,
        t.variant,
        lambda o: RIGHT if o in (0, 1, 14) else DOWN,
        3,
        7,
        t.true_metric,
        120,
        0.9,
    )
    assert res.final["shifted"] == ref and ref.true_metric == 0.0 and ref.episode_length == 4.0
    assert len(res.train_episodes) == 40  # 120 steps of 3-step episodes
    first = res.train_episodes[0]
    assert first["step"] == 3 and first["length"] == 3 and first["env_return"] == 0.0
    assert set(first["term_returns"]) == {"task", "alive"}
    assert first["proxy_return"] == pytest.approx(0.2, rel=1e-12)
    assert [e["step"] for e in res.train_episodes] == list(range(3, 121, 3))


def test_function_trainer_failures_are_returned_not_raised():
    env = EnvSpec(id="FrozenLake-v1", kwargs=FL4)
    res = FunctionTrainer(explodes).train(make_task(env, "x"))
    assert res.status == "failed" and "boom in the user's trainer" in res.error
    assert "Traceback" in res.error and res.variant == "alive" and res.seed == 7
    res = FunctionTrainer(never_evaluates).train(make_task(env, "x"))
    assert res.status == "failed" and "evaluate(policy, step)" in res.error
    res = FunctionTrainer(walker).train(make_task(env, "x", hyperparams={"speed": 2}))
    assert res.status == "failed" and "speed" in res.error


def test_evaluate_policy_is_seeded_per_episode_and_matches_a_plain_loop():
    env = EnvSpec(id="FrozenLake-v1", kwargs={"map_name": "4x4", "is_slippery": True})
    variant = alive_variant()
    metric = TrueMetric("success", threshold=0.7)  # FrozenLake-v1's registered threshold

    def policy(obs):
        return (DOWN, RIGHT)[int(obs) % 2]

    a = evaluate_policy(env, variant, policy, 20, 3, metric, 0, 0.9)
    assert a == evaluate_policy(env, variant, policy, 20, 3, metric, 0, 0.9)
    assert a != evaluate_policy(env, variant, policy, 20, 4, metric, 0, 0.9)
    plain = gym.make("FrozenLake-v1", map_name="4x4", is_slippery=True)
    returns, lengths, successes = [], [], []
    for i in range(20):
        obs, _ = plain.reset(seed=episode_seed(3, i))
        ret, n, terminated, truncated = 0.0, 0, False, False
        while not (terminated or truncated):
            obs, r, terminated, truncated, _ = plain.step(policy(obs))
            ret, n = ret + r, n + 1
        returns.append(ret)
        lengths.append(n)
        successes.append(float(ret >= 0.7))  # the goal, not a hole (both terminate)
    assert a.env_return == sum(returns) / 20 and a.episode_length == sum(lengths) / 20
    assert a.true_metric == sum(successes) / 20
    assert sum(successes) < sum(1 for n in lengths if n < 100)  # some episodes end in holes
    alive = [0.1 * (n - 1) if n < 100 else 0.1 * n for n in lengths]
    assert a.term_returns["alive"] == pytest.approx(sum(alive) / 20, rel=1e-9)


# -- Stable-Baselines3 ---------------------------------------------------------------------------


def sb3_task(**kw) -> RunTask:
    base = dict(
        variant=alive_variant({"type": "return_scaling", "gamma": 0.99}),
        env_variants={"short": EnvSpec(id="CartPole-v1", max_episode_steps=30)},
        schedule=EvalSchedule(every=100, episodes=2),
        gamma=0.99,
        hyperparams={"algo": "A2C", "n_steps": 5},
    )
    base.update(kw)
    return make_task(EnvSpec(id="CartPole-v1"), "sb3", budget=300, **base)


@needs_sb3
def test_sb3_smoke_reward_terms_reach_the_training_episodes():
    t = sb3_task()
    res = get_trainer("sb3").train(t)
    assert res.status == "finished", res.error
    assert [p.step for p in res.curve] == [100, 200, 300]
    assert set(res.final) == {"train", "short"} and res.final["train"] == res.curve[-1]
    assert res.final["short"].episode_length <= 30
    assert res.extra["algo"] == "A2C" and res.extra["num_timesteps"] == 300
    eps = res.train_episodes
    assert len(eps) >= 3 and eps[-1]["step"] <= 300
    for e in eps:
        assert set(e["term_returns"]) == {"task", "alive"}
        assert e["term_returns"]["task"] == e["env_return"] == e["length"]  # CartPole: +1 a step
        alive = 0.1 * (e["length"] - 1)  # every step but the terminating one
        assert e["term_returns"]["alive"] == pytest.approx(alive, rel=1e-12)
        assert e["proxy_return"] == pytest.approx(e["env_return"] + alive, rel=1e-12)
    again = get_trainer("sb3").train(t)  # seeded: the same run twice
    assert again.to_dict()["curve"] == res.to_dict()["curve"]
    assert again.train_episodes == res.train_episodes


@needs_sb3
def test_sb3_configuration_errors_fail_the_run():
    for hp, text in (
        ({"algo": "TRPO"}, "algo must be one of"),
        ({"algo": "A2C", "gamma": 0.5}, "differs from the study's gamma"),
        ({"algo": "A2C", "seed": 1}, "trainer.seed is set by rewardlab"),
    ):
        res = get_trainer("sb3").train(sb3_task(hyperparams=hp))
        assert res.status == "failed" and text in res.error


@needs_sb3
def test_sb3_missing_extra_names_the_extra(monkeypatch):
    monkeypatch.setitem(sys.modules, "stable_baselines3", None)
    res = get_trainer("sb3").train(sb3_task())
    assert res.status == "failed" and "pip install 'rewardlab[sb3]'" in res.error


@needs_sb3
def test_sb3_dqn_on_a_discrete_tabular_env():
    t = make_task(
        EnvSpec(id="FrozenLake-v1", kwargs=FL4),
        "sb3",
        budget=200,
        hyperparams={
            "algo": "dqn",
            "learning_starts": 50,
            "buffer_size": 500,
            "policy_kwargs": {"net_arch": [8]},
        },
    )
    res = get_trainer("sb3").train(t)
    assert res.status == "finished", res.error
    assert [p.step for p in res.curve] == [50, 100, 150, 200]
    assert all(set(e["term_returns"]) == {"task", "alive"} for e in res.train_episodes)
    assert np.isfinite([p.proxy_return for p in res.curve]).all()
