"""Rewards from TOML and YAML files; errors name the file and the key path."""

from __future__ import annotations

import textwrap

import numpy as np
import pytest

import rewardlab as rl
from rewardlab.transition import Transition

QUICKSTART_TOML = """
[terms.task]
type = "env_reward"

[terms.progress]
type = "potential_shaping"
weight = 10.0
gamma = 0.99
potential = { type = "negative_distance", position = 0, goal = [0.45] }

[terms.effort]
type = "action_cost"
scale = 0.1

[terms.custom]
type = "cfg_user_terms:double_env_reward"
"""

USER_MODULE = """
import numpy as np

def double_env_reward(tr):
    return 2.0 * tr.env_reward

def discrete_phi(obs):
    return -np.asarray(obs, dtype=float)
"""


@pytest.fixture
def user_module(tmp_path, monkeypatch):
    (tmp_path / "cfg_user_terms.py").write_text(USER_MODULE)
    monkeypatch.syspath_prepend(str(tmp_path))
    return tmp_path


def write(tmp_path, name, text):
    path = tmp_path / name
    path.write_text(textwrap.dedent(text))
    return path


def test_toml_matches_the_python_reward(tmp_path, user_module):
    reward = rl.load_reward(write(tmp_path, "reward.toml", QUICKSTART_TOML))
    assert reward.names == ["task", "progress", "effort", "custom"]
    assert reward.weights == {"task": 1.0, "progress": 10.0, "effort": 1.0, "custom": 1.0}
    tr = Transition.single(
        np.array([0.0, 0.0]), np.array([1.0]), np.array([0.2, 0.0]), 0.5, False, False
    )
    total, values = reward.evaluate(tr)
    assert values["progress"][0] == pytest.approx(0.99 * -0.25 + 0.45)
    assert values["effort"][0] == pytest.approx(-0.1)
    assert values["custom"][0] == 1.0
    assert total[0] == pytest.approx(0.5 + 10 * (0.99 * -0.25 + 0.45) - 0.1 + 1.0)


def test_yaml_and_weights_table_and_npy_table(tmp_path, user_module):
    np.save(tmp_path / "r.npy", np.array([1.0, 2.0, 3.0]))
    path = write(
        tmp_path,
        "reward.yaml",
        """
        terms:
          table: {type: table_reward, table: r.npy}
          shaped:
            type: potential_shaping
            gamma: 0.9
            potential: {type: state, fn: "cfg_user_terms:discrete_phi"}
        weights: {table: 0.5}
        on_nonfinite: zero
    """,
    )
    reward = rl.load_reward(path)
    assert reward.weights == {"table": 0.5, "shaped": 1.0} and reward.on_nonfinite == "zero"
    tr = Transition.single(2, 0, 1, 0.0, False, False)
    values = reward.evaluate(tr)[1]
    assert values["table"].tolist() == [3.0]
    assert values["shaped"].tolist() == [pytest.approx(0.9 * -1.0 + 2.0)]


@pytest.mark.parametrize(
    ("text", "match"),
    [
        (
            "[terms.task]\ntype = 'env_rewrd'\n",
            r"reward.toml: terms.task.type: unknown term type 'env_rewrd'",
        ),
        ("[terms.task]\nkind = 'env_reward'\n", r"terms.task: missing key 'type'"),
        (
            "[terms.e]\ntype = 'action_cost'\nscal = 0.1\n",
            r"terms.e: unknown key\(s\) \['scal'\].*allowed: \['scale', 'costs'\]",
        ),
        (
            "[terms.e]\ntype = 'action_cost'\nscale = -0.1\n",
            r"terms.e: ActionCost: scale must be > 0",
        ),
        ("[terms.e]\ntype = 'action_cost'\nweight = 'big'\n", r"terms.e.weight: expected a number"),
        (
            "[terms.p]\ntype = 'potential_shaping'\ngamma = 1.2\npotential = [0.0]\n",
            r"terms.p: PotentialShaping: gamma must be in \[0, 1\]",
        ),
        (
            "[terms.p]\ntype = 'potential_shaping'\ngamma = 0.9\n",
            r"terms.p: missing required key\(s\) \['potential'\]",
        ),
        (
            "[terms.t]\ntype = 'env_reward'\n[weights]\ntsk = 1.0\n",
            r"weights.tsk: no term named 'tsk'",
        ),
        (
            "[terms.t]\ntype = 'nosuchmodule_xyz:f'\n",
            r"terms.t.type: cannot import module 'nosuchmodule_xyz'",
        ),
        ("terms = 3\n", r"key 'terms' must be a non-empty table"),
        ("[terms.t\n", r"reward.toml: not valid TOML"),
        ("[terms.t]\ntype='env_reward'\n[extra]\n", r"unknown top-level key\(s\) \['extra'\]"),
    ],
)
def test_malformed_files_name_file_and_key_path(tmp_path, text, match):
    path = write(tmp_path, "reward.toml", text)
    with pytest.raises(rl.errors.ConfigError, match=match):
        rl.load_reward(path)


def test_missing_and_unknown_file_types(tmp_path):
    with pytest.raises(rl.errors.ConfigError, match="no such reward file"):
        rl.load_reward(tmp_path / "absent.toml")
    with pytest.raises(rl.errors.ConfigError, match=r"unknown reward file type '.json'"):
        rl.load_reward(write(tmp_path, "r.json", "{}"))
