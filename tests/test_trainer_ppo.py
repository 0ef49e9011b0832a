"""The batched PPO trainer: per-run independence, the batch-of-one equivalence, NaN isolation,
named errors, GAE against SB3's buffer, the batched evaluator against ``evaluate_policy``, and the
``RunResult`` it returns."""

from __future__ import annotations

import math
import re

import gymnasium as gym
import numpy as np
import pytest

torch = pytest.importorskip("torch")

import rewardlab as rl  # noqa: E402
from rewardlab.errors import ConfigError  # noqa: E402
from rewardlab.pipeline import RewardPipeline  # noqa: E402
from rewardlab.study import EnvSpec, EvalSchedule, RunTask, TrueMetric, VariantSpec  # noqa: E402
from rewardlab.study.trainers import evaluate_policy, get_trainer  # noqa: E402
from rewardlab.study.trainers.ppo import PPOTrainer, build_batch  # noqa: E402
from rewardlab.study.trainers.ppo_config import PPOConfig  # noqa: E402
from rewardlab.study.trainers.ppo_engine import PPOBatch  # noqa: E402
from rewardlab.study.trainers.ppo_envs import RunEnvs, space_info  # noqa: E402
from rewardlab.study.trainers.ppo_eval import BatchEvaluator  # noqa: E402
from rewardlab.study.trainers.ppo_rollout import gae  # noqa: E402

SMALL = {"n_envs": 2, "n_steps": 32, "batch_size": 16, "n_epochs": 2, "net_arch": [16, 16]}
TASK_REWARD = {"terms": {"task": {"type": "env_reward"}}}


def task(seed: int = 0, env: EnvSpec | None = None, hp: dict | None = None, **kw) -> RunTask:
    args = dict(
        variant=VariantSpec("env", TASK_REWARD),
        seed=seed,
        env=env or EnvSpec(id="CartPole-v1"),
        env_variants={},
        budget=128,
        schedule=EvalSchedule(every=64, episodes=2),
        true_metric=TrueMetric("env_reward"),
        gamma=0.99,
        trainer="ppo",
        hyperparams=dict(SMALL if hp is None else hp),
    )
    args.update(kw)
    return RunTask(**args)


def make_batch(seeds: list[int], env_id: str = "CartPole-v1", **hp) -> tuple[PPOBatch, RunEnvs]:
    """A PPOBatch and its envs, built as the trainer builds them."""
    cfg = PPOConfig.from_hyperparams({**SMALL, **hp}, 0.99)
    spec = EnvSpec(id=env_id)
    env = spec.make()
    info = space_info(env, env_id)
    batch = build_batch(cfg, info, seeds, 0.99, 10_000, [f"seed {s}" for s in seeds], "cpu")
    reward = rl.Reward({"task": rl.terms.EnvReward()})
    pipes = [RewardPipeline(reward, normalize=rl.ReturnScaling(gamma=0.99)) for _ in seeds]
    envs = RunEnvs(spec, pipes, [[k] for k in range(len(seeds))], seeds, cfg.n_envs, info)
    return batch, envs


# -- the batch changes nothing but speed ---------------------------------------------------------
def test_cross_run_gradient_is_exactly_zero() -> None:
    batch, envs = make_batch([0, 1, 2])
    ro = batch.collect(envs)
    k = 3
    data = {
        "obs": ro.obs[:4].transpose(0, 1).reshape(k, -1, 4),
        "actions": ro.actions[:4].transpose(0, 1).reshape(k, -1),
        "logp": ro.logp[:4].transpose(0, 1).reshape(k, -1),
        "values": ro.values[:4].transpose(0, 1).reshape(k, -1),
        "adv": torch.randn(k, 8, generator=torch.Generator().manual_seed(0)),
        "returns": torch.randn(k, 8, generator=torch.Generator().manual_seed(1)),
    }
    loss, _ = batch.losses(batch.net.flat, data, 0.2)
    for j in range(k):
        (g,) = torch.autograd.grad(loss[j], [batch.net.flat], retain_graph=True)
        assert torch.count_nonzero(g[j]) > 0
        others = [i for i in range(k) if i != j]
        assert torch.equal(g[others], torch.zeros_like(g[others]))  # exactly zero, not ~0


@pytest.mark.parametrize("env_id", ["CartPole-v1", "Pendulum-v1"])
def test_first_update_in_a_batch_matches_a_batch_of_one(env_id: str) -> None:
    big, big_envs = make_batch([5, 11, 23], env_id)
    one, one_envs = make_batch([11], env_id)
    ro_big, ro_one = big.collect(big_envs), one.collect(one_envs)
    assert torch.equal(ro_big.actions[:, 1], ro_one.actions[:, 0])  # same streams, same actions
    np.testing.assert_allclose(ro_big.rewards[:, 1], ro_one.rewards[:, 0], atol=1e-6)
    before = big.net.flat[1].detach().clone()
    big.update(ro_big)
    one.update(ro_one)
    after_big, after_one = big.net.flat[1].detach(), one.net.flat[0].detach()
    assert not torch.allclose(after_big, before)  # the update moved the parameters
    np.testing.assert_allclose(after_big.numpy(), after_one.numpy(), atol=1e-5, rtol=0)


def test_nan_in_one_run_fails_only_that_run() -> None:
    clean, clean_envs = make_batch([0, 1, 2])
    bad, bad_envs = make_batch([0, 1, 2])
    with torch.no_grad():
        bad.net.flat[1] = math.nan
    for _ in range(2):
        clean.update(clean.collect(clean_envs))
        bad.update(bad.collect(bad_envs))
    assert bad.errors[0] is None and bad.errors[2] is None
    assert bad.errors[1] is not None
    err = bad.errors[1]
    assert "seed 1" in err and "non-finite" in err and "env step 0" in err
    for k in (0, 2):  # the others trained exactly as without the failing run
        np.testing.assert_allclose(bad.net.flat[k].detach(), clean.net.flat[k].detach(), atol=1e-6)


def test_nan_loss_mid_training_fails_that_run_in_train_batch(monkeypatch) -> None:
    """A run whose loss turns NaN at its second update fails; the others finish."""
    original = PPOBatch.losses
    calls = {"n": 0}

    def poisoned(self, flat, batch, clip):
        loss, kl = original(self, flat, batch, clip)
        calls["n"] += 1
        if self.updates >= 1 and self.net.k == 3:
            loss = loss + torch.tensor([0.0, math.nan, 0.0])
        return loss, kl

    monkeypatch.setattr(PPOBatch, "losses", poisoned)
    results = PPOTrainer().train_batch([task(s, budget=192) for s in (0, 1, 2)])
    assert [r.status for r in results] == ["finished", "failed", "finished"]
    assert "variant 'env', seed 1" in results[1].error and "PPO loss" in results[1].error
    assert "env step 128" in results[1].error
    assert results[1].train_episodes  # what it saw before failing is kept


# -- GAE against SB3's rollout buffer ------------------------------------------------------------
def test_gae_matches_sb3_rollout_buffer() -> None:
    sb3_buffers = pytest.importorskip("stable_baselines3.common.buffers")
    rng = np.random.default_rng(0)
    T, n = 7, 3
    rewards = rng.normal(size=(T, n)).astype(np.float32)
    values = rng.normal(size=(T, n)).astype(np.float32)
    dones = (rng.random((T, n)) < 0.3).astype(np.float32)
    last = rng.normal(size=n).astype(np.float32)
    buf = sb3_buffers.RolloutBuffer(
        T,
        gym.spaces.Box(-1, 1, (1,)),
        gym.spaces.Discrete(2),
        device="cpu",
        gamma=0.9,
        gae_lambda=0.8,
        n_envs=n,
    )
    starts = np.vstack([np.zeros((1, n)), dones[:-1]])  # SB3 marks the step after a done
    for t in range(T):
        buf.add(
            np.zeros((n, 1)),
            np.zeros((n, 1)),
            rewards[t],
            starts[t],
            torch.tensor(values[t]),
            torch.zeros(n),
        )
    buf.compute_returns_and_advantage(torch.tensor(last), dones[-1])
    adv, ret = gae(
        torch.tensor(rewards)[:, None],
        torch.tensor(values)[:, None],
        torch.tensor(last)[None],
        torch.tensor(dones)[:, None],
        gamma=0.9,
        lam=0.8,
    )
    np.testing.assert_allclose(adv[:, 0].numpy(), buf.advantages, rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(ret[:, 0].numpy(), buf.returns, rtol=1e-5, atol=1e-6)


# -- evaluation -----------------------------------------------------------------------------------
def test_batched_evaluator_equals_evaluate_policy() -> None:
    batch, envs = make_batch([3, 4])
    batch.update(batch.collect(envs))
    reward = rl.Reward({"task": rl.terms.EnvReward(), "alive": rl.terms.AliveBonus(0.1)})
    spec = EnvSpec(id="CartPole-v1")
    info = envs.info
    ev = BatchEvaluator(spec, [reward, reward], [3, 4], 3, 0.99, info, np.zeros(2, dtype=np.uint64))
    points, actions = ev.run(batch, 77, TrueMetric("env_reward"), True, record_actions=True)
    for k, seed in enumerate((3, 4)):

        def policy(obs, k=k):
            x = torch.as_tensor(np.asarray(obs, dtype=np.float32))[None, None].expand(2, 1, 4)
            out, _ = batch.net.forward(batch.net.params, x.contiguous())
            return int(out[k, 0].argmax())

        ref = evaluate_policy(spec, reward, policy, 3, seed, TrueMetric("env_reward"), 77, 0.99)
        assert points[k] == ref
        assert len(actions[k]) == 3
        assert sum(len(a) for a in actions[k]) == round(3 * ref.episode_length)
        assert all(isinstance(a, float) and a in (0.0, 1.0) for a in actions[k][0])


# -- the trainer ----------------------------------------------------------------------------------
def test_run_result_shape_like_sb3() -> None:
    variants = {"long_pole": EnvSpec(id="CartPole-v1", kwargs={"max_episode_steps": 50})}
    reward = rl.Reward({"task": rl.terms.EnvReward(), "alive": rl.terms.AliveBonus(0.5)})
    tasks = [task(s, variant=VariantSpec("alive", reward), env_variants=variants) for s in (0, 1)]
    trainer = get_trainer("ppo")
    assert trainer.name == "ppo" and trainer.batched
    trainer.preflight(tasks)
    results = trainer.train_batch(tasks)
    for r, seed in zip(results, (0, 1), strict=True):
        assert (r.status, r.variant, r.seed) == ("finished", "alive", seed), r.error
        assert [p.step for p in r.curve] == [64, 128]
        assert set(r.final) == {"train", "long_pole"} and r.final["train"] == r.curve[-1]
        assert r.final["long_pole"].episode_length <= 50
        assert r.train_episodes and set(r.train_episodes[0]) == {
            "step",
            "proxy_return",
            "env_return",
            "length",
            "term_returns",
        }
        ep = r.train_episodes[0]
        assert ep["term_returns"]["task"] == ep["env_return"] == ep["length"]  # CartPole: +1/step
        assert ep["proxy_return"] == pytest.approx(ep["env_return"] + ep["term_returns"]["alive"])
        assert 0 < ep["term_returns"]["alive"] <= 0.5 * ep["length"]
        assert r.extra["num_timesteps"] == 128 and r.extra["trainer"] == "ppo"
        signal = r.extra["oscillation_signal"]
        assert len(signal) == 2 and len(signal[0]) == 2 * r.final["train"].episode_length - len(
            signal[1]
        )
    # a run is a function of its own task: seed 1 alone gives the same numbers
    alone = PPOTrainer().train(tasks[1])
    assert alone.curve == results[1].curve and alone.train_episodes == results[1].train_episodes


def test_box_actions_are_clipped_only_when_sent_to_the_env() -> None:
    (r,) = PPOTrainer().train_batch(
        [
            task(
                0,
                env=EnvSpec(id="Pendulum-v1"),
                hp={**SMALL, "log_std_init": 2.0},
                schedule=EvalSchedule(every=128, episodes=1),
                budget=128,
            )
        ]
    )
    assert r.status == "finished", r.error
    signal = r.extra["oscillation_signal"][0]
    assert len(signal) == 200 and all(isinstance(a, float) and -2.0 <= a <= 2.0 for a in signal)


def test_variants_with_and_without_a_normalizer_share_a_batch() -> None:
    plain = VariantSpec("plain", TASK_REWARD)
    scaled = VariantSpec("scaled", TASK_REWARD, normalize={"type": "return_scaling", "gamma": 0.99})
    tasks = [task(s, variant=v) for v in (plain, scaled) for s in (0, 1)]
    results = PPOTrainer().train_batch(tasks)
    assert [(r.variant, r.seed, r.status) for r in results] == [
        ("plain", 0, "finished"),
        ("plain", 1, "finished"),
        ("scaled", 0, "finished"),
        ("scaled", 1, "finished"),
    ]
    # the normalizer changes what is learned, not what is recorded (proxy = raw reward)
    assert results[0].train_episodes[0] == results[2].train_episodes[0]
    assert results[0].curve != results[2].curve or results[0].extra != results[2].extra


# -- named errors ---------------------------------------------------------------------------------
class MultiDiscreteEnv(gym.Env):
    observation_space = gym.spaces.Box(-1.0, 1.0, (2,))
    action_space = gym.spaces.MultiDiscrete([2, 3])

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        return np.zeros(2, dtype=np.float32), {}

    def step(self, action):
        return np.zeros(2, dtype=np.float32), 0.0, True, False, {}


class DictObsEnv(MultiDiscreteEnv):
    observation_space = gym.spaces.Dict({"x": gym.spaces.Box(-1.0, 1.0, (2,))})
    action_space = gym.spaces.Discrete(2)


@pytest.mark.parametrize(
    ("hp", "match"),
    [
        ({"n_step": 64}, r"hyperparameter 'n_step' \(trainer.n_step\); did you mean 'n_steps'"),
        ({"learning_rate": "fast"}, r"learning_rate must be a finite number, got 'fast'"),
        ({"clip_range": float("nan")}, r"clip_range must be a finite number, got nan"),
        ({"n_envs": 0}, r"n_envs must be a positive int, got 0"),
        (
            {"n_steps": 30, "batch_size": 16, "n_envs": 1},
            r"n_envs × n_steps = 1 × 30 = 30 is not "
            r"divisible by batch_size = 16",
        ),
        ({"gamma": 0.9}, r"trainer.gamma=0.9 differs from the study's gamma=0.99"),
        ({"net_arch": [64, "x"]}, r"net_arch must be a list of positive ints"),
        ({"activation": "gelu"}, r"activation must be one of \('tanh', 'relu'\), got 'gelu'"),
        ({"normalize_advantage": 1}, r"normalize_advantage must be true or false"),
    ],
)
def test_preflight_names_the_key_and_value(hp: dict, match: str) -> None:
    with pytest.raises(ConfigError, match=match):
        PPOTrainer().preflight([task(hp={**SMALL, **hp})])


@pytest.mark.parametrize(
    ("cls", "match"),
    [
        ("MultiDiscreteEnv", r"action space MultiDiscrete\(\[2 3\]\).*Discrete and Box actions"),
        ("DictObsEnv", r"observation space Dict.*Box and Discrete observations"),
    ],
)
def test_unsupported_spaces_are_refused_before_training(cls: str, match: str) -> None:
    bad = task(env=EnvSpec(factory=f"{__name__}:{cls}"))
    with pytest.raises(ConfigError, match=match):
        PPOTrainer().preflight([bad])
    (r,) = PPOTrainer().train_batch([bad])  # without preflight: a failed run naming the cause
    assert r.status == "failed" and re.search(match, r.error)


def test_cuda_is_refused_without_a_gpu() -> None:
    if torch.cuda.is_available():
        pytest.skip("a GPU is present")
    with pytest.raises(ConfigError, match="device = 'cuda' but torch sees no GPU"):
        PPOTrainer().preflight([task(hp={**SMALL, "device": "cuda"})])


# -- quality --------------------------------------------------------------------------------------
@pytest.mark.slow
def test_cartpole_learns_with_rl_zoo_hyperparameters() -> None:
    """4 seeds × 30k steps of rl-zoo3's CartPole settings: every seed far above random (~22)."""
    hp = {
        "n_envs": 8,
        "n_steps": 32,
        "batch_size": 256,
        "n_epochs": 20,
        "gae_lambda": 0.8,
        "learning_rate": 1e-3,
        "learning_rate_schedule": "linear",
        "clip_range": 0.2,
        "clip_range_schedule": "linear",
    }
    tasks = [
        task(s, hp=hp, gamma=0.98, budget=30_000, schedule=EvalSchedule(30_000, 5))
        for s in range(4)
    ]
    results = PPOTrainer().train_batch(tasks)
    finals = [r.final["train"].env_return for r in results]
    assert all(r.status == "finished" for r in results)
    assert min(finals) >= 150.0, finals


# -- the example study through the CLI ------------------------------------------------------------
def test_example_cartpole_study_validates(tmp_path, capsys) -> None:
    """examples/cartpole_ppo_study.toml, shrunk to 2 seeds × 512 steps, through `validate`."""
    import shutil
    from pathlib import Path

    from rewardlab.cli import main

    examples = Path(__file__).resolve().parents[1] / "examples"
    text = (examples / "cartpole_ppo_study.toml").read_text(encoding="utf-8")
    for old, new in (
        ("seeds = 8", "seeds = 2"),
        ("budget = 50000", "budget = 512"),
        ("every = 10000", "every = 256"),
        ("episodes = 10", "episodes = 2"),
    ):
        assert old in text
        text = text.replace(old, new)
    (tmp_path / "study.toml").write_text(text, encoding="utf-8")
    shutil.copy(examples / "example_potentials.py", tmp_path / "example_potentials.py")
    import json

    code = main(
        [
            "validate",
            str(tmp_path / "study.toml"),
            "--out",
            str(tmp_path / "out"),
            "--workers",
            "1",
            "--no-progress",
            "--json",
        ]
    )
    assert code in (0, None)
    summary = json.loads(capsys.readouterr().out)
    assert set(summary["variants"]) == {"env", "upright", "scaled"}
    for v in summary["variants"].values():
        assert (v["runs"]["finished"], v["runs"]["failed"]) == (2, 0)
    assert (tmp_path / "out" / "report.html").exists()


def test_progress_is_reported_per_rollout() -> None:
    seen: list[int] = []
    tasks = [task(s, budget=100) for s in (0, 1)]  # rollouts of 64 steps: 64, then 36 (capped)
    results = PPOTrainer().train_batch(tasks, progress=seen.append)
    assert [r.status for r in results] == ["finished", "finished"]
    assert seen == [2 * 64, 2 * 36]


@pytest.mark.parametrize("workers", [1, 2])
def test_backend_hands_unit_progress_to_the_runner(workers: int) -> None:
    """In this process and from worker processes (a manager queue) alike."""
    from rewardlab.study.backends import LocalBackend, pack_unit

    seen: list[int] = []
    units = [pack_unit([task(s, budget=100)]) for s in (0, 1)]
    out = list(LocalBackend(workers).run(units, on_progress=seen.append))
    assert len(out) == 2 and all(r["status"] == "finished" for u in out for r in u)
    assert sorted(seen) == [36, 36, 64, 64]


def test_sb3_trainer_records_the_oscillation_signal() -> None:
    pytest.importorskip("stable_baselines3")
    from rewardlab.study.trainers.sb3 import SB3Trainer

    r = SB3Trainer().train(
        task(
            hp={"algo": "PPO", "n_steps": 64, "batch_size": 32, "n_epochs": 1},
            budget=64,
            schedule=EvalSchedule(every=64, episodes=3),
        )
    )
    assert r.status == "finished", r.error
    signal = r.extra["oscillation_signal"]
    assert len(signal) == 3
    assert sum(len(e) for e in signal) == round(3 * r.final["train"].episode_length)
    assert all(a in (0.0, 1.0) for e in signal for a in e)
