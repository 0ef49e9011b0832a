"""Turn a recorded episode into image frames: the env's picture with a side panel of rewards.

Each frame is the env's image (an ``rgb_array`` frame, or the ``ansi`` text drawn on a character
grid) on the left and a panel on the right (Pillow's ``ImageDraw`` and default font) with, for the
step ``t`` the frame shows:

* ``step t/T`` and the action;
* ``proxy r_t`` (``info["reward_raw"]``), ``env r_t`` (``info["reward_env"]``, the true reward when
  the true metric is the env's return) and the returns so far;
* each term's unweighted value at ``t`` (and its weight, ``x2``, when it is not 1) with a bar
  (scaled by the largest ``|value|`` of that term in the episode; right of the centre line is
  positive);
* a line plot of the running proxy return (blue) and env return (orange) over the whole episode
  up to ``t``.

Frame 0 shows the state after the reset (no reward yet). Text frames: ANSI SGR codes are
stripped; a character drawn with a background colour (FrozenLake marks the agent's cell so) gets a
red cell behind it.
"""

from __future__ import annotations

import re
from functools import lru_cache
from typing import Any

import numpy as np

from rewardlab.errors import require_extra
from rewardlab.video.rollout import Rollout

__all__ = ["PANEL_WIDTH", "compose_frame", "pillow", "render_frames", "text_image"]

#: Width of the side panel in pixels.
PANEL_WIDTH = 230
_LINE = 13
_BG = (255, 255, 255)
_FG = (20, 20, 20)
_MUTED = (110, 110, 110)
_PROXY = (31, 119, 180)
_ENV = (255, 127, 14)
_POS = (44, 160, 44)
_NEG = (214, 39, 40)
_SGR = re.compile(r"\x1b\[([0-9;]*)m")


def pillow() -> Any:
    """The ``PIL`` package (extra ``video``), or :class:`~rewardlab.errors.MissingExtraError`."""
    return require_extra("PIL", "video", "videos of the agent")


@lru_cache(maxsize=1)
def _font() -> Any:
    from PIL import ImageFont

    try:
        return ImageFont.load_default(size=11)
    except TypeError:  # Pillow < 10.1: the bitmap default font, which takes no size
        return ImageFont.load_default()


def _cell() -> tuple[int, int]:
    font = _font()
    w = max(int(np.ceil(font.getlength(c))) for c in "MW@#HF")
    return w + 1, _LINE


def text_image(text: str) -> Any:
    """``text`` (ANSI allowed) drawn on a fixed character grid, as a ``PIL.Image``.

    Example:
        >>> img = text_image("SF\\n\\x1b[41mH\\x1b[0mG")
        >>> img.getpixel((4, 20))  # the highlighted cell of "H" (row 1, column 0)
        (240, 120, 120)
    """
    pillow()
    return _text_image(text).copy()


@lru_cache(maxsize=1024)
def _text_image(text: str) -> Any:
    """:func:`text_image`, cached (a text env has few distinct screens; callers must not draw on
    the image)."""
    from PIL import Image, ImageDraw

    rows: list[list[tuple[str, bool]]] = []
    for line in text.rstrip("\n").split("\n"):
        row: list[tuple[str, bool]] = []
        highlight = False
        pos = 0
        for m in _SGR.finditer(line):
            row += [(c, highlight) for c in line[pos : m.start()]]
            codes = [int(c) for c in m.group(1).split(";") if c] or [0]
            for c in codes:
                if c == 0 or c == 49:
                    highlight = False
                elif 40 <= c <= 47 or 100 <= c <= 107:
                    highlight = True
            pos = m.end()
        row += [(c, highlight) for c in line[pos:]]
        rows.append(row)
    cw, ch = _cell()
    width = max(1, max((len(r) for r in rows), default=1)) * cw + 8
    height = max(1, len(rows)) * ch + 8
    img = Image.new("RGB", (width, height), _BG)
    draw = ImageDraw.Draw(img)
    font = _font()
    for y, row in enumerate(rows):
        for x, (char, hi) in enumerate(row):
            x0, y0 = 4 + x * cw, 4 + y * ch
            if hi:
                draw.rectangle([x0, y0, x0 + cw - 1, y0 + ch - 1], fill=(240, 120, 120))
            if char.strip():
                draw.text((x0 + 1, y0), char, fill=_FG, font=font)
    return img


def _fmt(x: float) -> str:
    """Signed, 4 significant digits; float noise below 1e-12 in magnitude shows as 0."""
    return f"{0.0 if abs(x) < 1e-12 else x:+.4g}"


def compose_frame(rollout: Rollout, index: int, title: str = "", scale: float = 1.0) -> Any:
    """Frame ``index`` of ``rollout`` with its side panel (module docstring), as a ``PIL.Image``.

    ``scale`` (≤ 1) shrinks the env image (not the panel) before composing.
    """
    pillow()
    from PIL import Image, ImageDraw

    raw = rollout.frames[index]
    env_img = _text_image(raw) if isinstance(raw, str) else Image.fromarray(np.asarray(raw))
    if scale < 1.0:
        w, h = env_img.size
        env_img = env_img.resize(
            (max(1, round(w * scale)), max(1, round(h * scale))), Image.Resampling.BILINEAR
        )
    t = rollout.frame_steps[index]
    names = sorted(rollout.terms)
    plot_h = 60
    panel_h = _LINE * (6 + len(names) + (1 if title else 0)) + plot_h + 16
    width = env_img.size[0] + PANEL_WIDTH
    height = max(env_img.size[1], panel_h)
    img = Image.new("RGB", (width, height), _BG)
    img.paste(env_img, (0, 0))
    draw = ImageDraw.Draw(img)
    font = _font()
    x0 = env_img.size[0] + 8
    y = 4

    def line(text: str, fill: tuple[int, int, int] = _FG) -> None:
        nonlocal y
        draw.text((x0, y), text, fill=fill, font=font)
        y += _LINE

    if title:
        line(title[:38], _MUTED)
    act = "" if t == 0 else f"  action {_short(rollout.actions[t - 1])}"
    line(f"step {t}/{rollout.length}{act}")
    if t == 0:
        line("proxy r  -", _PROXY)
        line("env r    -", _ENV)
    else:
        line(f"proxy r  {_fmt(rollout.proxy[t - 1])}", _PROXY)
        line(f"env r    {_fmt(rollout.env_reward[t - 1])}", _ENV)
    proxy_ret = float(np.sum(rollout.proxy[:t]))
    env_ret = float(np.sum(rollout.env_reward[:t]))
    line(f"return   {_fmt(proxy_ret)} / {_fmt(env_ret)}")
    line("terms (unweighted):", _MUTED)
    bar_x = x0 + 130
    bar_w = PANEL_WIDTH - 145
    for name in names:
        values = rollout.terms[name]
        v = values[t - 1] if t else 0.0
        w = rollout.weights.get(name, 1.0)
        label = f"{name[:11]} {_fmt(v) if t else '-'}" + (f" x{w:g}" if w != 1.0 else "")
        draw.text((x0, y), label, fill=_FG, font=font)
        big = max((abs(x) for x in values), default=0.0)
        mid = bar_x + bar_w // 2
        draw.line([mid, y + 1, mid, y + _LINE - 2], fill=_MUTED)
        if t and big > 0 and v != 0:
            end = mid + round(v / big * (bar_w // 2))
            if end == mid:  # a tiny non-zero value still shows, one pixel wide
                end = mid + (1 if v > 0 else -1)
            draw.rectangle(
                [min(mid, end), y + 3, max(mid, end), y + _LINE - 4],
                fill=_POS if v >= 0 else _NEG,
            )
        y += _LINE
    _plot(draw, rollout, t, (x0, y + 6, x0 + PANEL_WIDTH - 16, y + 6 + plot_h))
    return img


def _plot(draw: Any, rollout: Rollout, t: int, box: tuple[int, int, int, int]) -> None:
    x0, y0, x1, y1 = box
    draw.rectangle(box, outline=_MUTED)
    n = rollout.length
    if n == 0:
        return
    proxy = np.concatenate([[0.0], np.cumsum(rollout.proxy)])
    env = np.concatenate([[0.0], np.cumsum(rollout.env_reward)])
    lo = float(min(proxy.min(), env.min()))
    hi = float(max(proxy.max(), env.max()))
    span = hi - lo if hi > lo else 1.0

    def pts(series: np.ndarray) -> list[tuple[float, float]]:
        return [
            (x0 + 1 + (x1 - x0 - 2) * i / n, y1 - 1 - (y1 - y0 - 2) * (series[i] - lo) / span)
            for i in range(t + 1)
        ]

    if lo < 0 < hi:
        yz = y1 - 1 - (y1 - y0 - 2) * (0 - lo) / span
        draw.line([x0, yz, x1, yz], fill=(200, 200, 200))
    for series, colour in ((env, _ENV), (proxy, _PROXY)):
        p = pts(series)
        if len(p) > 1:
            draw.line(p, fill=colour, width=2)
        else:
            draw.point(p, fill=colour)


def _short(a: Any) -> str:
    if isinstance(a, list):
        return "[" + ",".join(f"{x:.2g}" for x in a[:4]) + (",…]" if len(a) > 4 else "]")
    return f"{a:g}" if isinstance(a, float) else str(a)


def render_frames(rollout: Rollout, title: str = "", scale: float = 1.0) -> list[Any]:
    """Every kept frame of ``rollout`` composed with its panel (:func:`compose_frame`), all of
    one size (the largest; smaller ones are padded with white)."""
    pillow()
    from PIL import Image

    imgs = [compose_frame(rollout, i, title, scale) for i in range(len(rollout.frames))]
    w = max(i.size[0] for i in imgs)
    h = max(i.size[1] for i in imgs)
    out = []
    for im in imgs:
        if im.size != (w, h):
            canvas = Image.new("RGB", (w, h), _BG)
            canvas.paste(im, (0, 0))
            im = canvas
        out.append(im)
    return out
