"""Fuzz the file loaders and the CLIs: every input gives a valid result or a rewardlab error.

Hypothesis generates reward files (TOML and YAML), study files (TOML) and array files (.npy,
.npz), valid and mutated (tests/fuzz_strategies.py). For every input the Python loader must
return a valid result or raise a :class:`~rewardlab.errors.RewardlabError` with a one-line
message, within 10 s (tests/fuzz_harness.py); where it refuses, the CLI must exit 2 with one
error line and no traceback. Valid inputs must load as written, and an array our loader accepts
must equal what ``np.load(..., allow_pickle=False)`` reads. Derandomized, so CI is reproducible;
``REWARDLAB_FUZZ_EXAMPLES=2000`` runs a deeper, randomized search locally.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest
from fuzz_harness import outcome, run_cli
from fuzz_strategies import (
    arrays,
    mutated_bytes,
    mutated_docs,
    npy_bytes,
    npz_bytes,
    reward_docs,
    study_docs,
    to_toml,
    to_yaml,
)
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import rewardlab as rl
from rewardlab.files import load_npy, load_npz
from rewardlab.irl.demos import Demonstrations
from rewardlab.mdp import load_gridworld
from rewardlab.study.spec import Study

_DEEP = int(os.environ.get("REWARDLAB_FUZZ_EXAMPLES", "0"))
FUZZ = settings(
    max_examples=_DEEP or 40,
    derandomize=not _DEEP,
    deadline=None,
    database=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)
FEW = settings(FUZZ, max_examples=max(_DEEP // 4, 15))
CHAIN = "S...G\n"  # a 5-state chain map


@pytest.fixture(scope="module")
def work(tmp_path_factory: pytest.TempPathFactory) -> Path:
    d = tmp_path_factory.mktemp("fuzz")
    (d / "chain.txt").write_text(CHAIN)
    np.save(d / "phi5.npy", np.zeros(5))
    return d


def _write(path: Path, text: str) -> Path:
    path.write_text(text, encoding="utf-8")
    return path


def _render(doc: dict, fmt: str) -> str:
    return to_toml(doc) if fmt == "toml" else to_yaml(doc)


# ------------------------------------------------------------------------------ reward files ---


@FUZZ
@given(doc=reward_docs(), fmt=st.sampled_from(["toml", "yaml"]))
def test_valid_reward_files_load_as_written(work: Path, doc: dict, fmt: str) -> None:
    path = _write(work / f"reward.{fmt}", _render(doc, fmt))
    reward, error = outcome(rl.load_reward, path)
    assert error is None, f"{error}\n{path.read_text()}"
    assert isinstance(reward, rl.Reward)
    assert reward.names == list(doc["terms"])
    assert reward.weights == {k: v["weight"] for k, v in doc["terms"].items()}


@FUZZ
@given(doc=mutated_docs(reward_docs()), fmt=st.sampled_from(["toml", "yaml"]))
def test_mutated_reward_documents(work: Path, doc: dict, fmt: str) -> None:
    path = _write(work / f"mutated.{fmt}", _render(doc, fmt))
    reward, error = outcome(rl.load_reward, path)
    if error is None:
        assert isinstance(reward, rl.Reward)
        return
    assert path.name in str(error)
    code, _, err = run_cli(["diagnose", "FrozenLake-v1", "--reward", str(path), "--episodes", "1"])
    assert code == 2 and path.name in err, err


@FUZZ
@given(data=st.data(), doc=reward_docs(), fmt=st.sampled_from(["toml", "yaml"]))
def test_corrupted_reward_bytes(work: Path, data: st.DataObject, doc: dict, fmt: str) -> None:
    raw = data.draw(mutated_bytes(_render(doc, fmt).encode()))
    path = work / f"corrupt.{fmt}"
    path.write_bytes(raw)
    reward, error = outcome(rl.load_reward, path)
    assert error is not None or isinstance(reward, rl.Reward)


# ------------------------------------------------------------------------------- study files ---


@FEW
@given(doc=study_docs())
def test_valid_study_files_load_as_written(work: Path, doc: dict) -> None:
    path = _write(work / "study.toml", to_toml(doc))
    study, error = outcome(rl.load_study, path)
    assert error is None, f"{error}\n{path.read_text()}"
    assert isinstance(study, Study)
    assert len(study.seeds) == doc["seeds"] and study.budget == doc["budget"]
    assert sorted(v.name for v in study.variants) == sorted(doc["variants"])


@FUZZ
@given(doc=mutated_docs(study_docs()))
def test_mutated_study_documents(work: Path, doc: dict) -> None:
    path = _write(work / "mutated_study.toml", to_toml(doc))
    study, error = outcome(rl.load_study, path)
    if error is None:
        assert isinstance(study, Study)
        return
    code, _, err = run_cli(["validate", str(path), "--out", str(work / "out"), "--no-progress"])
    assert code == 2, err


@FEW
@given(data=st.data(), doc=study_docs())
def test_corrupted_study_bytes(work: Path, data: st.DataObject, doc: dict) -> None:
    path = work / "corrupt_study.toml"
    path.write_bytes(data.draw(mutated_bytes(to_toml(doc).encode())))
    study, error = outcome(rl.load_study, path)
    assert error is not None or isinstance(study, Study)


# ------------------------------------------------------------------------------------ arrays ---


def _numpy_reads(path: Path) -> object:
    """What numpy itself reads with allow_pickle=False, or None when it refuses."""
    try:
        loaded = np.load(path, allow_pickle=False)
        if isinstance(loaded, np.ndarray):
            return loaded
        with loaded as z:
            return {k: z[k] for k in z.files}
    except Exception:  # numpy's own refusals are many types; only its accepted reads matter
        return None


def _same(a: np.ndarray, b: np.ndarray) -> bool:
    return a.dtype == b.dtype and a.shape == b.shape and np.array_equal(a, b, equal_nan=False)


@FUZZ
@given(arr=arrays())
def test_valid_npy_loads_exactly_or_is_refused_for_its_dtype(work: Path, arr: np.ndarray) -> None:
    path = work / "a.npy"
    path.write_bytes(npy_bytes(arr))
    got, error = outcome(load_npy, path, "fuzz")
    numeric = arr.dtype.kind in "biuf" and arr.dtype.fields is None
    finite = not (arr.dtype.kind == "f" and not np.isfinite(arr).all())
    if numeric and finite:
        assert error is None, error
        assert _same(got, arr)
    else:
        assert error is not None and path.name in str(error)


@FUZZ
@given(data=st.data(), arr=arrays())
def test_corrupted_npy(work: Path, data: st.DataObject, arr: np.ndarray) -> None:
    path = work / "c.npy"
    path.write_bytes(data.draw(mutated_bytes(npy_bytes(arr))))
    got, error = outcome(load_npy, path, "fuzz")
    if error is None:
        ref = _numpy_reads(path)
        assert isinstance(ref, np.ndarray) and _same(got, ref)


@FUZZ
@given(data=st.data(), members=st.dictionaries(st.sampled_from("abc"), arrays(), max_size=3))
def test_corrupted_npz(work: Path, data: st.DataObject, members: dict) -> None:
    raw = npz_bytes(members)
    if data.draw(st.booleans()):
        raw = data.draw(mutated_bytes(raw))
    path = work / "c.npz"
    path.write_bytes(raw)
    got, error = outcome(load_npz, path, "fuzz")
    if error is None:
        ref = _numpy_reads(path)
        assert isinstance(ref, dict) and sorted(ref) == sorted(got)
        assert all(_same(got[k], ref[k]) for k in got)


@FEW
@given(data=st.data(), arr=arrays(shape=(5,)))
def test_verify_cli_with_corrupted_potential(
    work: Path, data: st.DataObject, arr: np.ndarray
) -> None:
    raw = npy_bytes(arr)
    if data.draw(st.booleans()):
        raw = data.draw(mutated_bytes(raw))
    path = work / "phi.npy"
    path.write_bytes(raw)
    _, error = outcome(load_npy, path, "fuzz")
    code, _, err = run_cli(["verify", str(work / "chain.txt"), "--potential", str(path)])
    assert code in (0, 1, 2)
    if error is not None:
        assert code == 2 and path.name in err, err


demo_arrays = st.builds(
    dict,
    states=arrays(shape=(5,)) | st.just(np.array([0, 1, 2, 3, 4])),
    actions=arrays(shape=(4,)) | st.just(np.array([2, 2, 2, 2])),
)


@FEW
@given(data=st.data(), members=demo_arrays)
def test_irl_cli_with_corrupted_demonstrations(
    work: Path, data: st.DataObject, members: dict
) -> None:
    raw = npz_bytes(members)
    if data.draw(st.booleans()):
        raw = data.draw(mutated_bytes(raw))
    path = work / "demos.npz"
    path.write_bytes(raw)
    _, error = outcome(Demonstrations.load, path)
    code, _, err = run_cli(
        ["irl", "--env", str(work / "chain.txt"), "--demos", str(path),
         "--out", str(work / "irl"), "--max-iter", "3"]
    )  # fmt: skip
    assert code in (0, 1, 2)
    if error is not None:
        assert code == 2 and path.name in err, err


# -------------------------------------------------------------------------------------- maps ---


@FUZZ
@given(
    text=st.text(alphabet="#.SGHx \t\n\r*é", max_size=40) | st.just("S..G\n##.H\n"),
    noise=st.binary(max_size=4),
)
def test_grid_map_files(work: Path, text: str, noise: bytes) -> None:
    path = work / "map.txt"
    path.write_bytes(text.encode() + noise)
    mdp, error = outcome(load_gridworld, path, gamma=0.9)
    if error is None:
        assert mdp.n_states == sum(
            ch != "#"
            for ch in "".join(
                ln.rstrip("\n")
                for ln in (text.encode() + noise).decode().splitlines()
                if ln.strip()
            )
        )
    else:
        assert path.name in str(error)
