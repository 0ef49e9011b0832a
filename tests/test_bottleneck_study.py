"""A study's [reference] table: parsing with key paths, preflight, the reference scored under each
variant's reward, the "Reward or algorithm?" verdicts in summary.json and in the report."""

from __future__ import annotations

import json

import numpy as np
import pytest

from rewardlab.errors import ConfigError
from rewardlab.irl import Demonstrations
from rewardlab.study import Study, run_study
from rewardlab.study.reference import ReferenceSpec, reference_from_dict
from rewardlab.study.spec import study_from_dict

TASK = {"type": "env_reward"}
# FrozenLake 4x4, not slippery: an alive bonus of 0.1 a step out-earns the goal's 1 over 100 steps,
# so the learner on that reward learns to stay on the ice (true metric 0): the reward's fault
VARIANTS = {
    "true_reward": {"terms": {"task": TASK}},
    "alive": {"terms": {"task": TASK, "alive": {"type": "alive_bonus", "bonus": 0.1}}},
}
PATH = {0: 1, 4: 1, 8: 2, 9: 1, 13: 2, 14: 2}  # down, down, right, down, right, right: the goal
EXPERT = f"""
PATH = {PATH!r}

def act(obs):
    return PATH.get(int(obs), 0)
"""


def study(tmp_path, reference, seeds=6, budget=20_000):
    (tmp_path / "expert.py").write_text(EXPERT)
    return Study(
        name="reference",
        env={"id": "FrozenLake-v1", "kwargs": {"map_name": "4x4", "is_slippery": False}},
        variants=VARIANTS,
        seeds=seeds,
        budget=budget,
        evaluation={"every": budget // 2, "episodes": 5},
        true_metric="env_reward",
        reference=reference,
        base_dir=tmp_path,
    )


@pytest.mark.parametrize(
    ("table", "message"),
    [
        ({"variant": "truth"}, "reference.variant: 'truth' is not a variant of this study"),
        ({"variant": "true_reward", "policy": "m:f"}, "give exactly one of"),
        ({}, "give exactly one of"),
        ({"policy": "no_colon"}, "reference.policy: expected 'package.module:attr'"),
        ({"variant": "true_reward", "pairing": True}, "unknown key(s) ['pairing']"),
        ({"variant": "true_reward", "paired": "yes"}, "reference.paired: expected true or false"),
        ({"demonstrations": "d.npz", "paired": True}, "cannot be paired"),
        ({"variant": "true_reward", "min_effect": [1.0]}, "reference.min_effect: expected one"),
        ({"variant": "true_reward", "min_effect": -1}, "reference.min_effect: expected a finite"),
        ({"variant": "true_reward", "rel_min_effect": "x"}, "reference.rel_min_effect"),
        ("true_reward", "reference: expected a table"),
    ],
)
def test_reference_table_errors_name_the_key_path(table, message) -> None:
    data = {"env": "FrozenLake-v1", "variants": VARIANTS, "reference": table}
    with pytest.raises(ConfigError) as err:
        study_from_dict(data, source="study.toml")
    assert str(err.value).startswith("study.toml: reference")
    assert message in str(err.value)


def test_reference_defaults_and_spec_hash_stability() -> None:
    ref = reference_from_dict({"policy": "m:f", "min_effect": [0.5, 0.1]}, "s", ["a"])
    assert ref == ReferenceSpec("policy", "m:f", True, (0.5, 0.1), 0.1, None)
    assert reference_from_dict({"demonstrations": "d.npz"}, "s", ["a"]).paired is False
    plain = study_from_dict({"env": "FrozenLake-v1", "variants": VARIANTS})
    assert "reference" not in plain.to_dict()  # a study without one keeps its old spec hash
    with_ref = study_from_dict(
        {"env": "FrozenLake-v1", "variants": VARIANTS, "reference": {"variant": "true_reward"}}
    )
    assert with_ref.to_dict()["reference"] == {
        "variant": "true_reward",
        "paired": True,
        "rel_min_effect": 0.1,
    }
    assert with_ref.spec_hash() != plain.spec_hash()


def test_preflight_refuses_what_cannot_be_evaluated(tmp_path) -> None:
    bad = study(tmp_path, {"policy": "expert:PATH"})  # a dict, not a callable
    with pytest.raises(ConfigError, match=r"reference.policy: 'expert:PATH' is a dict"):
        run_study(bad, out=tmp_path / "out", progress=False, workers=1)
    missing = study(tmp_path, {"demonstrations": "nowhere.npz"})
    with pytest.raises(ConfigError, match=r"reference\.demonstrations"):
        run_study(missing, out=tmp_path / "out2", progress=False, workers=1)
    sb3 = study(tmp_path, {"variant": "true_reward"})
    sb3.trainer = "sb3"
    from rewardlab.study.reference import check_reference

    with pytest.raises(ConfigError, match="needs each run's final policy"):
        check_reference(sb3)


def test_variant_reference_end_to_end(tmp_path) -> None:
    res = run_study(
        study(tmp_path, {"variant": "true_reward"}), out=tmp_path / "out", progress=False, workers=1
    )
    b = res.summary["bottleneck"]
    assert list(b["variants"]) == ["alive"]  # the reference variant is not compared with itself
    alive = b["variants"]["alive"]
    assert alive["verdict"] == "reward", alive["explanation"]
    assert alive["paired"] and alive["n_learner"] == 6 and alive["n_reference"] == 6
    # the reference walks to the goal in 6 steps: true 1; alive reward 1 + 0.1 x 5 (not on the
    # terminating step)
    assert alive["true_gap"]["reference"] == pytest.approx(1.0)
    assert alive["proxy_gap"]["reference"] == pytest.approx(1.5)
    assert alive["true_gap"]["learner"] == pytest.approx(0.0)
    on_disk = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert on_disk["bottleneck"]["variants"]["alive"]["verdict"] == "reward"
    page = (tmp_path / "out" / "report.html").read_text()
    section = page[page.index('id="bottleneck"') : page.index('id="learning-curves"')]
    assert "Reward or algorithm?" in section and "<strong>reward</strong>" in section
    from rewardlab.report.terminal import terminal_table

    assert "reward or algorithm? alive: reward" in terminal_table(res.summary, use_rich=False)


def test_policy_and_demonstration_references(tmp_path) -> None:
    res = run_study(
        study(tmp_path, {"policy": "expert:act"}),
        out=tmp_path / "p",
        progress=False,
        workers=1,
        report=False,
    )
    v = res.summary["bottleneck"]["variants"]
    assert set(v) == {"true_reward", "alive"}
    assert v["alive"]["verdict"] == "reward"
    assert v["true_reward"]["true_gap"]["reference"] == pytest.approx(1.0)
    assert v["alive"]["proxy_gap"]["reference"] == pytest.approx(1.5)
    states = [0, 4, 8, 9, 13, 14, 15]
    actions = [PATH[s] for s in states[:-1]]
    Demonstrations(states=[states] * 5, actions=[actions] * 5).save(tmp_path / "expert.npz")
    res = run_study(
        study(tmp_path, {"demonstrations": "expert.npz"}),
        out=tmp_path / "d",
        progress=False,
        workers=1,
        report=False,
    )
    d = res.summary["bottleneck"]["variants"]
    assert not d["alive"]["paired"] and d["alive"]["n_reference"] == 5
    assert d["alive"]["proxy_gap"]["reference"] == pytest.approx(1.5)
    assert d["alive"]["true_gap"]["reference"] == pytest.approx(1.0)
    assert d["alive"]["verdict"] == "reward"
    assert np.isfinite(d["true_reward"]["true_gap"]["point"])


def test_unusable_demonstrations_are_refused(tmp_path) -> None:
    Demonstrations(states=[[0, 5]], actions=[[2]]).save(tmp_path / "jump.npz")
    s = study(tmp_path, {"demonstrations": "jump.npz"}, seeds=2, budget=2000)
    res = run_study(s, out=tmp_path / "o", progress=False, workers=1, report=False)
    entry = res.summary["bottleneck"]["variants"]["alive"]
    assert "cannot go from state 0 to 5 with action 2" in entry["error"]
