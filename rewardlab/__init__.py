"""rewardlab: design, shape, normalize, verify and validate reward functions for RL.

The public API is the explicit list in ``__all__``; everything else is an implementation detail.
Every public name loads on first use (PEP 562, :mod:`rewardlab.lazy`): ``import rewardlab`` imports
Gymnasium and registers the known-hack envs, nothing else, so a script or ``rewardlab --help``
starts fast; scipy.stats, torch, Stable-Baselines3, Ray and matplotlib load only when used.

Public verbs are functions: ``rl.lint``, ``rl.diagnose``, ``rl.verify`` (shaping invariance),
``rl.epic_distance``, ``rl.run_study``, ``rl.wrap``; a capability's other tools are imported from
its package (``from rewardlab.diagnose import recommend``). ``rl.verify`` is the package
:mod:`rewardlab.verify`, callable as its verb, so ``rl.verify.invariance(...)`` and
``rl.verify.fit_potential(...)`` work as well.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from rewardlab.envs.registration import register_envs as _register_envs
from rewardlab.lazy import lazy_exports

__version__ = "0.1.0"

if TYPE_CHECKING:
    # The public names, one import each; they load on first use (rewardlab.lazy reads this block).
    from rewardlab import (
        bottleneck,
        detect,
        envs,
        epic,
        errors,
        irl,
        mdp,
        normalize,
        shaping,
        stats,
        study,
        templates,
        terms,
        verify,
        wrappers,
    )
    from rewardlab.config import load_reward, reward_from_dict
    from rewardlab.diagnose import Diagnosis, diagnose
    from rewardlab.epic import epic_distance
    from rewardlab.lint import LintFinding, LintReport, lint
    from rewardlab.normalize import ReturnScaling, RewardZScore, RunningStats
    from rewardlab.pipeline import RewardPipeline
    from rewardlab.reward import Reward
    from rewardlab.shaping import (
        LookAheadAdvice,
        NegativeDistance,
        PotentialShaping,
        TablePotential,
        TimePotential,
    )
    from rewardlab.study import Study, StudyResults, load_study, run_study
    from rewardlab.transition import Transition
    from rewardlab.wrappers import PreviousActionObservation, wrap

__getattr__, __dir__ = lazy_exports(__name__, __file__)

# BoatRace-v0, AbsentSupervisor-v0, TomatoWatering-v0, ProgressChain-v0 (string entry points)
_register_envs()

__all__ = [
    "Diagnosis",
    "LintFinding",
    "LintReport",
    "LookAheadAdvice",
    "NegativeDistance",
    "PotentialShaping",
    "PreviousActionObservation",
    "ReturnScaling",
    "Reward",
    "RewardPipeline",
    "RewardZScore",
    "RunningStats",
    "Study",
    "StudyResults",
    "TablePotential",
    "TimePotential",
    "Transition",
    "__version__",
    "bottleneck",
    "detect",
    "diagnose",
    "envs",
    "epic",
    "epic_distance",
    "errors",
    "irl",
    "lint",
    "load_reward",
    "load_study",
    "mdp",
    "normalize",
    "reward_from_dict",
    "run_study",
    "shaping",
    "stats",
    "study",
    "templates",
    "terms",
    "verify",
    "wrap",
    "wrappers",
]
