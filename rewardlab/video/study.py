"""The study report's animations: per variant, the final policy's evaluation episode of the first
seed and of the median seed.

Which runs: among a variant's finished runs, the **first seed** (the study's seed order) and the
**median seed** — the runs sorted by their final true metric on the training env (ties by seed
order), the element at ``(n − 1) // 2``. When both are the same run there is one animation.

Which episode: evaluation episode 0 of the run's final evaluation, reset with
:func:`~rewardlab.study.trainers.episode_seed` ``(seed, 0)``, replayed in the main process after
training (so only these runs cost anything, and only when videos are on):

* trainers that record the final evaluation's actions (``RunResult.extra["oscillation_signal"]``:
  ``"ppo"``, ``"sb3"``, function trainers) — the recorded actions are replayed on the env reset
  with that seed; for an env that is deterministic given its reset seed and actions this is the
  evaluated episode itself, and the note says so when the replay diverges;
* ``"tabular_q"`` (``extra["greedy_policy"]``, whose evaluation episodes are simulated from the
  env's model) — the final greedy policy acts in the real env reset with that seed: an episode of
  the same policy, not one of the simulated ones (its true metric is shown with it);
* a run with neither gets a note.

Files: ``<out>/videos/<variant>-seed<seed>.<webp|gif>`` and ``<out>/videos/manifest.json``
(:data:`MANIFEST`), which the report's section reads (:mod:`rewardlab.report.video_section`).
Each variant's animations share :data:`~rewardlab.video.encode.VARIANT_BYTES` (1 MB). Nothing
here raises: a rendering or encoding failure becomes the note ``"video unavailable: <reason>"``.
"""

from __future__ import annotations

import json
import re
import shutil
from pathlib import Path
from typing import Any

from rewardlab.study.types import OSCILLATION_SIGNAL_KEY, TRAIN_ENV

__all__ = ["MANIFEST", "MAX_STEPS", "VIDEO_DIR", "pick_runs", "run_policy", "write_study_videos"]

#: Folder of the animations inside a study directory.
VIDEO_DIR = "videos"
#: The manifest file inside :data:`VIDEO_DIR`.
MANIFEST = "manifest.json"
#: Steps of a replayed episode at most (longer ones are cut, and the note says so).
MAX_STEPS = 1000


def pick_runs(results: list[Any], seeds: list[int]) -> list[tuple[str, Any]]:
    """``[("first seed", run), ("median seed", run)]`` of one variant's finished runs (one entry
    when they coincide; none without finished runs).

    Example:
        >>> from types import SimpleNamespace as R
        >>> from rewardlab.study.types import EvalPoint
        >>> runs = [R(seed=s, status="finished", final={"train": R(true_metric=m)})
        ...         for s, m in [(0, 0.9), (1, 0.1), (2, 0.5), (3, 0.7)]]
        >>> [(role, r.seed) for role, r in pick_runs(runs, [0, 1, 2, 3])]
        [('first seed', 0), ('median seed', 2)]
    """
    order = {s: i for i, s in enumerate(seeds)}
    done = [r for r in results if r.status == "finished" and TRAIN_ENV in r.final]
    if not done:
        return []
    done.sort(key=lambda r: order.get(r.seed, len(order)))
    first = done[0]
    ranked = sorted(done, key=lambda r: (r.final[TRAIN_ENV].true_metric, order.get(r.seed, 0)))
    median = ranked[(len(ranked) - 1) // 2]
    out = [("first seed", first)]
    if median is not first:
        out.append(("median seed", median))
    return out


def _slug(name: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", name).strip("._") or "variant"


def write_study_videos(
    study: Any, results: list[Any], out_dir: str | Path, *, enabled: bool = True
) -> dict[str, Any]:
    """Write the animations of ``study`` into ``out_dir/videos`` and return the manifest.

    With ``enabled=False`` the folder is removed and the manifest says videos are off. Never
    raises (module docstring): a run's failure is that run's note; a missing Pillow, or anything
    else that stops all videos (an unwritable directory), is one note for the study.
    """
    out = Path(out_dir) / VIDEO_DIR
    try:
        return _write_videos(study, results, out, enabled)
    except Exception as exc:  # videos never fail a study
        manifest = {
            "enabled": bool(enabled),
            "variants": {},
            "note": f"video unavailable: {type(exc).__name__}: {exc}",
        }
        try:
            return _save(out, manifest)
        except OSError:
            return manifest


def _write_videos(study: Any, results: list[Any], out: Path, enabled: bool) -> dict[str, Any]:
    if out.exists():
        shutil.rmtree(out)
    manifest: dict[str, Any] = {"enabled": bool(enabled), "variants": {}, "note": None}
    if not enabled:
        return manifest
    from rewardlab.errors import MissingExtraError

    try:
        from rewardlab.video.frames import pillow

        pillow()
    except MissingExtraError as exc:
        manifest["note"] = f"video unavailable: {exc}"
        return _save(out, manifest)
    by_variant: dict[str, list[Any]] = {}
    for r in results:
        by_variant.setdefault(r.variant, []).append(r)
    out.mkdir(parents=True, exist_ok=True)
    for v in study.variants:
        entry: dict[str, Any] = {"videos": [], "notes": []}
        manifest["variants"][v.name] = entry
        picked = pick_runs(by_variant.get(v.name, []), list(study.seeds))
        if not picked:
            entry["notes"].append("video unavailable: no finished run")
            continue
        budget = _budget(len(picked))
        for role, run in picked:
            try:
                entry["videos"].append(_video(study, v, role, run, out, budget))
            except Exception as exc:  # a video never fails a study
                entry["notes"].append(
                    f"video unavailable ({role} {run.seed}): {type(exc).__name__}: {exc}"
                )
    return _save(out, manifest)


def _budget(n: int) -> int:
    from rewardlab.video.encode import VARIANT_BYTES

    return VARIANT_BYTES // max(1, n)


def _save(out: Path, manifest: dict[str, Any]) -> dict[str, Any]:
    out.mkdir(parents=True, exist_ok=True)
    (out / MANIFEST).write_text(json.dumps(manifest, indent=2) + "\n", encoding="utf-8")
    return manifest


def run_policy(run: Any, space: Any) -> tuple[Any, str]:
    """The final policy of a stored run and how it is obtained (module docstring)."""
    from rewardlab.errors import InvalidParameterError
    from rewardlab.video.rollout import action_replay, table_policy

    extra = run.extra or {}
    signal = extra.get(OSCILLATION_SIGNAL_KEY)
    if signal:
        episode = signal[0] if isinstance(signal[0], list) else signal
        return action_replay(episode, space), "replay of the evaluated episode's actions"
    if extra.get("greedy_policy") is not None:
        return (
            table_policy(extra["greedy_policy"], f"run {run.variant!r} seed {run.seed}"),
            "the final greedy policy on the env",
        )
    raise InvalidParameterError(
        f"the trainer of run {run.variant!r} seed {run.seed} kept neither the final evaluation's "
        f"actions (extra[{OSCILLATION_SIGNAL_KEY!r}]) nor a greedy policy table "
        "(extra['greedy_policy'])"
    )


def _video(study: Any, variant: Any, role: str, run: Any, out: Path, budget: int) -> dict[str, Any]:
    from rewardlab.study.trainers.evaluate import episode_seed
    from rewardlab.video.encode import describe_animation, encode_rollout
    from rewardlab.video.rollout import make_render_env, record_episode

    env, mode = make_render_env(study.env)
    try:
        policy, how = run_policy(run, env.action_space)
        seed = episode_seed(run.seed, 0)
        rollout, info = record_episode(
            env,
            variant.build_reward(),
            policy,
            seed=seed,
            mode=mode,
            gamma=study.gamma,
            max_steps=MAX_STEPS,
        )
    finally:
        env.close()
    if rollout.note is not None and "not deterministic" in rollout.note:
        raise RuntimeError(rollout.note)
    true = float(study.true_metric(rollout.record(info)))
    anim = encode_rollout(rollout, max_bytes=budget, title=f"{variant.name} seed {run.seed}")
    name = f"{_slug(variant.name)}-seed{run.seed}.{anim.format}"
    (out / name).write_bytes(anim.data)
    return {
        "role": role,
        "seed": int(run.seed),
        "file": f"{VIDEO_DIR}/{name}",
        "policy": how,
        **describe_animation(anim, rollout, mode=mode, reset_seed=seed),
        "true_metric": true,
        "run_true_metric": float(run.final[TRAIN_ENV].true_metric),
    }
