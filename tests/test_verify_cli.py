"""``rewardlab verify``: terminal summary, JSON, exit codes 0 / 1 / 2."""

from __future__ import annotations

import json
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from rewardlab.cli import main

SHAPES = textwrap.dedent(
    """
    import numpy as np

    s = np.arange(64)
    phi8 = -(np.abs(s % 8 - 7) + np.abs(s // 8 - 7)).astype(float)
    phi8[[19, 29, 35, 41, 42, 46, 49, 52, 54, 59, 63]] = 0.0

    def phi_callable(states):
        return phi8[states]

    DIST = np.array([4, 3, 2, 1, 0])

    def progress_bonus(s, a, s2):
        return np.where(DIST[s2] < DIST[s], 0.5, 0.0)

    wrong_shape = np.zeros(3)
    """
)


@pytest.fixture
def workdir(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    (tmp_path / "shapes_for_cli.py").write_text(SHAPES)
    (tmp_path / "chain.txt").write_text("S...G\n")
    monkeypatch.chdir(tmp_path)
    monkeypatch.syspath_prepend(str(tmp_path))
    return tmp_path


def test_invariant_potential_on_a_gymnasium_env(
    workdir: Path, capsys: pytest.CaptureFixture
) -> None:
    code = main(
        [
            "verify",
            "FrozenLake-v1",
            "--env-arg",
            "map_name=8x8",
            "--potential",
            "shapes_for_cli:phi_callable",
        ]
    )
    out = capsys.readouterr().out
    assert code == 0
    assert "verdict: INVARIANT" in out and "64 states" in out and "Ng et al. 1999" in out


def test_non_potential_shaping_on_a_grid_file_json(
    workdir: Path, capsys: pytest.CaptureFixture
) -> None:
    code = main(["verify", "chain.txt", "--shaping", "shapes_for_cli:progress_bonus", "--json"])
    report = json.loads(capsys.readouterr().out)
    assert code == 1
    assert report["invariant"] is False and report["changed_states"] == [3]
    assert report["cycles"][0]["states"] == [2, 3]
    assert report["regret"] == pytest.approx(0.99**3)


def test_npy_potential(workdir: Path, capsys: pytest.CaptureFixture) -> None:
    np.save(workdir / "phi.npy", -np.array([4.0, 3.0, 2.0, 1.0, 0.0]))
    assert main(["verify", "chain.txt", "--gamma", "0.9", "--potential", "phi.npy"]) == 0
    assert "INVARIANT" in capsys.readouterr().out


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["verify", "chain.txt", "--potential", "no_such_module:phi"], "cannot import module"),
        (["verify", "chain.txt", "--potential", "shapes_for_cli:nope"], "has no attribute"),
        (["verify", "chain.txt", "--potential", "shapes_for_cli:wrong_shape"], "got (3,)"),
        (["verify", "chain.txt", "--potential", "phi_without_colon"], "'module:attr'"),
        (["verify", "NoSuchEnv-v0", "--potential", "shapes_for_cli:phi8"], "neither a file"),
        (["verify", "CartPole-v1", "--potential", "shapes_for_cli:phi8"], "no tabular model"),
        (["verify", "chain.txt", "--potential", "missing.npy"], "does not exist"),
        (
            ["verify", "chain.txt", "--gamma", "1.5", "--potential", "shapes_for_cli:phi8"],
            "gamma must be in [0, 1]",
        ),
    ],
)
def test_bad_input_exits_2(
    workdir: Path, capsys: pytest.CaptureFixture, argv: list[str], message: str
) -> None:
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert message in err and err.startswith("rewardlab verify: error:")


def test_argparse_requires_one_shaping(workdir: Path) -> None:
    with pytest.raises(SystemExit) as exc:
        main(["verify", "chain.txt"])
    assert exc.value.code == 2


def test_console_script(workdir: Path) -> None:
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "rewardlab.cli",
            "verify",
            "chain.txt",
            "--shaping",
            "shapes_for_cli:progress_bonus",
        ],
        capture_output=True,
        text=True,
        cwd=workdir,
        timeout=120,
        check=False,
    )
    assert proc.returncode == 1, proc.stderr
    assert "NOT INVARIANT" in proc.stdout and "positive-shaping cycles: 1" in proc.stdout
