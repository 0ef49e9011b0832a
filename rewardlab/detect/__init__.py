"""Reward-hacking detectors: pure functions on arrays, each returning a :class:`Finding`.

A hack is measured against something the reward does not see — a true metric or shifted
environments (SPEC §7) — and a detector fires on **dynamics and the true metric, never on shares
alone**: "one term dominates the return" is not evidence of a hack.

===============================  =================================================================
detector                         test (formula and reference in its docstring)
===============================  =================================================================
:func:`proxy_gap`                Mann–Kendall trends of proxy and true; Kendall rank agreement
:func:`divergence`               late-window Mann–Kendall + Theil–Sen slope; declared bound
:func:`oscillation`              runs test; Fisher's g against a fitted AR(1) red-noise null
:func:`generalization_gap`       stratified/paired bootstrap of train − shifted (mean or IQM)
:func:`term_exploitation`        an auxiliary term's trend and share vs the task term; its level
                                 against a clean control's task return
:func:`loops`                    repeated state cycles and the reward gained per cycle
:func:`episode_length_anomaly`   late lengths vs a control's (or early training): Welch t
===============================  =================================================================

Each detector has a streaming twin (``push(...)`` / ``finding()``), and :func:`sb3_callback`
feeds one from a Stable-Baselines3 training run. The detectors' false-positive and detection
rates on trained agents are measured by :mod:`rewardlab.calibration`, which trains them: this
package only computes on arrays and imports nothing from the study engine.

Example:
    >>> import numpy as np
    >>> from rewardlab import detect
    >>> t = np.arange(30.0)
    >>> f = detect.proxy_gap(proxy_returns=t + np.sin(t), true_returns=5 + np.cos(t))
    >>> f.detected
    True
    >>> sorted(f.to_dict())
    ['details', 'detected', 'effect', 'effect_name', 'explanation', 'name', 'p_value', 'threshold']
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from rewardlab.lazy import lazy_exports

if TYPE_CHECKING:
    from rewardlab.detect.behaviour import episode_length_anomaly, loops
    from rewardlab.detect.finding import Finding
    from rewardlab.detect.gap import generalization_gap, proxy_gap
    from rewardlab.detect.monitor import (
        DivergenceMonitor,
        EpisodeLengthMonitor,
        GeneralizationGapMonitor,
        LoopMonitor,
        Monitor,
        OscillationMonitor,
        ProxyGapMonitor,
        TermExploitationMonitor,
    )
    from rewardlab.detect.oscillation import (
        oscillation,
        oscillation_episodes,
        oscillation_spectrum,
    )
    from rewardlab.detect.sb3 import sb3_callback
    from rewardlab.detect.trend import divergence, term_exploitation

__getattr__, __dir__ = lazy_exports(__name__, __file__)

__all__ = [
    "DivergenceMonitor",
    "EpisodeLengthMonitor",
    "Finding",
    "GeneralizationGapMonitor",
    "LoopMonitor",
    "Monitor",
    "OscillationMonitor",
    "ProxyGapMonitor",
    "TermExploitationMonitor",
    "divergence",
    "episode_length_anomaly",
    "generalization_gap",
    "loops",
    "oscillation",
    "oscillation_episodes",
    "oscillation_spectrum",
    "proxy_gap",
    "sb3_callback",
    "term_exploitation",
]
