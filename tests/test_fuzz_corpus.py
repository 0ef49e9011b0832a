"""Every hand-made nasty file in tests/fuzz_corpus/ loads or is refused with a one-line error.

The files are written by ``tests/fuzz_corpus/make_corpus.py`` and named for what they are; those
with ``_valid_`` in their name must load, all others must raise a rewardlab error, both from the
Python loaders and from the CLIs (exit code 2, one line on stderr, no traceback).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from fuzz_harness import outcome, run_cli

import rewardlab as rl
from rewardlab.files import load_npy, load_npz
from rewardlab.irl.demos import Demonstrations
from rewardlab.mdp import load_gridworld
from rewardlab.study.spec import load_study

CORPUS = Path(__file__).resolve().parent / "fuzz_corpus"
FILES = sorted(p for p in CORPUS.iterdir() if p.name != "make_corpus.py" and p.is_file())
CHAIN = CORPUS / "map_valid_chain.txt"  # 5 states: the size of the valid .npy potentials
# Well-formed arrays of the wrong shape for the 5-state chain: they load, and verify refuses them.
WRONG_FOR_USE = {"npy_wrong_shape.npy", "npy_wrong_length.npy"}


def _valid(path: Path) -> bool:
    return "_valid" in path.name


def _load(path: Path) -> object:
    kind = path.name.split("_", 1)[0]
    if kind == "reward":
        return rl.load_reward(path)
    if kind == "study":
        return load_study(path)
    if kind == "npy":
        return load_npy(path, "corpus")
    if kind == "npz":
        return load_npz(path, "corpus")
    if kind == "demos":
        demos = Demonstrations.load(path)
        return demos.occupancy(load_gridworld(CHAIN, gamma=0.9), horizon=None)
    if kind == "map":
        return load_gridworld(path, gamma=0.9)
    raise AssertionError(f"corpus file {path.name} has no known kind prefix")


def _cli(path: Path, tmp: Path) -> list[str]:
    kind = path.name.split("_", 1)[0]
    if kind == "reward":
        return ["diagnose", "FrozenLake-v1", "--reward", str(path), "--episodes", "2"]
    if kind == "study":
        return ["validate", str(path), "--out", str(tmp / "out"), "--no-progress"]
    if kind == "npy":
        flag = "--shaping" if "shaping" in path.name else "--potential"
        return ["verify", str(CHAIN), "--gamma", "0.9", flag, str(path)]
    if kind == "demos":
        return ["irl", "--env", str(CHAIN), "--demos", str(path), "--out", str(tmp / "irl"),
                "--max-iter", "20"]  # fmt: skip
    if kind == "map":
        return ["verify", str(path), "--potential", str(CORPUS / "npy_valid_potential.npy")]
    raise AssertionError(kind)


def test_the_corpus_is_complete() -> None:
    assert len(FILES) >= 60
    kinds = {p.name.split("_", 1)[0] for p in FILES}
    assert kinds == {"reward", "study", "npy", "demos", "map"}


@pytest.mark.parametrize("path", FILES, ids=[p.name for p in FILES])
def test_loader(path: Path) -> None:
    result, error = outcome(_load, path)
    if _valid(path) or path.name in WRONG_FOR_USE:
        assert error is None, f"{path.name} should load: {error}"
    else:
        assert error is not None, f"{path.name} loaded as {result!r}"
        msg = str(error)
        assert path.name in msg, f"the message does not name the file: {msg}"


@pytest.mark.parametrize("path", FILES, ids=[p.name for p in FILES])
def test_cli(path: Path, tmp_path: Path) -> None:
    code, _, err = run_cli(_cli(path, tmp_path))
    if _valid(path):
        assert code in (0, 1), err
    else:
        assert code == 2, err
        assert path.name in err, err


def test_npy_corpus_values_are_what_the_names_say() -> None:
    arr = load_npy(CORPUS / "npy_valid_fortran_order_shaping.npy", "corpus")
    assert arr.shape == (5, 4, 5) and arr.flags.f_contiguous and not arr.any()
    np.testing.assert_array_equal(load_npy(CORPUS / "npy_valid_potential.npy", "x"), np.zeros(5))
