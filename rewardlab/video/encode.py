"""Encode a recorded episode as an animated WebP (GIF where Pillow lacks WebP), size bounded.

The size rule, applied to each animation with a byte budget ``max_bytes``:

1. the rollout already holds at most ``2 · MAX_FRAMES`` frames (:mod:`rewardlab.video.rollout`);
   frames are taken every ``k``-th step, ``k`` the smallest power of two that leaves at most
   :data:`~rewardlab.video.rollout.MAX_FRAMES` frames, and the last frame is always kept;
2. the env image's longer side is at most :data:`~rewardlab.video.rollout.MAX_SIDE` pixels (scaled
   at capture, never enlarged); the panel is :data:`~rewardlab.video.frames.PANEL_WIDTH` wide;
3. each frame shows for :data:`FRAME_MS` ms, the last one for 1.5 s; lossy WebP at quality 60
   (GIF: an adaptive 64-colour palette);
4. while the result exceeds ``max_bytes``: first shrink the env image to 0.7× and 0.5×, then
   double the frame skip (up to two times); if it is still too large, no animation is written
   and the caller gets :class:`~rewardlab.errors.RewardlabError` saying by how much.

A study gives each variant 1 MB (:data:`VARIANT_BYTES`), split evenly between its animations.
"""

from __future__ import annotations

import io
from dataclasses import dataclass
from typing import Any

from rewardlab.errors import InvalidParameterError, RewardlabError
from rewardlab.video.frames import pillow, render_frames
from rewardlab.video.rollout import MAX_FRAMES, Rollout

__all__ = [
    "FRAME_MS",
    "VARIANT_BYTES",
    "Animation",
    "describe_animation",
    "encode_rollout",
    "video_format",
]

#: Display time of one frame, in milliseconds.
FRAME_MS = 100
#: A study's byte budget per variant (all its animations together).
VARIANT_BYTES = 1_000_000


@dataclass(frozen=True)
class Animation:
    """An encoded animation.

    Attributes:
        data: the file's bytes.
        format: ``"webp"`` or ``"gif"``.
        frames: frames in the animation.
        stride: every ``stride``-th step is shown.
        scale: the factor applied to the env image on top of the capture scaling.
        size: ``(width, height)`` in pixels.
    """

    data: bytes
    format: str
    frames: int
    stride: int
    scale: float
    size: tuple[int, int]

    @property
    def mime(self) -> str:
        """The MIME type (``image/webp`` or ``image/gif``)."""
        return f"image/{self.format}"


def describe_animation(anim: Animation, rollout: Rollout, *, mode: str, reset_seed: int) -> dict:
    """The JSON-ready numbers of an encoded episode: what ``rewardlab rollout --json`` prints and
    each entry of a study's ``videos/manifest.json`` holds (callers add their own keys)."""
    return {
        "format": anim.format,
        "bytes": len(anim.data),
        "frames": anim.frames,
        "stride": anim.stride,
        "scale": anim.scale,
        "size": list(anim.size),
        "mode": mode,
        "reset_seed": int(reset_seed),
        "steps": rollout.length,
        "terminated": rollout.terminated,
        "truncated": rollout.truncated,
        "proxy_return": rollout.proxy_return,
        "env_return": rollout.env_return,
        "term_returns": {k: float(sum(v)) for k, v in rollout.terms.items()},
        "note": rollout.note,
    }


def video_format(requested: str | None = None) -> str:
    """``requested`` (``"webp"``/``"gif"``) checked against what Pillow can write, or the
    default: WebP when Pillow was built with it, else GIF.

    Example:
        >>> video_format("gif")
        'gif'
    """
    pillow()
    from PIL import features

    if requested is None:
        return "webp" if features.check("webp") else "gif"
    if requested not in ("webp", "gif"):
        raise InvalidParameterError(f"video format {requested!r}: expected 'webp' or 'gif'.")
    if requested == "webp" and not features.check("webp"):
        raise InvalidParameterError(
            "this Pillow was built without WebP support; write a .gif instead."
        )
    return requested


def _select(rollout: Rollout, max_frames: int) -> tuple[Rollout, int]:
    """``rollout`` with frames every ``k``-th step (``k`` a power of two ≥ its own stride) so at
    most ``max_frames`` remain, the last frame kept."""
    k = rollout.stride
    steps = rollout.frame_steps
    while True:
        keep = [i for i, s in enumerate(steps) if s % k == 0]
        if keep[-1] != len(steps) - 1:
            keep.append(len(steps) - 1)
        if len(keep) <= max_frames:
            break
        k *= 2
    sub = Rollout(**{**rollout.__dict__})
    sub.frames = [rollout.frames[i] for i in keep]
    sub.frame_steps = [steps[i] for i in keep]
    sub.stride = k
    return sub, k


def _encode(frames: list[Any], fmt: str) -> bytes:
    buf = io.BytesIO()
    durations = [FRAME_MS] * (len(frames) - 1) + [1500]
    if fmt == "webp":
        frames[0].save(
            buf,
            format="WEBP",
            save_all=True,
            append_images=frames[1:],
            duration=durations,
            loop=0,
            quality=60,
            method=2,
        )
    else:
        from PIL import Image

        pal = [f.convert("P", palette=Image.Palette.ADAPTIVE, colors=64) for f in frames]
        pal[0].save(
            buf,
            format="GIF",
            save_all=True,
            append_images=pal[1:],
            duration=durations,
            loop=0,
            optimize=True,
            disposal=1,
        )
    return buf.getvalue()


def encode_rollout(
    rollout: Rollout,
    *,
    max_bytes: int = VARIANT_BYTES,
    fmt: str | None = None,
    title: str = "",
    max_frames: int = MAX_FRAMES,
) -> Animation:
    """Encode ``rollout`` under the size rule of the module docstring."""
    if not rollout.frames:
        raise InvalidParameterError("encode_rollout: the rollout holds no frames.")
    if isinstance(max_bytes, bool) or not isinstance(max_bytes, int) or max_bytes < 1:
        raise InvalidParameterError(f"max_bytes must be a positive int, got {max_bytes!r}.")
    fmt = video_format(fmt)
    base = _select(rollout, max_frames)[0]
    tries = [(1.0, 1), (0.7, 1), (0.5, 1), (0.5, 2), (0.5, 4)]
    sizes = []
    for scale, extra in tries:
        sub = base if extra == 1 else _select(base, max(2, -(-len(base.frames) // extra)))[0]
        frames = render_frames(sub, title, scale)
        data = _encode(frames, fmt)
        sizes.append(len(data))
        if len(data) <= max_bytes:
            return Animation(data, fmt, len(frames), sub.stride, scale, frames[0].size)
    raise RewardlabError(
        f"the animation stays above its budget of {max_bytes} bytes ({sizes[-1]} bytes after "
        f"shrinking to 0.5x and skipping frames; tried sizes {sizes})"
    )
