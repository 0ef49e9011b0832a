"""AIRL (rewardlab.irl.airl): the discriminator's shaping form, terminal handling, the reward's
file round trip, continuous demos (npz and a real local Minari dataset), bad input, a tiny run."""

from __future__ import annotations

import json
import math

import gymnasium as gym
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import rewardlab as rl
from rewardlab.errors import ConfigError, InvalidParameterError
from rewardlab.irl.airl_nets import AIRLReward, airl_logit, load_airl_reward, shaped_f
from rewardlab.irl.demos_continuous import TransitionDemos
from rewardlab.irl.scripted_experts import (
    mountain_car_expert,
    pendulum_expert,
    pendulum_reward,
    record_demos,
)
from rewardlab.transition import InfoView, Transition

torch = pytest.importorskip("torch")


def _model(gamma: float = 0.9, seed: int = 0) -> AIRLReward:
    rng = np.random.default_rng(seed)

    def layers() -> list[tuple[np.ndarray, np.ndarray]]:
        return [
            (rng.normal(size=(3, 4)), rng.normal(size=4)),
            (rng.normal(size=(4, 1)), rng.normal(size=1)),
        ]

    return AIRLReward(layers(), layers(), "tanh", gamma, [0.1, -0.2, 0.3], [1.0, 2.0, 0.5])


def _hand_mlp(layers: list[tuple[np.ndarray, np.ndarray]], x: np.ndarray) -> float:
    (w1, b1), (w2, b2) = layers
    hidden = [math.tanh(sum(x[i] * w1[i, j] for i in range(3)) + b1[j]) for j in range(4)]
    return sum(hidden[j] * w2[j, 0] for j in range(4)) + b2[0]


def _batch(n: int, terminated: np.ndarray, truncated: np.ndarray, seed: int = 1) -> Transition:
    rng = np.random.default_rng(seed)
    return Transition(
        obs=rng.normal(size=(n, 3)),
        action=rng.normal(size=(n, 1)),
        next_obs=rng.normal(size=(n, 3)),
        env_reward=np.zeros(n),
        terminated=terminated,
        truncated=truncated,
        infos=InfoView([{}] * n, "list", n),
        t=np.arange(n),
        prev_action=None,
        valid=np.ones(n, dtype=bool),
    )


# -- the discriminator's form -------------------------------------------------------------------
def test_g_and_h_are_the_mlps_of_the_standardized_observation() -> None:
    m = _model()
    s = np.array([[0.5, -1.0, 2.0]])
    x = (s[0] - m.obs_mean) / m.obs_std
    assert m.g(s)[0] == pytest.approx(_hand_mlp(m.g_layers, x), abs=1e-12)
    assert m.h(s)[0] == pytest.approx(_hand_mlp(m.h_layers, x), abs=1e-12)


def test_f_is_g_plus_discounted_shaping_with_h_zero_only_at_termination() -> None:
    m = _model(gamma=0.9)
    term = np.array([False, True, False, True])
    trunc = np.array([False, False, True, True])
    tr = _batch(4, term, trunc)
    g, h, h2 = m.g(tr.obs), m.h(tr.obs), m.h(tr.next_obs)
    f = m.f(tr.obs, tr.next_obs, term)
    for i in range(4):
        expected = g[i] + (0.0 if term[i] else 0.9 * h2[i]) - h[i]
        assert f[i] == pytest.approx(expected, abs=1e-12)
    # truncation alone keeps h(s'): row 2 differs from what a merged "done" would give
    assert f[2] != pytest.approx(g[2] - h[2])
    # the Reward of g + shaping is the same f, through rl.PotentialShaping's terminal rule
    total, parts = m.reward(shaping=True).evaluate(tr)
    np.testing.assert_allclose(total, f, atol=1e-12)
    np.testing.assert_allclose(parts["airl_g"], g, atol=1e-12)
    assert m.reward().names == ["airl_g"]


def test_shaped_f_on_torch_tensors_equals_numpy_and_the_logit_is_f_minus_log_pi() -> None:
    rng = np.random.default_rng(3)
    g, h, h2 = rng.normal(size=(3, 6))
    term = np.array([True, False, False, True, False, False])
    ref = shaped_f(g, h, h2, term, 0.95)
    got = shaped_f(*(torch.as_tensor(x) for x in (g, h, h2)), torch.as_tensor(term), 0.95)
    np.testing.assert_allclose(got.numpy(), ref, atol=1e-12)
    # hand values: g=1, h=2, h'=3, γ=0.9 -> 1 + 2.7 − 2 = 1.7; terminated -> 1 − 2 = −1
    assert shaped_f(1.0, 2.0, np.array(3.0), np.array(True), 0.9) == pytest.approx(-1.0)
    logp = np.log(0.25)
    d = 1.0 / (1.0 + math.exp(-airl_logit(1.7, logp)))
    assert d == pytest.approx(math.exp(1.7) / (math.exp(1.7) + 0.25))  # D = e^f / (e^f + π)


@settings(max_examples=40, deadline=None)
@given(
    length=st.integers(1, 12),
    terminated=st.booleans(),
    gamma=st.floats(0.5, 1.0),
    seed=st.integers(0, 2**16),
)
def test_discounted_f_telescopes_to_g_minus_h_at_the_start(length, terminated, gamma, seed):
    """Σ_t γ^t f_t = Σ_t γ^t g(s_t) − h(s_0) (+ γ^T h(s_T) when the episode was truncated)."""
    m = _model(gamma=gamma, seed=seed % 7)
    s = np.random.default_rng(seed).normal(size=(length + 1, 3))
    term = np.zeros(length, dtype=bool)
    term[-1] = terminated
    f = m.f(s[:-1], s[1:], term)
    disc = gamma ** np.arange(length)
    expected = (disc * m.g(s[:-1])).sum() - m.h(s[:1])[0]
    if not terminated:
        expected += gamma**length * m.h(s[-1:])[0]
    assert (disc * f).sum() == pytest.approx(expected, rel=1e-9, abs=1e-9)


# -- files ---------------------------------------------------------------------------------------
def test_save_load_round_trip_gives_the_same_outputs(tmp_path) -> None:
    m = _model()
    pt, js = m.save(tmp_path / "reward")
    assert pt.name == "reward.pt" and js.name == "reward.json"
    arch = json.loads(js.read_text())
    assert arch["hidden"] == [4] and arch["format"] == "rewardlab.irl.airl/1"
    back = load_airl_reward(tmp_path / "reward.json")
    s = np.random.default_rng(5).normal(size=(7, 3))
    np.testing.assert_allclose(back.g(s), m.g(s), rtol=1e-12)
    np.testing.assert_allclose(back.h(s), m.h(s), rtol=1e-12)
    assert back.gamma == 0.9
    # the state dict is tensors only: torch's safe loader reads it
    state = torch.load(pt, weights_only=True)
    assert sorted(state)[:2] == ["g.0.bias", "g.0.weight"]


def test_load_refuses_a_wrong_format_and_missing_keys(tmp_path) -> None:
    m = _model()
    _, js = m.save(tmp_path / "r")
    arch = json.loads(js.read_text())
    js.write_text(json.dumps({**arch, "format": "other"}))
    with pytest.raises(ConfigError, match="key 'format' is 'other'"):
        load_airl_reward(tmp_path / "r")
    js.write_text(json.dumps({**arch, "hidden": [4, 4]}))
    with pytest.raises(ConfigError, match=r"missing key 'g.2.weight'"):
        load_airl_reward(tmp_path / "r")
    with pytest.raises(ConfigError, match="does not exist"):
        load_airl_reward(tmp_path / "nothing")


# -- demos ---------------------------------------------------------------------------------------
def test_both_npz_forms_give_the_same_transitions(tmp_path) -> None:
    obs = np.arange(14.0).reshape(7, 2)  # two episodes: 3 steps + final, 2 steps + final
    act = np.array([[0.1], [0.2], [0.3], [0.4], [0.5]])
    np.savez(tmp_path / "a.npz", observations=obs, actions=act, lengths=np.array([3, 2]))
    a = TransitionDemos.load(tmp_path / "a.npz")
    rows = [0, 1, 2, 4, 5]
    np.testing.assert_array_equal(a.obs, obs[rows])
    np.testing.assert_array_equal(a.next_obs, obs[[r + 1 for r in rows]])
    np.savez(
        tmp_path / "b.npz",
        observations=obs[rows],
        next_observations=obs[[r + 1 for r in rows]],
        actions=act,
        episode_starts=np.array([1, 0, 0, 1, 0], dtype=bool),
        terminations=np.array([0, 0, 1, 0, 0], dtype=bool),
    )
    b = TransitionDemos.load(tmp_path / "b.npz")
    np.testing.assert_array_equal(b.obs, a.obs)
    np.testing.assert_array_equal(b.next_obs, a.next_obs)
    assert b.lengths.tolist() == [3, 2] and b.terminated.tolist() == [0, 0, 1, 0, 0]
    back = TransitionDemos.load(b.save(tmp_path / "c"))
    np.testing.assert_array_equal(back.terminated, b.terminated)


def test_recorded_mountain_car_demos_mark_termination_at_the_goal() -> None:
    d = record_demos("MountainCarContinuous-v0", mountain_car_expert, 2, seed=0)
    last = np.cumsum(d.lengths) - 1
    assert d.terminated[last].all() and d.terminated.sum() == 2
    assert (d.next_obs[last, 0] >= 0.45).all()
    assert d.episode_returns().min() > 80  # +100 at the goal minus 0.1·a² per step


def _write(tmp_path, **arrays):
    p = tmp_path / "d.npz"
    np.savez(p, **arrays)
    return p


@pytest.mark.parametrize(
    ("arrays", "match"),
    [
        (
            {
                "observations": np.array([[0.0, 1.0], [np.nan, 0.0], [1.0, 1.0]]),
                "actions": np.zeros((2, 1)),
                "lengths": np.array([2]),
            },
            r"d\.npz\['observations'\]: holds 1 non-finite value\(s\), the first nan at "
            r"index \(1, 0\)",
        ),
        (
            {
                "observations": np.zeros((3, 2)),
                "actions": np.zeros((2, 1)),
                "lengths": np.array([2, 0]),
            },
            r"key 'lengths' index 1: episode 1 has 0 steps",
        ),
        (
            {
                "observations": np.zeros((3, 2)),
                "actions": np.zeros((2, 1)),
                "lengths": np.array([1, 1]),
                "terminations": np.array([1, 1], dtype=bool),
            },
            r"'observations' has 3 rows",
        ),
        (
            {
                "observations": np.zeros((4, 2)),
                "actions": np.zeros((3, 1)),
                "lengths": np.array([3]),
                "terminations": np.array([1, 0, 0], dtype=bool),
            },
            r"key 'terminations' index 0 is True but step 0 is not its episode's last",
        ),
        (
            {
                "observations": np.zeros((3, 2)),
                "actions": np.zeros((2, 1)),
                "lengths": np.array([2]),
                "extra": np.zeros(2),
            },
            r"unknown key\(s\) \['extra'\]",
        ),
    ],
)
def test_bad_demo_files_name_the_file_key_and_index(tmp_path, arrays, match) -> None:
    with pytest.raises(ConfigError, match=match):
        TransitionDemos.load(_write(tmp_path, **arrays))


def test_demos_that_do_not_fit_the_env_are_refused() -> None:
    with pytest.raises(
        InvalidParameterError,
        match=r"f\.npz: key 'actions' holds NaN or inf at "
        "index 1",
    ):
        TransitionDemos(np.zeros((3, 3)), np.array([[0.0], [np.nan]]), lengths=[2], source="f.npz")
    env = gym.make("Pendulum-v1")
    ok = TransitionDemos(np.zeros((3, 3)), np.zeros((2, 1)), lengths=[2], source="f.npz")
    ok.check(env)
    with pytest.raises(InvalidParameterError, match=r"f\.npz: key 'observations' has 2 values"):
        TransitionDemos(np.zeros((3, 2)), np.zeros((2, 1)), lengths=[2], source="f.npz").check(env)
    with pytest.raises(InvalidParameterError, match=r"key 'actions' holds integer \(discrete\)"):
        TransitionDemos(np.zeros((3, 3)), np.array([0, 1]), lengths=[2], source="f.npz").check(env)
    with pytest.raises(InvalidParameterError, match=r"key 'actions' index 1 is \[3\.0\]"):
        TransitionDemos(np.zeros((3, 3)), np.array([[0.0], [3.0]]), lengths=[2]).check(env)
    with pytest.raises(InvalidParameterError, match="'actions' has 2 values per row"):
        TransitionDemos(np.zeros((3, 3)), np.zeros((2, 2)), lengths=[2]).check(env)
    env.close()
    with pytest.raises(InvalidParameterError, match="key 'actions' is empty"):
        TransitionDemos(np.zeros((1, 3)), np.zeros((0, 1)), lengths=np.zeros(0, int))


@pytest.mark.slow  # minari's DataCollector imports jax (~15 s)
def test_minari_dataset_created_locally_loads_by_id_and_by_path(tmp_path, monkeypatch) -> None:
    minari = pytest.importorskip("minari")
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(tmp_path / "datasets"))
    env = minari.DataCollector(gym.make("MountainCarContinuous-v0"))
    for i in range(2):
        obs, _ = env.reset(seed=i)
        while True:
            obs, _, te, tr, _ = env.step(mountain_car_expert(obs))
            if te or tr:
                break
    ds = env.create_dataset(
        "rewardlab/mcc-expert-v0",
        algorithm_name="sign(velocity)",
        author="rewardlab tests",
        author_email="tests@example.org",
        code_permalink="tests/test_irl_airl.py",
        description="MountainCarContinuous-v0, 2 episodes of a = sign(velocity)",
        eval_env="MountainCarContinuous-v0",
    )
    env.close()
    by_id = TransitionDemos.from_minari("rewardlab/mcc-expert-v0")
    ref = record_demos("MountainCarContinuous-v0", mountain_car_expert, 2, seed=0)
    assert by_id.lengths.tolist() == ref.lengths.tolist()
    np.testing.assert_allclose(by_id.obs, ref.obs, atol=1e-6)
    np.testing.assert_allclose(by_id.next_obs, ref.next_obs, atol=1e-6)
    np.testing.assert_array_equal(by_id.terminated, ref.terminated)
    np.testing.assert_allclose(by_id.episode_returns(), ref.episode_returns(), atol=1e-4)
    by_obj = TransitionDemos.from_minari(ds)
    np.testing.assert_array_equal(by_obj.actions, by_id.actions)
    by_path = TransitionDemos.from_minari(tmp_path / "datasets" / "rewardlab" / "mcc-expert-v0")
    np.testing.assert_array_equal(by_path.obs, by_id.obs)


def test_an_unknown_minari_id_is_a_named_error(tmp_path, monkeypatch) -> None:
    pytest.importorskip("minari")
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(tmp_path))
    with pytest.raises(ConfigError, match="Minari dataset 'rewardlab/nope-v0': not found"):
        TransitionDemos.from_minari("rewardlab/nope-v0")
    with pytest.raises(ConfigError, match="Minari dataset 'rewardlab/nope-v0': not found"):
        rl.irl.airl("Pendulum-v1", "rewardlab/nope-v0")


# -- a tiny end-to-end run -----------------------------------------------------------------------
TINY = {"n_envs": 2, "n_steps": 64, "batch_size": 64, "n_epochs": 2, "net_arch": [16, 16]}


@pytest.mark.slow
def test_tiny_airl_run_and_evaluation_on_pendulum() -> None:
    demos = record_demos("Pendulum-v1", pendulum_expert, 2, seed=0)
    res = rl.irl.airl(
        "Pendulum-v1",
        demos,
        total_steps=256,
        gamma=0.9,
        ppo=TINY,
        hidden=(8,),
        disc_batch_size=32,
        disc_epochs=1,
    )
    assert [r["step"] for r in res.history] == [128.0, 256.0]
    assert all(math.isfinite(r["disc_loss"]) for r in res.history)
    ev = rl.irl.evaluate_airl(
        res, episodes=2, retrain_steps=128, true_reward=pendulum_reward, epic_samples=64
    )
    d = ev.to_dict()
    assert d["expert_episodes"] == 2 and d["random_episodes"] == 2
    assert d["expert_return"] == pytest.approx(float(demos.episode_returns().mean()))
    assert d["expert_return"] > -400 > d["random_return"]  # the scripted expert swings up
    assert d["retrained_episodes"] == 2 and d["retrain_steps"] == 128
    for key in ("policy_return", "retrained_return", "epic"):
        assert math.isfinite(d[key])
    assert 0.0 <= d["epic"] <= 1.0
    assert d["policy_normalized"] == pytest.approx(
        (d["policy_return"] - d["random_return"]) / (d["expert_return"] - d["random_return"])
    )


def test_airl_refuses_unknown_options_and_mismatched_demos() -> None:
    demos = TransitionDemos(np.zeros((3, 2)), np.zeros((2, 1)), lengths=[2], source="x.npz")
    with pytest.raises(InvalidParameterError, match=r"unknown option\(s\) \['steps'\]"):
        rl.irl.airl("Pendulum-v1", demos, steps=10)
    with pytest.raises(InvalidParameterError, match=r"x\.npz: key 'observations' has 2 values"):
        rl.irl.airl("Pendulum-v1", demos, total_steps=128, ppo=TINY)


# -- the CLI -------------------------------------------------------------------------------------
def test_cli_airl_refuses_bad_demos_with_exit_code_2(tmp_path, capsys) -> None:
    from rewardlab.cli import main

    np.savez(
        tmp_path / "d.npz",
        observations=np.zeros((3, 2)),
        actions=np.zeros((2, 1)),
        lengths=np.array([2]),
    )
    argv = [
        "irl",
        "--algo",
        "airl",
        "--env",
        "Pendulum-v1",
        "--demos",
        str(tmp_path / "d.npz"),
        "--out",
        str(tmp_path / "out"),
    ]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert "d.npz: key 'observations' has 2 values per row but the env's" in err
    argv[-3] = str(tmp_path / "missing.npz")
    assert main(argv) == 2
    assert "missing.npz: the file does not exist" in capsys.readouterr().err


@pytest.mark.slow
def test_cli_airl_writes_the_reward_and_irl_json(tmp_path, capsys) -> None:
    from rewardlab.cli import main

    demos = record_demos("Pendulum-v1", pendulum_expert, 2, seed=0).save(tmp_path / "d.npz")
    out = tmp_path / "out"
    argv = [
        "irl",
        "--algo",
        "airl",
        "--env",
        "Pendulum-v1",
        "--demos",
        str(demos),
        "--out",
        str(out),
        "--gamma",
        "0.9",
        "--steps",
        "128",
        "--retrain-steps",
        "128",
        "--episodes",
        "2",
        "--ppo",
        "n_envs=2",
        "--ppo",
        "n_steps=64",
        "--ppo",
        "n_epochs=1",
    ]
    assert main(argv) == 0
    doc = json.loads((out / "irl.json").read_text())
    ev = doc["evaluation"]
    for key in ("expert_return", "random_return", "policy_return", "retrained_return", "epic"):
        assert math.isfinite(ev[key]), key
    assert ev["expert_episodes"] == 2 and ev["policy_episodes"] == 2
    assert doc["config"]["gamma"] == 0.9 and doc["ppo"]["n_steps"] == 64
    back = load_airl_reward(out / "reward")
    assert back.gamma == 0.9 and back.hidden == (32, 32)
    assert "wrote" in capsys.readouterr().out
