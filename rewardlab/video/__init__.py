"""Show the agent: animations of an episode with the rewards it was paid drawn beside it.

- :func:`record_episode` — one episode of a policy through ``rl.wrap``, a frame per step
  (``rgb_array`` images or ``ansi`` text) and every step's proxy reward, env reward and term values;
- :func:`encode_rollout` — the episode as an animated WebP (GIF without WebP support) with a side
  panel per frame, under a byte budget (the size rule in :mod:`rewardlab.video.encode`);
- :func:`write_study_videos` — the study report's animations: per variant, the first seed's and
  the median seed's final evaluation episode;
- ``rewardlab rollout`` (:mod:`rewardlab.video.cli`) — the same animation for a saved or a user
  policy.

Needs the ``video`` extra (Pillow), imported only when a frame is drawn.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from rewardlab.lazy import lazy_exports

if TYPE_CHECKING:
    from rewardlab.video.encode import Animation, encode_rollout
    from rewardlab.video.rollout import (
        Rollout,
        action_replay,
        make_render_env,
        record_episode,
        table_policy,
    )
    from rewardlab.video.study import write_study_videos

__getattr__, __dir__ = lazy_exports(__name__, __file__)

__all__ = [
    "Animation",
    "Rollout",
    "action_replay",
    "encode_rollout",
    "make_render_env",
    "record_episode",
    "table_policy",
    "write_study_videos",
]
