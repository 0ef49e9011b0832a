"""Run a study: every (variant × seed) training, resumable, then statistics and the report.

Before any work and before anything is written, :func:`run_study` checks ``out``
(:func:`check_out_dir`) and runs the preflight (:mod:`rewardlab.study.preflight`: rewards, envs,
the success signal, the trainer's hyperparameters), so a spec error raises
:class:`~rewardlab.errors.ConfigError` and trains nothing. It then takes the directory's writer
lock (:class:`~rewardlab.study.store.StoreLock`), opens (or creates) the study's store, skips the
runs already finished there,
dispatches the rest to a backend in work units, records each unit's runs the moment it returns
(one transaction per unit), and finally summarizes every recorded run into ``summary.json``,
``report.html`` and a terminal table. Interrupting it (Ctrl-C) stops cleanly: finished runs stay in
the store and the next invocation with the same ``out`` resumes from there. Failed runs (a trainer
raised) are recorded with their traceback and retried on resume. A store this invocation created
is removed again if the study fails before its first run is recorded (so the corrected spec runs
on the same ``out``). With nothing left to do and a store whose content
(:meth:`~rewardlab.study.store.Store.summary_digest`) is the one the report on disk was built
from, the summary is read back from ``summary.json`` instead of recomputed.
"""

from __future__ import annotations

import json
import math
import os
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TextIO

from rewardlab.errors import ConfigError
from rewardlab.jsonable import dumps
from rewardlab.study.backends import make_backend, pack_unit
from rewardlab.study.envspec import RunTask
from rewardlab.study.spec import Study
from rewardlab.study.store import (
    DB_NAME,
    DIGEST_NAME,
    Store,
    StoreLock,
    remove_store,
    versions,
)
from rewardlab.study.types import RunResult

__all__ = [
    "DIAGNOSE_EPISODES",
    "DIGEST_NAME",
    "StudyResults",
    "check_out_dir",
    "diagnose_variants",
    "run_study",
    "study_success",
    "summary_from_store",
    "verify_variants",
    "work_units",
]


@dataclass
class StudyResults:
    """What :func:`run_study` returns.

    Attributes:
        study: the study.
        results: every recorded run.
        summary: the statistics (the same dict as ``summary.json``).
        out: the study directory.
        report: path of ``report.html`` (None if not written).
        resumed: whether an existing store was resumed.
        ran: number of runs trained by this invocation.
    """

    study: Study
    results: list[RunResult]
    summary: dict[str, Any]
    out: Path
    report: Path | None
    resumed: bool
    ran: int

    def variant(self, name: str) -> dict[str, Any]:
        """The summary of one variant."""
        return dict(self.summary["variants"][name])


def work_units(
    tasks: Sequence[RunTask], batched: bool, across_variants: bool = False
) -> list[list[RunTask]]:
    """Split tasks into work units: one per run, or one per variant for batched trainers, or —
    for a batched trainer with ``batch_across_variants = True`` (``"ppo"``, whose runs share
    nothing but the env) — one unit of every pending run.

    Example:
        >>> from types import SimpleNamespace as NS
        >>> ts = [NS(variant=NS(name=v), seed=s) for v in "ab" for s in (0, 1)]
        >>> [len(u) for u in work_units(ts, False)], [len(u) for u in work_units(ts, True)]
        ([1, 1, 1, 1], [2, 2])
        >>> [len(u) for u in work_units(ts, True, across_variants=True)]
        [4]
    """
    if not batched:
        return [[t] for t in tasks]
    if across_variants:
        return [list(tasks)] if tasks else []
    units: dict[str, list[RunTask]] = {}
    for t in tasks:
        units.setdefault(t.variant.name, []).append(t)
    return list(units.values())


def run_study(
    study: Study,
    *,
    backend: str = "local",
    workers: int | None = None,
    out: str | Path = "rewardlab-study",
    force_new: bool = False,
    ray_address: str | None = None,
    progress: bool = True,
    report: bool = True,
    stream: TextIO | None = None,
    video: bool = True,
) -> StudyResults:
    """Run (or resume) ``study`` and write its report; see the module docstring.

    The study's ``"module:attr"`` references resolve with its ``base_dir`` searched first, for
    this call only (:func:`rewardlab.config.import_path`).

    Args:
        study: the study.
        backend: ``"local"`` (worker processes) or ``"ray"``.
        workers: parallel workers (default: CPU count).
        out: the study directory (holds ``study.sqlite``, ``summary.json``, ``report.html``).
        force_new: delete a store of a different study in ``out`` instead of refusing.
        ray_address: Ray cluster address (default ``RAY_ADDRESS`` or a local instance).
        progress: show a progress bar (runs done / total, ETA) on ``stream``.
        report: write ``summary.json`` and ``report.html`` at the end.
        stream: where progress goes (default ``sys.stderr``).
        video: with ``report``, record the animations of the report's "Show the agent" section
            (:func:`rewardlab.video.write_study_videos`; a failure there is a note, never an
            error); ``False`` (``--no-video``) records none.
    """
    from rewardlab.config import import_path

    with import_path(study.base_dir):
        return _run_study(
            study, backend, workers, out, force_new, ray_address, progress, report, stream, video
        )


def _run_study(
    study: Study,
    backend: str,
    workers: int | None,
    out: str | Path,
    force_new: bool,
    ray_address: str | None,
    progress: bool,
    report: bool,
    stream: TextIO | None,
    video: bool = True,
) -> StudyResults:
    from rewardlab.study.preflight import preflight_study, preflight_trainer
    from rewardlab.study.trainers import get_trainer

    out_dir = check_out_dir(out)
    trainer = get_trainer(study.trainer)
    db_exists = (out_dir / DB_NAME).exists() and not force_new
    # before any work and before touching the disk: envs, rewards, the true metric, and (for a
    # new study, whose runs are all pending) the trainer's hyperparameters
    preflight_study(study)
    if not db_exists:
        preflight_trainer(trainer, study.tasks(), study.source)
    created_dir = not out_dir.exists()
    lock = StoreLock.acquire(out_dir)
    store: Store | None = None
    created = False
    ran = 0
    try:
        store, resumed = Store.open_or_create(
            out_dir, study.to_dict(), study.spec_hash(), versions(), force_new=force_new
        )
        created = not resumed
        done = store.finished_keys()
        pending = [t for t in study.tasks() if (t.variant.name, t.seed) not in done]
        if resumed:
            preflight_trainer(trainer, pending, study.source)
        if study.verify and not store.has_meta("verify"):
            store.set_meta("verify", dumps(verify_variants(study)))
        if not store.has_meta("diagnose"):
            store.set_meta("diagnose", dumps(diagnose_variants(study)))
        total = len(study.variants) * len(study.seeds)
        units = work_units(
            pending,
            bool(getattr(trainer, "batched", False)),
            bool(getattr(trainer, "batch_across_variants", False)),
        )
        bar = _Progress(total, len(done), progress, stream or sys.stderr, study.budget)
        if units:
            engine = make_backend(backend, workers, ray_address)
            payloads = [pack_unit(u) for u in units]
            try:
                for unit_results in engine.run(payloads, on_progress=bar.run_steps):
                    results = [_checked(RunResult.from_dict(d)) for d in unit_results]
                    store.record(results)
                    ran += len(results)
                    bar.advance(results)
            except KeyboardInterrupt:
                engine.shutdown(kill=True)
                bar.close()
                print(
                    f"\ninterrupted: {len(store.finished_keys())}/{total} runs are finished and "
                    f"kept in {out_dir}; run the same command again to resume.",
                    file=stream or sys.stderr,
                )
                raise
            except BaseException:
                engine.shutdown(kill=True)
                raise
        bar.close()
        results = store.results()
        digest = store.summary_digest()
        summary = None
        if not ran and report and digest == _written_digest(out_dir) and _videos_as(out_dir, video):
            summary = _read_summary(out_dir)  # nothing changed: no statistics, no plots
        if summary is not None:
            report_path: Path | None = out_dir / "report.html"
        else:
            if getattr(study, "reference", None) is not None:  # rl.bottleneck's reference values
                from rewardlab.study.reference import evaluate_reference

                store.set_meta("reference", dumps(evaluate_reference(study, results)))
            summary = summary_from_store(store)
            report_path = None
            if report:
                from rewardlab.report import write_report
                from rewardlab.video.study import write_study_videos

                write_study_videos(study, results, out_dir, enabled=video)
                report_path = write_report(summary, out_dir, video=video)
                _write_digest(out_dir, digest)
    except BaseException:
        if store is not None and created and not store.count():
            store.close()
            store = None
            remove_store(out_dir, remove_dir=created_dir)  # failed before its first run
        raise
    finally:
        if store is not None:
            store.close()
        lock.release()
        if created_dir and out_dir.is_dir() and not any(out_dir.iterdir()):
            out_dir.rmdir()
    return StudyResults(study, results, summary, out_dir, report_path, resumed, ran)


def check_out_dir(out: str | Path) -> Path:
    """``out`` as a path, refused (a :class:`ConfigError` naming it) unless a study can write it.

    It must be a directory or not exist yet, and the directory (or its nearest existing parent)
    must be writable.
    """
    path = Path(out)
    if path.exists() and not path.is_dir():
        raise ConfigError(
            f"--out {str(path)!r} is a file, not a directory; give a directory for the study's "
            "store and report (it is created if missing)."
        )
    probe = path
    while not probe.exists():
        if probe.parent == probe:
            break
        probe = probe.parent
    if not probe.is_dir():
        raise ConfigError(
            f"--out {str(path)!r}: {str(probe)!r} is a file, so the directory cannot be created."
        )
    if not os.access(probe, os.W_OK | os.X_OK):
        raise ConfigError(
            f"--out {str(path)!r}: {str(probe)!r} is not writable by this user; choose a "
            "directory you can write."
        )
    return path


def _written_digest(out_dir: Path) -> str | None:
    try:
        if not (out_dir / "summary.json").is_file() or not (out_dir / "report.html").is_file():
            return None
        return (out_dir / DIGEST_NAME).read_text(encoding="utf-8").strip()
    except (OSError, UnicodeDecodeError):
        return None


def _videos_as(out_dir: Path, video: bool) -> bool:
    """Whether the videos in ``out_dir`` were made with ``video`` on/off as asked now."""
    from rewardlab.video.study import MANIFEST, VIDEO_DIR

    try:
        manifest = json.loads((out_dir / VIDEO_DIR / MANIFEST).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return not video
    return bool(manifest.get("enabled")) == video


def _write_digest(out_dir: Path, digest: str) -> None:
    (out_dir / DIGEST_NAME).write_text(digest + "\n", encoding="utf-8")


def _read_summary(out_dir: Path) -> dict[str, Any] | None:
    try:
        data = json.loads((out_dir / "summary.json").read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    return data if isinstance(data, dict) else None


def _checked(r: RunResult) -> RunResult:
    """``r``, or ``r`` as a failed run if an evaluation holds NaN or ±inf (named in the error).

    A non-finite number is a trainer's (or a reward's) bug; recording it as a failed run keeps
    the study going and the store's numeric columns meaningful.
    """
    if r.status != "finished":
        return r
    points = [(f"curve[{i}] (step {p.step})", p) for i, p in enumerate(r.curve)]
    points += [(f"final[{env!r}]", p) for env, p in r.final.items()]
    for where, p in points:
        values = {
            "true_metric": p.true_metric,
            "proxy_return": p.proxy_return,
            "env_return": p.env_return,
            "episode_length": p.episode_length,
            **{f"term_returns[{k!r}]": v for k, v in p.term_returns.items()},
        }
        for name, v in values.items():
            if not math.isfinite(v):
                error = (
                    f"non-finite result: {where}.{name} = {v!r}. The trainer or the reward "
                    "produced NaN/inf (check the reward's terms, e.g. with on_nonfinite='raise')."
                )
                return RunResult(
                    r.variant,
                    r.seed,
                    "failed",
                    curve=r.curve,
                    final={},
                    train_episodes=r.train_episodes,
                    wall_time=r.wall_time,
                    error=error,
                    extra=r.extra,
                )
    return r


def summary_from_store(store: Store) -> dict[str, Any]:
    """Statistics, detector findings, red flags and verify verdicts of every run in a store.

    Needs only what the store holds (the spec, the runs, the verdicts computed when the study
    started), so ``rewardlab report DIR`` rebuilds the same report without the study's code.
    """
    from rewardlab.study.summary import summarize

    spec = store.spec()
    by_variant: dict[str, list[RunResult]] = {name: [] for name in spec["variants"]}
    for r in store.results():
        by_variant.setdefault(r.variant, []).append(r)
    verdicts = json.loads(store.meta("verify")) if store.has_meta("verify") else None
    diagnoses = json.loads(store.meta("diagnose")) if store.has_meta("diagnose") else None
    summary = summarize(
        by_variant,
        spec["baseline"],
        spec=spec,
        versions=json.loads(store.meta("versions")),
        verify=verdicts,
        diagnose=diagnoses,
    )
    if store.has_meta("reference"):  # "Reward or algorithm?" (rl.bottleneck per variant)
        from rewardlab.study.reference import bottleneck_summary

        summary["bottleneck"] = bottleneck_summary(by_variant, json.loads(store.meta("reference")))
    return summary


#: Episodes of the uniform-random rollout that :func:`diagnose_variants` gives each variant.
DIAGNOSE_EPISODES = 100


def diagnose_variants(study: Study, episodes: int = DIAGNOSE_EPISODES) -> dict[str, dict[str, Any]]:
    """``rl.diagnose`` of each variant's reward on the training env, as JSON-ready dicts.

    Each variant gets ``rl.diagnose(env, reward, episodes=episodes, seed=0, gamma=study.gamma,
    normalize=<the variant's normalizer>, task=...)`` — the same seeded uniform-random episodes
    for every variant — with ``task="task"`` when the reward has a term of that name, else the
    env's own reward as the task signal. When the study's true metric is a success metric, the
    random-policy success rate uses it (:func:`study_success`), not diagnose's default criterion.
    A variant whose diagnosis raises a
    :class:`~rewardlab.errors.RewardlabError` gets ``{"error": <message>}`` instead of
    ``Diagnosis.to_dict()`` (every variant does when the env cannot be made).
    """
    from rewardlab.diagnose import diagnose
    from rewardlab.errors import RewardlabError

    out: dict[str, dict[str, Any]] = {}
    try:
        env = study.env.make()
    except RewardlabError as exc:
        return {v.name: {"error": str(exc)} for v in study.variants}
    try:
        for v in study.variants:
            try:
                reward = v.build_reward()
                d = diagnose(
                    env,
                    reward,
                    episodes=episodes,
                    seed=0,
                    gamma=study.gamma,
                    normalize=v.build_normalizer(),
                    task="task" if "task" in reward else None,
                    success=study_success(study.true_metric),
                )
            except RewardlabError as exc:
                out[v.name] = {"error": str(exc)}
                continue
            out[v.name] = d.to_dict()
    finally:
        env.close()
    return out


def study_success(metric: Any) -> Any:
    """``episode -> bool`` for ``rl.diagnose`` from a success true metric (None for another kind).

    The diagnose :class:`~rewardlab.diagnose.rollouts.Episode` becomes an
    :class:`~rewardlab.study.types.EpisodeRecord` (sums of the env reward, the raw reward and
    each term; the last step's flags and plain ``info``) and the metric decides, so the random
    success rate of the report and the study's success are the same rule.
    """
    if metric.kind != "success":
        return None
    from rewardlab.study.trainers.evaluate import plain_info
    from rewardlab.study.types import EpisodeRecord

    def success(ep: Any) -> bool:
        record = EpisodeRecord(
            env_return=float(ep.env_reward.sum()),
            proxy_return=float(ep.raw.sum()),
            length=ep.length,
            terminated=bool(ep.terminated),
            truncated=bool(ep.truncated),
            term_returns={k: float(v.sum()) for k, v in ep.terms.items()},
            last_info=plain_info(ep.final_info),
        )
        return bool(metric(record))

    return success


def verify_variants(study: Study) -> dict[str, dict[str, Any]] | None:
    """The exact invariance verdict of each variant against the baseline (tabular envs only).

    The variant's reward minus the baseline's, on every transition of the MDP, is the "shaping"
    ``F(s, a, s')`` handed to :func:`rewardlab.verify.invariance` on the MDP with the baseline's
    reward: invariant means the variant has exactly the baseline's optimal policies.
    """
    import scipy.sparse as sp

    from rewardlab.errors import RewardlabError
    from rewardlab.study.trainers.tabular import reward_table
    from rewardlab.verify import invariance

    try:
        mdp = study.env.tabular(gamma=study.gamma)
    except RewardlabError:
        return None

    n_s, n_a = mdp.n_states, mdp.n_actions
    if n_s * n_a * n_s * 8 > _VERIFY_MAX_BYTES:
        note = f"not verified: the dense (S, A, S) table of {n_s} states is too large"
        return {v.name: {"error": note} for v in study.variants}

    def dense(variant: Any) -> Any:
        """The variant's reward per transition as a dense (S, A, S) table."""
        p = mdp.transitions
        entries = sp.csr_matrix((reward_table(mdp, variant), p.indices, p.indptr), p.shape)
        return entries.toarray().reshape(n_s, n_a, n_s)

    try:
        base_table = dense(study.variant(study.baseline))
    except RewardlabError as exc:
        return {v.name: {"error": str(exc)} for v in study.variants}
    base_mdp = mdp.with_reward(base_table)
    out: dict[str, dict[str, Any]] = {}
    for v in study.variants:
        try:
            table = dense(v)
        except RewardlabError as exc:
            out[v.name] = {"error": str(exc)}
            continue
        report = invariance(base_mdp, shaping=table - base_table)
        out[v.name] = _verdict(report.to_dict())
    return out


def _verdict(d: dict[str, Any]) -> dict[str, Any]:
    keep = (
        "invariant",
        "potential_based",
        "identity_error",
        "regret",
        "action_sets_unchanged",
        "shaped_unbounded",  # the regret is None (JSON has no inf) when this is True
    )
    verdict = {k: d[k] for k in keep if k in d}
    verdict["changed_states"] = len(d.get("changed_states", []))
    verdict["cycles"] = len(d.get("cycles", []))
    return verdict


_VERIFY_MAX_BYTES = 512 * 2**20  # dense (S, A, S) tables up to 512 MiB are verified


class _Progress:
    """Runs done / total with an ETA: rich's progress bar if installed, else plain lines."""

    def __init__(
        self, total: int, done: int, enabled: bool, stream: TextIO, budget: int = 1
    ) -> None:
        self.total, self.done, self.enabled, self.stream = total, done, enabled, stream
        self.budget = max(1, int(budget))
        self.partial = 0.0  # runs' worth of run-steps reported by units still training
        self._last_line = 0.0
        self.start, self.start_done = time.perf_counter(), done
        self.failed = 0
        self._rich: Any = None
        self._task: Any = None
        if not enabled:
            return
        try:
            from rich.console import Console
            from rich.progress import (
                BarColumn,
                MofNCompleteColumn,
                Progress,
                TextColumn,
                TimeElapsedColumn,
                TimeRemainingColumn,
            )
        except ImportError:
            self._line()
            return
        self._rich = Progress(
            TextColumn("[bold]runs"),
            BarColumn(),
            MofNCompleteColumn(),
            TimeElapsedColumn(),
            TextColumn("ETA"),
            TimeRemainingColumn(),
            console=Console(file=stream),
            transient=False,
        )
        self._rich.start()
        self._task = self._rich.add_task("runs", total=total, completed=done)

    def run_steps(self, n: int) -> None:
        """A unit reports ``n`` run-steps done (trainers with ``reports_progress``)."""
        self.partial += n / self.budget
        if not self.enabled:
            return
        shown = self.done + min(self.partial, self.total - self.done)
        if self._rich is not None:
            self._rich.update(self._task, completed=shown)
        elif time.perf_counter() - self._last_line > 5.0:
            self._line()

    def advance(self, results: Sequence[RunResult]) -> None:
        self.done += len(results)
        self.partial = max(0.0, self.partial - len(results))
        self.failed += sum(r.status == "failed" for r in results)
        if not self.enabled:
            return
        if self._rich is not None:
            self._rich.update(self._task, completed=self.done)
        else:
            self._line()

    def _line(self) -> None:
        self._last_line = time.perf_counter()
        elapsed = time.perf_counter() - self.start
        new = self.done + self.partial - self.start_done
        eta = "?" if new == 0 else f"{elapsed / new * (self.total - self.done):.0f}s"
        failed = f", {self.failed} failed" if self.failed else ""
        print(
            f"runs {self.done}/{self.total}{failed}  elapsed {elapsed:.0f}s  ETA {eta}",
            file=self.stream,
            flush=True,
        )

    def close(self) -> None:
        if self._rich is not None:
            self._rich.stop()
            self._rich = None
