"""Demonstrations: arrays, .npz files, rollouts, Minari-like datasets, and their rejection."""

from __future__ import annotations

import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import rewardlab as rl
from rewardlab.errors import ConfigError, InvalidParameterError, MissingExtraError
from rewardlab.irl import Demonstrations


def grid() -> rl.mdp.TabularMDP:
    return rl.mdp.gridworld(["S..", ".#.", "..G"], gamma=0.9)  # 8 states, goal terminal


def test_npz_round_trip_with_and_without_final_states(tmp_path: Path) -> None:
    demos = Demonstrations(states=[[0, 1, 2], [0, 3]], actions=[[2, 2], [1]])
    path = demos.save(tmp_path / "d")
    assert path.name == "d.npz"
    back = Demonstrations.load(path)
    assert [s.tolist() for s in back.states] == [[0, 1, 2], [0, 3]]
    assert [a.tolist() for a in back.actions] == [[2, 2], [1]]
    np.savez(tmp_path / "flat.npz", states=[0, 1, 0], actions=[2, 2, 1], lengths=[2, 1])
    flat = Demonstrations.load(tmp_path / "flat.npz")
    assert [s.tolist() for s in flat.states] == [[0, 1], [0]]
    np.savez(
        tmp_path / "eq.npz",
        states=np.array([[0, 1, 2], [0, 3, 5]]),
        actions=np.array([[2, 2], [1, 1]]),
    )
    assert Demonstrations.load(tmp_path / "eq.npz").lengths.tolist() == [2, 2]


@pytest.mark.parametrize(
    ("arrays", "message"),
    [
        (
            {"states": [0, 1, 2, 0], "actions": [2, 2, 1], "lengths": [2, 0]},
            r"trajectory 1 is empty \(lengths\[1\] = 0\)",
        ),
        (
            {"states": [0, 1, 2], "actions": [2, 2, 1, 1], "lengths": [2, 1]},
            r"lengths sum to 3 actions but actions holds 4",
        ),
        (
            {"states": [0, 1, 2, 3, 4, 5, 6], "actions": [2, 2, 1], "lengths": [2, 1]},
            r"states holds 7 entries; .* must hold 3 \(no final states\) or 5",
        ),
        (
            {"states": [0, 1, -2], "actions": [2, 2, 1], "lengths": [2, 1]},
            r"trajectory 1, step 0: state -2 is negative",
        ),
        (
            {"states": [0.0, 1.5, 2.0], "actions": [2, 2, 1], "lengths": [2, 1]},
            r"index 1 holds 1.5, not an integer",
        ),
        ({"actions": [2, 2, 1], "lengths": [2, 1]}, r"missing key\(s\) \['states'\]"),
    ],
)
def test_bad_npz_files_are_rejected_naming_trajectory_and_index(
    tmp_path: Path, arrays: dict, message: str
) -> None:
    path = tmp_path / "bad.npz"
    data: dict[str, Any] = {k: np.asarray(v) for k, v in arrays.items()}
    np.savez(path, **data)
    with pytest.raises((InvalidParameterError, ConfigError), match=message) as info:
        Demonstrations.load(path)
    assert str(path) in str(info.value)


def test_pickled_npz_is_never_loaded(tmp_path: Path) -> None:
    path = tmp_path / "pickled.npz"
    np.savez(path, states=np.array([object()], dtype=object), actions=np.array([0]))
    with pytest.raises(ConfigError, match="without unpickling"):
        Demonstrations.load(path)
    with pytest.raises(ConfigError, match="does not exist"):
        Demonstrations.load(tmp_path / "missing.npz")


@pytest.mark.parametrize(
    ("states", "actions", "message"),
    [
        ([[0, 1, 9]], [[2, 2]], r"trajectory 0, step 2: state 9 is out of range \[0, 8\)"),
        ([[0, 1], [0, 1, 2]], [[2], [2, 7]], r"trajectory 1, step 1: action 7 is out of range"),
        ([[0, 3, 5, 6, 7, 7]], [[1, 1, 2, 2, 2]], r"trajectory 0, step 4: state 7 is terminal"),
        ([[0, 2]], [[2]], r"trajectory 0, step 0: the transition state 0 --action 2--> state 2"),
    ],
)
def test_demonstrations_inconsistent_with_the_mdp_are_rejected(
    states: list, actions: list, message: str
) -> None:
    with pytest.raises(InvalidParameterError, match=message):
        rl.irl.maxent(grid(), None, Demonstrations(states, actions), horizon=4)


def test_structural_errors_name_the_trajectory() -> None:
    with pytest.raises(InvalidParameterError, match="trajectory 1 is empty"):
        Demonstrations(states=[[0, 1], [0]], actions=[[2], []])
    with pytest.raises(InvalidParameterError, match="trajectory 0 has 1 states for 3 actions"):
        Demonstrations(states=[[0]], actions=[[1, 1, 1]])
    with pytest.raises(InvalidParameterError, match="2 state sequences but 1 action"):
        Demonstrations(states=[[0], [1]], actions=[[1]])
    with pytest.raises(InvalidParameterError, match="no trajectory has an action at step 2"):
        rl.irl.maxent(grid(), None, Demonstrations([[0, 1, 2]], [[2, 2]]), horizon=5)


def test_rollouts_and_empirical_occupancy() -> None:
    mdp = grid()
    policy = rl.mdp.value_iteration(mdp).policy
    demos = rl.irl.rollouts(mdp, policy, 50, horizon=10, seed=0)
    assert len(demos) == 50 and all(mdp.terminal[s[-1]] for s in demos.states)
    occ = demos.occupancy(mdp, 10)
    exact = rl.irl.visitation(mdp, policy, horizon=10)
    # deterministic grid and policy: the empirical occupancy is exact, terminal mass included
    np.testing.assert_allclose(occ.state, exact.discounted, atol=1e-12)
    assert exact.per_step is not None
    np.testing.assert_allclose(occ.per_step, exact.per_step, atol=1e-12)
    assert occ.arrival[mdp.terminal].sum() == pytest.approx(0.9**3)  # goal entered at step 3


def test_truncated_trajectories_leave_the_per_step_estimate() -> None:
    mdp = grid()
    demos = Demonstrations(states=[[0, 1, 2], [0, 3]], actions=[[2, 2], [1]])
    occ = demos.occupancy(mdp, 2)
    # step 1 is seen in both trajectories (state 1 and state 3), step 2 only in the first
    np.testing.assert_allclose(occ.per_step[1, [1, 3]], [0.5, 0.5])
    assert occ.per_step[2, 2] == 1.0


@dataclass
class _Episode:
    id: int
    observations: np.ndarray
    actions: np.ndarray


class _Dataset:
    """The part of a MinariDataset's interface that from_minari reads."""

    def __init__(self, episodes: list[_Episode]) -> None:
        self.episodes = episodes

    def iterate_episodes(self, episode_indices: list[int] | None = None):
        ids = range(len(self.episodes)) if episode_indices is None else episode_indices
        return (self.episodes[i] for i in ids)


def test_from_minari_dataset_object() -> None:
    ds = _Dataset(
        [
            _Episode(0, np.array([0, 1, 2]), np.array([2, 2])),
            _Episode(1, np.array([0, 3]), np.array([1])),
        ]
    )
    demos = Demonstrations.from_minari(ds)
    assert demos.lengths.tolist() == [2, 1]
    assert Demonstrations.from_minari(ds, episode_indices=[1]).lengths.tolist() == [1]
    boxes = _Dataset([_Episode(4, np.zeros((3, 2)), np.array([2, 2]))])
    with pytest.raises(InvalidParameterError, match="episode 4 has observations of dtype float64"):
        Demonstrations.from_minari(boxes)
    onehot = _Dataset([_Episode(0, np.eye(8)[[0, 1, 2]], np.array([2, 2]))])
    mapped = Demonstrations.from_minari(onehot, index=lambda o: np.argmax(o, axis=1))
    assert mapped.states[0].tolist() == [0, 1, 2]


def test_from_minari_id_needs_the_extra(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(sys.modules, "minari", None)  # as if not installed
    with pytest.raises(MissingExtraError, match=r"rewardlab\[minari\]"):
        Demonstrations.from_minari("D4RL/door/human-v2")
