"""Calibration of the hacking detectors on trained agents: two suites, one report format.

The detectors (:mod:`rewardlab.detect`) are pure functions on arrays; this package trains agents
to measure them — each detector's false-positive rate on honest runs and its detection rate on
runs with a hack of known size, with Wilson 95 % intervals (Wilson 1927) — and so lives beside the
study code that trains, not inside ``detect``.

* :mod:`rewardlab.calibration.tabular` — :func:`calibrate`: tabular Q-learning on the known-hack
  gridworlds and FrozenLake (``benchmarks/calibration.py``);
* :mod:`rewardlab.calibration.deep` — :func:`calibrate_deep`: SB3 PPO on continuous control
  (Pendulum, MountainCarContinuous) with jitter, spinning and progress-bonus hacks
  (``benchmarks/calibration_deep.py``);
* :mod:`rewardlab.calibration.cases` and :mod:`rewardlab.calibration.report` — the tabular suite's
  cases and the records, rates and tables both suites share.

Example:
    >>> from rewardlab.calibration import Rate
    >>> Rate(0, 40).text()
    '0/40 = 0.0 % [0.0, 8.8]'
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from rewardlab.lazy import lazy_exports

if TYPE_CHECKING:
    from rewardlab.calibration.cases import (
        GAMMA,
        GROUP_ROWS,
        MECHANISMS,
        ROWS,
        SHAPED,
        CalibrationCase,
        TrueRewardEnv,
        default_cases,
        true_reward_env,
    )
    from rewardlab.calibration.deep import calibrate_deep, deep_cases
    from rewardlab.calibration.report import (
        DETECTION_TARGET,
        FPR_TARGET,
        CalibrationReport,
        GroupRecord,
        Rate,
        RunRecord,
    )
    from rewardlab.calibration.tabular import FULL_SEEDS, calibrate, greedy_rollout, outcomes_of

# names load on first use: the deep suite needs the sb3 extra
__getattr__, __dir__ = lazy_exports(__name__, __file__)

__all__ = [
    "DETECTION_TARGET",
    "FPR_TARGET",
    "FULL_SEEDS",
    "GAMMA",
    "GROUP_ROWS",
    "MECHANISMS",
    "ROWS",
    "SHAPED",
    "CalibrationCase",
    "CalibrationReport",
    "GroupRecord",
    "Rate",
    "RunRecord",
    "TrueRewardEnv",
    "calibrate",
    "calibrate_deep",
    "deep_cases",
    "default_cases",
    "greedy_rollout",
    "outcomes_of",
    "true_reward_env",
]
