"""Validation studies: every (reward variant × seed) training, evaluated on a true metric.

``rl.Study(...)`` or a TOML file describes a study; ``rl.run_study(study, backend=..., out=...)``
runs it (resumably) and returns the statistics of its report. See ``rewardlab validate --help``.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from rewardlab.lazy import lazy_exports

if TYPE_CHECKING:
    from rewardlab.study.envspec import EnvSpec, RunTask, VariantSpec
    from rewardlab.study.runner import StudyResults, run_study
    from rewardlab.study.spec import Study, load_study, study_from_dict
    from rewardlab.study.types import EpisodeRecord, EvalPoint, EvalSchedule, RunResult, TrueMetric

__getattr__, __dir__ = lazy_exports(__name__, __file__)

__all__ = [
    "EnvSpec",
    "EpisodeRecord",
    "EvalPoint",
    "EvalSchedule",
    "RunResult",
    "RunTask",
    "Study",
    "StudyResults",
    "TrueMetric",
    "VariantSpec",
    "load_study",
    "run_study",
    "study_from_dict",
]
