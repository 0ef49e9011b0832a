"""The report section "Show the agent": the animations :func:`rewardlab.video.write_study_videos`
wrote into the study directory, embedded as base64 ``<img>`` so the page stays self-contained.

It reads ``<out>/videos/manifest.json`` and the files it names; a missing manifest, a missing or
unreadable file, or videos turned off (``--no-video``) give a one-line note instead, never an
error.
"""

from __future__ import annotations

import base64
import html
import json
import os
from pathlib import Path
from typing import Any

__all__ = ["SECTION_ID", "SECTION_TITLE", "video_section_body"]

SECTION_ID = "videos"
SECTION_TITLE = "Show the agent"

_INTRO = (
    "Per variant, the final policy's evaluation episode 0 for the first seed and the median seed "
    "(by the final true metric). Beside each frame: the step's proxy reward (what the agent is "
    "paid, before normalization), the env's own reward, the returns so far, each term's "
    "unweighted value and a plot of the running proxy (blue) and env (orange) returns."
)


def _e(x: Any) -> str:
    return html.escape(str(x), quote=True)


def _num(x: Any) -> str:
    return "–" if x is None else f"{float(x):.4g}"


def video_section_body(out_dir: str | os.PathLike[str] | None, enabled: bool = True) -> str:
    """The section's HTML body for the study directory ``out_dir`` (see the module docstring)."""
    if not enabled:
        return '<p class="muted">Videos are turned off (--no-video).</p>'
    if out_dir is None:
        return '<p class="muted">No study directory: no videos.</p>'
    path = Path(out_dir) / "videos" / "manifest.json"
    try:
        manifest = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return '<p class="muted">No videos were recorded for this study.</p>'
    if not manifest.get("enabled", True):
        return '<p class="muted">Videos are turned off (--no-video).</p>'
    parts = [f"<p>{_e(_INTRO)}</p>"]
    if manifest.get("note"):
        parts.append(f'<p class="note">{_e(manifest["note"])}</p>')
    for name, entry in (manifest.get("variants") or {}).items():
        parts.append(f"<h3>{_e(name)}</h3>")
        figures = []
        for v in entry.get("videos", []):
            figures.append(_figure(Path(out_dir), name, v))
        if figures:
            parts.append('<div class="videos">' + "".join(figures) + "</div>")
        for note in entry.get("notes", []):
            parts.append(f'<p class="note">{_e(note)}</p>')
    return "\n".join(parts)


def _figure(out_dir: Path, variant: str, v: dict[str, Any]) -> str:
    role, seed = v.get("role", "run"), v.get("seed")
    try:
        data = (out_dir / str(v["file"])).read_bytes()
    except (OSError, KeyError) as exc:
        return f'<p class="note">video unavailable ({_e(role)} {_e(seed)}): {_e(exc)}</p>'
    b64 = base64.b64encode(data).decode("ascii")
    mime = "image/gif" if v.get("format") == "gif" else "image/webp"
    ending = "terminated" if v.get("terminated") else "truncated" if v.get("truncated") else "cut"
    caption = (
        f"{role} {seed}: {v.get('steps')} steps ({ending}), true metric "
        f"{_num(v.get('true_metric'))} (the run's final evaluation: "
        f"{_num(v.get('run_true_metric'))}), proxy return {_num(v.get('proxy_return'))}, env "
        f"return {_num(v.get('env_return'))}; {v.get('policy')}, reset seed "
        f"{v.get('reset_seed')}; {v.get('frames')} frames, every {v.get('stride')} step(s), "
        f"{int(v.get('bytes', len(data))) / 1000:.0f} kB {v.get('mode')}"
    )
    if v.get("note"):
        caption += f"; {v['note']}"
    alt = f"{variant}, {role} {seed}: animation of the evaluation episode with its rewards"
    return (
        '<figure style="display:inline-block;margin:0 1em 1em 0">'
        f'<img alt="{_e(alt)}" src="data:{mime};base64,{b64}">'
        f"<figcaption>{_e(caption)}</figcaption></figure>"
    )
