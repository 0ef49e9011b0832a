"""rewardlab: design, shape, normalize, verify and validate reward functions for RL.

The public API is the explicit list in ``__all__``; everything else is an implementation detail.
Optional heavy parts (Stable-Baselines3, Ray, matplotlib) are imported only when used.
"""

from __future__ import annotations

__version__ = "0.1.0"

__all__: list[str] = ["__version__"]

# --- core: terms, shaping, composition, wrappers, linter, config ---
from rewardlab import errors, shaping, templates, terms, wrappers
from rewardlab.config import load_reward, reward_from_dict
from rewardlab.lint import LintFinding, LintReport, lint
from rewardlab.pipeline import RewardPipeline
from rewardlab.reward import Reward
from rewardlab.shaping import (
    NegativeDistance,
    PotentialShaping,
    TablePotential,
    TimePotential,
)
from rewardlab.transition import Transition
from rewardlab.wrappers import PreviousActionObservation, wrap

__all__ += [
    "LintFinding",
    "LintReport",
    "NegativeDistance",
    "PotentialShaping",
    "PreviousActionObservation",
    "Reward",
    "RewardPipeline",
    "TablePotential",
    "TimePotential",
    "Transition",
    "errors",
    "lint",
    "load_reward",
    "reward_from_dict",
    "shaping",
    "templates",
    "terms",
    "wrap",
    "wrappers",
]

# --- normalization (rewardlab.normalize) ---
from rewardlab import normalize  # noqa: E402
from rewardlab.normalize import ReturnScaling, RewardZScore, RunningStats  # noqa: E402

__all__ += ["ReturnScaling", "RewardZScore", "RunningStats", "normalize"]

# --- tabular MDPs and verification (rewardlab.mdp, rewardlab.verify, rewardlab.epic) ---
from rewardlab import epic, mdp, verify  # noqa: E402
from rewardlab.epic import epic_distance  # noqa: E402

__all__ += ["epic", "epic_distance", "mdp", "verify"]

# --- detection and known-hack environments (rewardlab.detect, rewardlab.envs) ---
from rewardlab import detect, envs  # noqa: E402

envs.register_envs()  # BoatRace-v0, AbsentSupervisor-v0, TomatoWatering-v0, ProgressChain-v0

__all__ += ["detect", "envs"]

# --- diagnostics (rewardlab.diagnose) ---
from rewardlab.diagnose import Diagnosis, diagnose  # noqa: E402

__all__ += ["Diagnosis", "diagnose"]

# --- inverse RL (rewardlab.irl) ---
from rewardlab import irl  # noqa: E402

__all__ += ["irl"]

# --- validation studies (rewardlab.study, rewardlab.report) ---
from rewardlab import study  # noqa: E402
from rewardlab.study import Study, StudyResults, load_study, run_study  # noqa: E402

__all__ += ["Study", "StudyResults", "load_study", "run_study", "study"]
