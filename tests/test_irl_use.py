"""Using a learned reward: as a term in rl.Reward / rl.wrap, saved and loaded, and from the CLI."""

from __future__ import annotations

import json
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import rewardlab as rl
from rewardlab.cli import main
from rewardlab.errors import ConfigError, InvalidParameterError
from rewardlab.irl import FeatureReward
from rewardlab.transition import InfoView, Transition


@pytest.fixture(scope="module")
def frozen() -> tuple[rl.mdp.TabularMDP, rl.irl.IRLResult]:
    mdp = rl.mdp.from_gymnasium(gym.make("FrozenLake-v1", is_slippery=False), gamma=0.95)
    expert = rl.mdp.value_iteration(mdp).policy
    demos = rl.irl.rollouts(mdp, expert, 20, horizon=20, seed=0)
    return mdp, rl.irl.maxent(mdp, None, demos, horizon=20)


def test_learned_reward_is_a_term_for_reward_and_wrap(frozen) -> None:
    _, res = frozen
    ev = res.evaluate()
    assert ev.learned_return == pytest.approx(ev.optimal_return)  # imitates the expert
    term = res.term()
    assert isinstance(term, rl.terms.TableReward) and term.table.shape == (16, 4, 16)
    env = rl.wrap(
        gym.make("FrozenLake-v1", is_slippery=False), rl.Reward({"learned": term}), lint=False
    )
    obs, _ = env.reset(seed=0)
    total, learned = 0.0, 0.0
    for a in (1, 1, 2, 1, 2, 2):  # the shortest path to the goal
        obs, r, terminated, _, info = env.step(a)
        total += r
        learned += info["reward_terms"]["learned"]
        if terminated:
            break
    assert terminated and obs == 15 and total == pytest.approx(learned)
    # the term pays r(s) and, on entering the goal, the goal's entry reward
    assert res.reward[15] > 0


def test_save_load_npz_npy_and_toml(frozen, tmp_path: Path) -> None:
    _, res = frozen
    tr = Transition.single(14, np.int64(2), 15, 0.0, True, False)
    want = res.term()(tr)
    npz = res.save(tmp_path / "learned")
    assert npz.suffix == ".npz"
    with np.load(npz, allow_pickle=False) as z:
        assert str(z["format"]) == rl.irl.term.FORMAT
    np.testing.assert_allclose(rl.irl.load_reward_term(npz)(tr), want)
    # features ⇒ reward: the same weights over a feature table, entry reward included
    feat = rl.irl.load_reward_term(npz, features=np.eye(16))
    assert isinstance(feat, FeatureReward) and feat.entry_reward
    np.testing.assert_allclose(feat(tr), want)
    npy = res.save_table(tmp_path / "table.npy")
    np.testing.assert_allclose(rl.irl.load_reward_term(npy)(tr), want)
    toml = tmp_path / "reward.toml"
    toml.write_text('[terms.learned]\ntype = "table_reward"\ntable = "table.npy"\n')
    reward = rl.load_reward(toml)
    total, _ = reward.evaluate(tr)
    np.testing.assert_allclose(total, want)
    np.savez(tmp_path / "other.npz", x=np.zeros(2))
    with pytest.raises(ConfigError, match="not a rewardlab reward file"):
        rl.irl.load_reward_term(tmp_path / "other.npz")


def test_feature_reward_over_observation_features() -> None:
    w = np.array([1.0, -2.0])
    term = FeatureReward(lambda obs: np.asarray(obs, dtype=float), weights=w, entry_reward=True)
    obs = np.array([[1.0, 0.0], [0.0, 1.0]])
    nxt = np.array([[3.0, 0.0], [0.0, 0.0]])
    tr = Transition(
        obs=obs,
        action=np.zeros(2, np.int64),
        next_obs=nxt,
        env_reward=np.zeros(2),
        terminated=np.array([True, False]),
        truncated=np.zeros(2, bool),
        infos=InfoView({}, "vector", 2),
        t=np.zeros(2, np.int64),
        prev_action=None,
        valid=np.ones(2, bool),
    )
    np.testing.assert_allclose(term(tr), [1.0 + 3.0, -2.0])
    layers = ((np.eye(2), np.zeros(2)), (np.ones((2, 1)), np.zeros(1)))
    mlp = FeatureReward(lambda o: np.asarray(o, dtype=float), mlp=layers)
    np.testing.assert_allclose(mlp(tr), np.tanh(obs).sum(axis=1))
    with pytest.raises(InvalidParameterError, match="exactly one of"):
        FeatureReward(np.eye(2), weights=w, mlp=layers)
    bad = FeatureReward(lambda o: np.zeros((2, 3)), weights=w)
    with pytest.raises(rl.errors.TermShapeError, match=r"expected \(N, F\) = \(2, 2\)"):
        bad(tr)


def test_cli_learns_evaluates_and_writes(frozen, tmp_path: Path, capsys) -> None:
    mdp, _ = frozen
    expert = rl.mdp.value_iteration(mdp).policy
    demos = rl.irl.rollouts(mdp, expert, 10, horizon=20, seed=1).save(tmp_path / "demos.npz")
    out = tmp_path / "out"
    code = main(
        [
            "irl",
            "--env",
            "FrozenLake-v1",
            "--env-arg",
            "is_slippery=false",
            "--demos",
            str(demos),
            "--gamma",
            "0.95",
            "--out",
            str(out),
            "--json",
        ]
    )
    assert code == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["converged"] and summary["n_trajectories"] == 10
    assert summary["evaluation"]["regret"] == pytest.approx(0.0, abs=1e-9)
    assert json.loads((out / "summary.json").read_text()) == summary
    reward = rl.load_reward(out / "reward.toml")
    assert list(reward) == ["learned"]
    assert isinstance(rl.irl.load_reward_term(out / "reward.npz"), rl.terms.TableReward)
    bad = tmp_path / "bad.npz"
    np.savez(bad, states=np.array([0, 99]), actions=np.array([1]), lengths=np.array([1]))
    code = main(["irl", "--env", "FrozenLake-v1", "--demos", str(bad), "--out", str(out)])
    err = capsys.readouterr().err
    assert code == 2 and "trajectory 0, step 1: state 99 is out of range" in err
    code = main(["irl", "--env", "NoSuchEnv-v9", "--demos", str(demos), "--out", str(out)])
    assert code == 2 and "neither a file nor a Gymnasium env id" in capsys.readouterr().err


def test_example_runs(tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys) -> None:
    import runpy

    example = Path(__file__).resolve().parents[1] / "examples" / "irl_frozenlake.py"
    monkeypatch.chdir(tmp_path)
    runpy.run_path(str(example), run_name="__main__")
    out = capsys.readouterr().out
    assert "converged" in out and (tmp_path / "frozenlake_reward.npz").is_file()
