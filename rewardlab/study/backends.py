"""Where a study's runs execute: local worker processes (default) or a Ray cluster.

A *work unit* is a list of :class:`~rewardlab.study.envspec.RunTask` that one worker trains and
returns together: one run for ordinary trainers, all pending seeds of one variant for batched
trainers (the vectorized tabular engine). Units are shipped with cloudpickle (a dependency of
Gymnasium), so rewards written as Python objects travel too. A unit whose trainer raises comes
back as failed runs carrying the traceback; it never stops the study.

Both backends run the same :func:`execute_unit`, and trainers are deterministic functions of their
task, so both give identical results for the same seeds.
"""

from __future__ import annotations

import os
import traceback
from collections.abc import Iterator, Sequence
from typing import Any

from rewardlab.errors import InvalidParameterError, WorkerCrashError, require_extra

__all__ = ["LocalBackend", "RayBackend", "WorkerCrashError", "execute_unit", "make_backend"]


_THREAD_VARS = ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS")


def _init_worker() -> None:
    """One BLAS/torch thread per worker (workers already use every core between them), and no
    Ctrl-C: the parent handles it, stops the workers and keeps the finished runs."""
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    for var in _THREAD_VARS:
        os.environ.setdefault(var, "1")


def execute_unit(payload: bytes, progress: Any = None) -> list[dict[str, Any]]:
    """Train one work unit; returns the runs' results as plain dicts (never raises).

    ``progress``: a callable or a queue (``put``) that a trainer with ``reports_progress = True``
    (``"ppo"``) is given as ``train_batch(tasks, progress=...)``; it receives the run-steps done
    since its last call, as the units train.
    """
    import cloudpickle

    from rewardlab.config import import_path

    base_dirs, blob = cloudpickle.loads(payload)
    with import_path(*base_dirs):  # user modules next to the study file, for this unit only
        return _execute(cloudpickle.loads(blob), progress)


def _execute(tasks: list[Any], progress: Any = None) -> list[dict[str, Any]]:
    try:
        from rewardlab.study.trainers import get_trainer

        trainer = get_trainer(tasks[0].trainer)
        report = getattr(progress, "put", progress)
        if report is not None and getattr(trainer, "reports_progress", False):
            results = trainer.train_batch(tasks, progress=report)
        elif getattr(trainer, "batched", False):
            results = trainer.train_batch(tasks)
        else:
            results = [trainer.train(t) for t in tasks]
    except Exception:  # the trainer itself could not be set up: fail every run of the unit
        from rewardlab.study.types import RunResult

        err = traceback.format_exc()
        results = [RunResult(t.variant.name, t.seed, "failed", error=err) for t in tasks]
    return [r.to_dict() for r in results]


def pack_unit(tasks: Sequence[Any]) -> bytes:
    """Serialize a work unit for :func:`execute_unit`."""
    import cloudpickle

    base_dirs = sorted({t.variant.base_dir for t in tasks if t.variant.base_dir})
    return bytes(cloudpickle.dumps((base_dirs, cloudpickle.dumps(list(tasks)))))


class LocalBackend:
    """A pool of local worker processes (``spawn``), ``workers`` at a time.

    With ``workers == 1`` units run in this process (no start-up cost); results are identical.
    """

    name = "local"

    def __init__(self, workers: int | None = None) -> None:
        self.workers = _workers(workers)
        self._pool: Any = None

    def run(
        self, payloads: Sequence[bytes], on_progress: Any = None
    ) -> Iterator[list[dict[str, Any]]]:
        """Yield each unit's results as soon as it finishes (in completion order).

        ``on_progress(run_steps)`` is called in this process as units report run-steps (through
        a manager queue from the worker processes).
        """
        if self.workers == 1:
            for p in payloads:
                yield execute_unit(p, on_progress)
            return
        import multiprocessing
        from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
        from concurrent.futures.process import BrokenProcessPool

        self._pool = ProcessPoolExecutor(
            max_workers=min(self.workers, len(payloads)) or 1,
            mp_context=multiprocessing.get_context("spawn"),
            initializer=_init_worker,
        )
        completed = False
        manager = queue = None
        if on_progress is not None:
            manager = multiprocessing.get_context("spawn").Manager()
            queue = manager.Queue()
        try:
            pending = {self._pool.submit(execute_unit, p, queue) for p in payloads}
            while pending:
                done, pending = wait(
                    pending, timeout=None if queue is None else 0.5, return_when=FIRST_COMPLETED
                )
                _drain(queue, on_progress)
                for fut in done:
                    try:
                        result = fut.result()
                    except BrokenProcessPool as exc:
                        raise WorkerCrashError(
                            "a worker process died before returning its runs (finished runs are "
                            "kept; run again to resume). Workers are started with 'spawn': when "
                            "run_study is called from a script, put the call under `if __name__ "
                            "== '__main__':`. Otherwise the worker ran out of memory or crashed; "
                            "try fewer --workers."
                        ) from exc
                    yield result
            completed = True
        finally:  # interrupted (Ctrl-C, an error, the caller stopped): kill the units in flight
            self.shutdown(kill=not completed)
            if manager is not None:
                manager.shutdown()

    def shutdown(self, *, kill: bool = False) -> None:
        """Stop the workers, dropping units not started (finished ones are already recorded).

        ``kill`` also terminates the units in flight (after Ctrl-C), instead of letting them run
        to the end unobserved.
        """
        if self._pool is not None:
            processes = list(getattr(self._pool, "_processes", {}).values()) if kill else []
            self._pool.shutdown(wait=False, cancel_futures=True)
            for proc in processes:
                proc.terminate()
            self._pool = None


class RayBackend:
    """Ray tasks, one per work unit (extra ``ray``).

    Connects to ``address`` (``--ray-address``, else the ``RAY_ADDRESS`` environment variable);
    without either it starts a local Ray instance bound to 127.0.0.1 with ``workers`` CPUs and
    stops it at the end.
    """

    name = "ray"

    def __init__(self, workers: int | None = None, address: str | None = None) -> None:
        self.workers = _workers(workers)
        self.address = address or os.environ.get("RAY_ADDRESS") or None
        self._started = False

    def run(
        self, payloads: Sequence[bytes], on_progress: Any = None
    ) -> Iterator[list[dict[str, Any]]]:
        """Yield each unit's results as soon as it finishes (``on_progress`` is not called:
        progress advances per finished unit)."""
        ray: Any = require_extra("ray", "ray", "the Ray backend")
        if not ray.is_initialized():
            if self.address:
                ray.init(address=self.address, log_to_driver=False)
            else:
                ray.init(
                    num_cpus=self.workers,
                    include_dashboard=False,
                    log_to_driver=False,
                    _node_ip_address="127.0.0.1",
                )
                self._started = True
        remote = ray.remote(num_cpus=1)(execute_unit)
        refs = [remote.remote(p) for p in payloads]
        try:
            while refs:
                done, refs = ray.wait(refs, num_returns=1)
                yield ray.get(done[0])
        finally:
            for ref in refs:
                ray.cancel(ref, force=True)
            self.shutdown()

    def shutdown(self, *, kill: bool = False) -> None:
        """Stop the local Ray instance this backend started (a cluster is left running).

        Tasks in flight are cancelled by :meth:`run` when it is interrupted; ``kill`` is
        accepted for symmetry with :class:`LocalBackend`.
        """
        if self._started:
            import ray

            ray.shutdown()
            self._started = False


def _drain(queue: Any, on_progress: Any) -> None:
    """Hand every progress report waiting in ``queue`` to ``on_progress``."""
    if queue is None:
        return
    import queue as queue_mod

    while True:
        try:
            n = queue.get_nowait()
        except (queue_mod.Empty, EOFError, OSError):
            return
        on_progress(n)


def _workers(workers: int | None) -> int:
    if workers is None:
        return max(1, os.cpu_count() or 1)
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise InvalidParameterError(f"workers must be a positive int, got {workers!r}.")
    return workers


def make_backend(
    name: str, workers: int | None = None, ray_address: str | None = None
) -> LocalBackend | RayBackend:
    """``"local"`` or ``"ray"``."""
    if name == "local":
        return LocalBackend(workers)
    if name == "ray":
        return RayBackend(workers, ray_address)
    raise InvalidParameterError(f"unknown backend {name!r}; use 'local' or 'ray'.")
