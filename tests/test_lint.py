"""The linter: each finding fires on the pipeline it describes, and only there."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import rewardlab as rl


def shaping(gamma=0.99):
    return rl.PotentialShaping(lambda o: -np.abs(o[..., 0]), gamma=gamma)


def codes(reward, **kwargs):
    return rl.lint(reward, **kwargs).codes


def test_clean_pipeline_has_no_findings():
    reward = rl.Reward({"task": rl.terms.EnvReward(), "shaping": shaping()})
    report = rl.lint(reward, learner_gamma=0.99, normalize=rl.ReturnScaling(0.99))
    assert list(report) == [] and str(report) == "rewardlab.lint: no findings"


def test_clip_after_shaping_including_the_normalizers_own_clip():
    reward = rl.Reward({"task": rl.terms.EnvReward(), "shaping": shaping()})
    report = rl.lint(reward, learner_gamma=0.99, clip=(-1.0, 1.0))
    assert report.codes == ["RL001"] and report[0].term == "shaping"
    assert "saturates" in report[0].message
    sb3 = rl.ReturnScaling(0.99, semantics="sb3")  # clips at ±10 like VecNormalize
    assert codes(reward, learner_gamma=0.99, normalize=sb3) == ["RL001"]
    assert codes(rl.Reward({"task": rl.terms.EnvReward()}), clip=(-1.0, 1.0)) == []


def test_mean_subtracting_normalization_in_episodic_task():
    reward = rl.Reward({"task": rl.terms.EnvReward()})
    assert codes(reward, normalize=rl.RewardZScore()) == ["RL002"]
    assert codes(reward, normalize=rl.RewardZScore(), episodic=False) == []


def test_gamma_mismatches():
    reward = rl.Reward({"task": rl.terms.EnvReward(), "shaping": shaping(0.9)})
    report = rl.lint(reward, learner_gamma=0.99, normalize=rl.ReturnScaling(0.95))
    assert report.codes == ["RL003", "RL004"]
    assert report[0].severity == "error" and "gamma=0.9" in report[0].message
    assert "gamma=0.99" in report[0].fix
    assert codes(reward) == ["RL009"]  # learner gamma unknown


def test_non_markovian_and_progress_bonus_and_unbounded():
    reward = rl.Reward(
        {
            "smooth": rl.terms.ActionSmoothness(),
            "bonus": rl.terms.ProgressBonus(lambda o: np.abs(o[..., 0])),
            "forward": rl.terms.ForwardProgress(0),
        }
    )
    report = rl.lint(reward, learner_gamma=0.99)
    assert report.codes == ["RL006", "RL005", "RL008"]
    assert report[0].term == "bonus" and "PotentialShaping" in report[0].fix
    assert codes(reward, learner_gamma=0.99, obs_has_prev_action=True) == ["RL006", "RL008"]
    bounded = rl.Reward({"forward": rl.terms.ForwardProgress(0, max_speed=3.0)})
    assert codes(bounded) == []


def test_nonzero_terminal_table_potential_is_reported():
    pot = rl.TablePotential([0.0, -1.0, 5.0], terminal=[False, False, True])
    report = rl.lint(rl.Reward({"s": rl.PotentialShaping(pot, 0.9)}), learner_gamma=0.9)
    assert report.codes == ["RL007"] and "[2]" in report[0].message


def test_wrap_warns_once_naming_the_finding_unless_told_not_to():
    reward = rl.Reward({"bonus": rl.terms.ProgressBonus(lambda o: np.abs(o[..., 0]))})
    with pytest.warns(rl.errors.LintWarning, match="RL006") as caught:
        rl.wrap(gym.make("CartPole-v1"), reward, learner_gamma=0.99)
    assert len(caught) == 1
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        rl.wrap(gym.make("CartPole-v1"), reward, learner_gamma=0.99, lint=False)


def test_report_serializes():
    reward = rl.Reward({"shaping": shaping(0.9)})
    d = rl.lint(reward, learner_gamma=0.99).to_dict()
    assert d[0]["code"] == "RL003" and set(d[0]) == {"code", "severity", "term", "message", "fix"}
