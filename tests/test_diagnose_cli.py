"""``rewardlab diagnose``: terminal output, ``--json``, reward files, policies, exit codes."""

from __future__ import annotations

import json
import sys
import textwrap
from pathlib import Path

import pytest

from rewardlab.cli import main

REWARD_TOML = textwrap.dedent(
    """
    [terms.task]
    type = "env_reward"

    [terms.alive]
    type = "alive_bonus"
    bonus = 0.1
    """
)

POLICY = textwrap.dedent(
    """
    def always_left(obs):
        return 0
    """
)


@pytest.fixture
def workdir(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    (tmp_path / "reward.toml").write_text(REWARD_TOML)
    (tmp_path / "diagnose_cli_policy.py").write_text(POLICY)
    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(sys, "path", list(sys.path))  # the CLI puts the cwd on sys.path
    monkeypatch.delitem(sys.modules, "diagnose_cli_policy", raising=False)
    return tmp_path


def test_frozenlake_json(capsys: pytest.CaptureFixture[str]) -> None:
    argv = ["diagnose", "FrozenLake-v1", "--env-kwargs", '{"map_name": "8x8"}', "--json"]
    assert main([*argv, "--episodes", "200", "--seed", "0"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["env"] == "FrozenLake-v1" and data["episodes"] == 200
    assert data["recommendation"] == "hybrid"
    assert data["success"]["successes"] == 0 and data["success"]["high"] < 0.02
    assert "add potential-based shaping" in data["reasons"][0]
    assert set(data["terms"]) == {"task"} and data["lint"] == []


def test_reward_file_and_policy_terminal_output(
    workdir: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    argv = ["diagnose", "CartPole-v1", "--reward", "reward.toml", "--episodes", "5"]
    assert main([*argv, "--policy", "diagnose_cli_policy:always_left", "--gamma", "0.9"]) == 0
    out = capsys.readouterr().out
    assert out.startswith("rewardlab diagnose: CartPole-v1 — 5 episodes")
    assert "always_left policy" in out and "γ = 0.9" in out
    for needle in ("alive", "Wilson CI", "1/(1−γ) = 10 steps", "recommendation DENSE", "lint"):
        assert needle in out


def test_task_flag(workdir: Path, capsys: pytest.CaptureFixture[str]) -> None:
    argv = ["diagnose", "CartPole-v1", "--reward", "reward.toml", "--episodes", "3", "--json"]
    assert main([*argv, "--task", "alive"]) == 0
    assert json.loads(capsys.readouterr().out)["task"] == "alive"
    assert main([*argv, "--task", ""]) == 0
    assert json.loads(capsys.readouterr().out)["signal_terms"] == ["env reward"]


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["CartPole-v1", "--episodes", "0"], "episodes must be an integer ≥ 1"),
        (["NoSuchEnv-v0"], "cannot make env 'NoSuchEnv-v0'"),
        (["CartPole-v1", "--env-kwargs", "{bad"], "--env-kwargs must be a JSON object"),
        (["CartPole-v1", "--env-kwargs", "[1]"], "--env-kwargs must be a JSON object"),
        (["CartPole-v1", "--env-kwargs", '{"bogus": 1}'], "bad --env-kwargs"),
        (["CartPole-v1", "--reward", "missing.toml"], "no such reward file"),
        (["CartPole-v1", "--reward", "reward.toml", "--task", "goal"], "--task NAME"),
        (["CartPole-v1", "--policy", "no_such_module_xyz:f"], "cannot import module"),
        (["CartPole-v1", "--policy", "not-a-ref"], "expected a reference"),
        (["CartPole-v1", "--gamma", "2"], "gamma must be in [0, 1]"),
    ],
)
def test_bad_input_exits_2(
    workdir: Path, capsys: pytest.CaptureFixture[str], extra: list[str], message: str
) -> None:
    assert main(["diagnose", *extra]) == 2
    err = capsys.readouterr().err
    assert err.startswith("rewardlab diagnose: error: ") and message in err


def test_argparse_errors_exit_2(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exc:
        main(["diagnose"])
    assert exc.value.code == 2
    with pytest.raises(SystemExit) as exc:
        main(["diagnose", "CartPole-v1", "--episodes", "many"])
    assert exc.value.code == 2
    capsys.readouterr()
