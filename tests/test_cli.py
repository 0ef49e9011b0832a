"""The ``rewardlab`` command line: one error line per failure, prefix once, for every command."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

from rewardlab.cli import error_line, main


def _bad_inputs(tmp: Path) -> dict[str, list[str]]:
    """For each sub-command, arguments that reach its code and fail there with a RewardlabError."""
    np.save(tmp / "phi.npy", np.zeros(3))
    (tmp / "broken.toml").write_text("[reward\n", encoding="utf-8")
    return {
        "verify": ["verify", "FrozenLake-v1", "--potential", str(tmp / "missing.npy")],
        "diagnose": ["diagnose", "FrozenLake-v1", "--reward", str(tmp / "missing.toml")],
        "irl": ["irl", "--env", "FrozenLake-v1", "--demos", str(tmp / "missing.npz"),
                "--out", str(tmp / "irl")],
        "validate": ["validate", str(tmp / "broken.toml"), "--out", str(tmp / "study")],
        "report": ["report", str(tmp / "nothing-here")],
    }  # fmt: skip


@pytest.mark.parametrize("command", ["verify", "diagnose", "irl", "validate", "report"])
def test_every_command_prints_its_prefix_once(
    command: str,
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    monkeypatch.chdir(tmp_path)
    argv = _bad_inputs(tmp_path)[command]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    prefix = f"rewardlab {command}:"
    assert err.startswith(f"{prefix} error: "), err
    assert err.count(prefix) == 1, err
    assert err.count("error:") == 1, err
    assert "Traceback" not in err


def test_error_line_strips_the_repeated_prefix_and_keeps_other_text() -> None:
    exc = ValueError("rewardlab verify: rewardlab verify: --shaping: bad")
    assert error_line("verify", exc) == "rewardlab verify: error: --shaping: bad"
    # a message naming another command keeps it: only this command's own prefix is removed
    exc = ValueError("run 'rewardlab validate STUDY.toml --out DIR' first.")
    assert error_line("report", exc) == (
        "rewardlab report: error: run 'rewardlab validate STUDY.toml --out DIR' first."
    )


def test_diagnose_reward_module_attr_resolves_from_the_current_directory(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    (tmp_path / "my_cli_reward_mod.py").write_text(
        "import rewardlab as rl\n"
        "reward = rl.Reward({'task': rl.terms.EnvReward(), 'alive': rl.terms.AliveBonus(0.5)})\n"
        "not_a_reward = 3\n",
        encoding="utf-8",
    )
    monkeypatch.chdir(tmp_path)
    path_before = list(sys.path)
    argv = ["diagnose", "FrozenLake-v1", "--reward", "my_cli_reward_mod:reward",
            "--episodes", "5", "--json"]  # fmt: skip
    assert main(argv) == 0
    out = capsys.readouterr().out
    assert '"alive"' in out
    assert sys.path == path_before  # the current directory was importable only while resolving
    assert main(["diagnose", "FrozenLake-v1", "--reward", "my_cli_reward_mod:not_a_reward"]) == 2
    err = capsys.readouterr().err
    assert "names a int, not an rl.Reward" in err and err.count("rewardlab diagnose:") == 1
