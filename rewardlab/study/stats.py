"""Moved to :mod:`rewardlab.stats` (one statistics module for the whole package); re-exported here.

Example:
    >>> from rewardlab.study import stats as study_stats
    >>> import rewardlab.stats
    >>> study_stats.iqm is rewardlab.stats.iqm
    True
"""

from rewardlab.stats.multiseed import *  # noqa: F403
from rewardlab.stats.multiseed import __all__ as __all__
