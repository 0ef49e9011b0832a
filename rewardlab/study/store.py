"""The on-disk store of a study: one SQLite database per study directory.

Tables:

* ``meta`` — the study spec (JSON), its hash, creation time and versions;
* ``runs`` — one row per (variant, seed): status (``finished`` / ``failed``), the full
  :class:`~rewardlab.study.types.RunResult` as JSON, wall time, finish time, versions;
* ``evaluations`` — one row per (variant, seed, env variant) with the final true metric, proxy
  return, env return and episode length (a queryable view of the same result).

Durability: the database runs in WAL mode with ``synchronous=FULL`` and every run's rows are
written in one transaction, so killing the process (even with SIGKILL) at any moment loses at most
the runs still in flight and never leaves a finished run half-written. Only the parent process
writes; workers return results. The primary keys make a run impossible to record twice; a failed
run is replaced when it is retried.

One store, one writer: :class:`StoreLock` (``study.lock`` beside the database, an exclusive
``flock`` that holds the writer's pid) refuses a second study on the same directory at once,
naming the holder; the kernel releases the lock when its process dies, however it dies, so a
stale lock is taken over safely. A file named ``study.sqlite`` that is not a SQLite database, or
one without this module's tables, is refused (never written to). A write that fails (a full
disk) raises :class:`~rewardlab.errors.ConfigError` saying what was kept.

Example:
    >>> import tempfile
    >>> from rewardlab.study.types import RunResult
    >>> with tempfile.TemporaryDirectory() as d:
    ...     store = Store.create(d, {"name": "x"}, "abc", {"rewardlab": "0"})
    ...     store.record([RunResult("sparse", 0, "finished", wall_time=1.0)])
    ...     sorted(store.finished_keys())
    [('sparse', 0)]
"""

from __future__ import annotations

import functools
import hashlib
import json
import os
import shutil
import sqlite3
import time
from collections.abc import Iterable
from pathlib import Path
from typing import Any

from rewardlab.errors import ConfigError
from rewardlab.study.types import RunResult

__all__ = ["DB_NAME", "DIGEST_NAME", "LOCK_NAME", "Store", "StoreLock", "remove_store", "versions"]

DB_NAME = "study.sqlite"
LOCK_NAME = "study.lock"
#: The :meth:`Store.summary_digest` of the last ``summary.json`` / ``report.html`` written.
DIGEST_NAME = "summary.sha256"
_TABLES = {
    "meta": {"key", "value"},
    "runs": {"variant", "seed", "status", "result", "wall_time", "finished_at", "versions"},
    "evaluations": {
        "variant",
        "seed",
        "env_variant",
        "true_metric",
        "proxy_return",
        "env_return",
        "episode_length",
    },
}
#: What a study directory holds besides the lock (removed together by :func:`remove_store`).
_STORE_FILES = (DB_NAME, DB_NAME + "-wal", DB_NAME + "-shm", "report.html", "summary.json")
_SCHEMA = """
CREATE TABLE IF NOT EXISTS meta (key TEXT PRIMARY KEY, value TEXT NOT NULL);
CREATE TABLE IF NOT EXISTS runs (
    variant TEXT NOT NULL,
    seed INTEGER NOT NULL,
    status TEXT NOT NULL CHECK (status IN ('finished', 'failed')),
    result TEXT NOT NULL,
    wall_time REAL NOT NULL,
    finished_at REAL NOT NULL,
    versions TEXT NOT NULL,
    PRIMARY KEY (variant, seed)
);
CREATE TABLE IF NOT EXISTS evaluations (
    variant TEXT NOT NULL,
    seed INTEGER NOT NULL,
    env_variant TEXT NOT NULL,
    true_metric REAL NOT NULL,
    proxy_return REAL NOT NULL,
    env_return REAL NOT NULL,
    episode_length REAL NOT NULL,
    PRIMARY KEY (variant, seed, env_variant)
);
"""


def versions() -> dict[str, str]:
    """Versions of Python and of the libraries a result depends on (read once per process)."""
    return dict(_versions())


@functools.lru_cache(maxsize=1)
def _versions() -> tuple[tuple[str, str], ...]:
    import platform
    from importlib import metadata

    out = {"python": platform.python_version()}
    for dist in (
        "rewardlab",
        "numpy",
        "scipy",
        "gymnasium",
        "stable-baselines3",
        "torch",
        "numba",
        "ray",
    ):
        try:
            out[dist] = metadata.version(dist)
        except metadata.PackageNotFoundError:
            continue
    return tuple(out.items())


class Store:
    """A study's SQLite store (see the module docstring). Use :meth:`create` or :meth:`open`."""

    def __init__(self, path: Path, *, new: bool = False) -> None:
        self.path = path
        try:
            if not new:
                _check_header(path)
            self._conn = sqlite3.connect(str(path), isolation_level=None, timeout=30.0)
        except sqlite3.Error as exc:
            raise ConfigError(f"{path}: cannot open the study store: {exc}.") from exc
        try:
            if new:
                self._conn.execute("PRAGMA journal_mode=WAL")
                self._conn.execute("PRAGMA synchronous=FULL")
                self._conn.executescript(_SCHEMA)
            else:
                self._check_tables()
                self._conn.execute("PRAGMA journal_mode=WAL")
                self._conn.execute("PRAGMA synchronous=FULL")
        except sqlite3.DatabaseError as exc:
            self._conn.close()
            raise ConfigError(
                f"{path}: not a rewardlab study store ({exc}); it is left untouched. Give "
                "another --out directory, or move the file away."
            ) from exc
        except ConfigError:
            self._conn.close()
            raise

    def _check_tables(self) -> None:
        rows = self._conn.execute("SELECT name FROM sqlite_master WHERE type = 'table'")
        names = {str(r[0]) for r in rows}
        for table, cols in _TABLES.items():
            have = (
                {str(r[1]) for r in self._conn.execute(f"PRAGMA table_info({table})")}
                if table in names
                else set()
            )
            if not cols <= have:
                raise ConfigError(
                    f"{self.path}: not a rewardlab study store: a SQLite database without the "
                    f"table {table!r} ({sorted(cols)}); its tables are {sorted(names)}. It is "
                    "left untouched: give another --out directory, or move the file away."
                )
        if self._conn.execute("SELECT 1 FROM meta WHERE key = 'spec_hash'").fetchone() is None:
            raise ConfigError(
                f"{self.path}: not a rewardlab study store (its meta table has no spec_hash); "
                "it is left untouched: give another --out directory, or move the file away."
            )

    # -- opening --------------------------------------------------------------------------------
    @classmethod
    def create(
        cls, directory: str | Path, spec: dict[str, Any], spec_hash: str, vers: dict[str, str]
    ) -> Store:
        """Create a new store in ``directory`` (which must not hold one).

        The database is built under a temporary name and renamed into place once its tables and
        spec are written, so a reader never sees a half-created store.
        """
        d = Path(directory)
        d.mkdir(parents=True, exist_ok=True)
        if (d / DB_NAME).exists():
            raise ConfigError(f"{d}: already holds a study store ({DB_NAME}).")
        tmp = d / f".{DB_NAME}.{os.getpid()}.tmp"
        for name in (tmp.name, tmp.name + "-wal", tmp.name + "-shm", tmp.name + "-journal"):
            (d / name).unlink(missing_ok=True)
        store = cls(tmp, new=True)
        try:
            with store._writing("the study's spec"):
                store._conn.executemany(
                    "INSERT INTO meta (key, value) VALUES (?, ?)",
                    [
                        ("spec", json.dumps(spec, default=str)),  # keeps the variants' order
                        ("spec_hash", spec_hash),
                        ("created_at", repr(time.time())),
                        ("versions", json.dumps(vers, sort_keys=True)),
                    ],
                )
        finally:
            store.close()  # checkpoints and removes the WAL of the temporary name
        try:
            os.replace(tmp, d / DB_NAME)
        except OSError as exc:
            tmp.unlink(missing_ok=True)
            raise ConfigError(f"{d / DB_NAME}: cannot create the study store: {exc}.") from exc
        return cls(d / DB_NAME)

    @classmethod
    def open(cls, directory: str | Path) -> Store:
        """Open the existing store in ``directory``."""
        path = Path(directory) / DB_NAME
        if not path.is_file():
            raise ConfigError(
                f"{directory}: no study store here ({DB_NAME} not found). Run "
                "'rewardlab validate STUDY.toml --out DIR' first."
            )
        return cls(path)

    @classmethod
    def open_or_create(
        cls,
        directory: str | Path,
        spec: dict[str, Any],
        spec_hash: str,
        vers: dict[str, str],
        *,
        force_new: bool = False,
    ) -> tuple[Store, bool]:
        """Open the store for this spec (resuming), or create it; returns ``(store, resumed)``.

        A store holding a different spec is refused unless ``force_new``, which deletes it.
        """
        d = Path(directory)
        if (d / DB_NAME).exists():
            if force_new:
                remove_store(d)
            else:
                store = cls.open(d)
                old = store.meta("spec_hash")
                if old != spec_hash:
                    store.close()
                    raise ConfigError(
                        f"{d}: holds the results of a different study (spec hash {old[:12]}…, "
                        f"this one {spec_hash[:12]}…). Use another --out directory, or pass "
                        "--force-new to delete the old results."
                    )
                return store, True
        return cls.create(d, spec, spec_hash, vers), False

    def close(self) -> None:
        """Close the database."""
        self._conn.close()

    def __enter__(self) -> Store:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # -- reading --------------------------------------------------------------------------------
    def meta(self, key: str) -> str:
        """A value of the ``meta`` table."""
        row = self._conn.execute("SELECT value FROM meta WHERE key = ?", (key,)).fetchone()
        if row is None:
            raise ConfigError(f"{self.path}: the store has no {key!r} (corrupt or foreign file).")
        return str(row[0])

    def has_meta(self, key: str) -> bool:
        """Whether the ``meta`` table holds ``key``."""
        row = self._conn.execute("SELECT 1 FROM meta WHERE key = ?", (key,)).fetchone()
        return row is not None

    def set_meta(self, key: str, value: str) -> None:
        """Write (or replace) a ``meta`` value atomically."""
        with self._writing(f"meta {key!r}"):
            self._conn.execute(
                "INSERT OR REPLACE INTO meta (key, value) VALUES (?, ?)", (key, value)
            )

    def spec(self) -> dict[str, Any]:
        """The study spec the store was created for."""
        return dict(json.loads(self.meta("spec")))

    def finished_keys(self) -> set[tuple[str, int]]:
        """``(variant, seed)`` of every finished run."""
        rows = self._conn.execute("SELECT variant, seed FROM runs WHERE status = 'finished'")
        return {(str(v), int(s)) for v, s in rows}

    def results(self) -> list[RunResult]:
        """Every recorded run (finished and failed), in (variant, seed) order."""
        rows = self._conn.execute("SELECT result FROM runs ORDER BY variant, seed").fetchall()
        return [RunResult.from_dict(json.loads(r[0])) for r in rows]

    def count(self) -> dict[str, int]:
        """Number of runs per status."""
        rows = self._conn.execute("SELECT status, COUNT(*) FROM runs GROUP BY status")
        return {str(s): int(n) for s, n in rows}

    # -- writing --------------------------------------------------------------------------------
    def record(self, results: Iterable[RunResult]) -> None:
        """Write runs atomically (all rows of all given runs in one transaction).

        A finished run is never overwritten (recording it twice is an error); a failed run is
        replaced by its retry.
        """
        vers = json.dumps(versions(), sort_keys=True)
        now = time.time()
        results = list(results)
        what = ", ".join(f"({r.variant!r}, {r.seed})" for r in results[:3])
        what = f"run(s) {what}" + (f" and {len(results) - 3} more" if len(results) > 3 else "")
        with self._writing(what):
            for r in results:
                if r.status not in ("finished", "failed"):
                    raise ConfigError(f"run ({r.variant!r}, {r.seed}): bad status {r.status!r}.")
                self._conn.execute(
                    "DELETE FROM runs WHERE variant = ? AND seed = ? AND status = 'failed'",
                    (r.variant, r.seed),
                )
                self._conn.execute(
                    "DELETE FROM evaluations WHERE variant = ? AND seed = ?", (r.variant, r.seed)
                )
                self._conn.execute(
                    "INSERT INTO runs VALUES (?, ?, ?, ?, ?, ?, ?)",
                    (r.variant, r.seed, r.status, json.dumps(r.to_dict()), r.wall_time, now, vers),
                )
                self._conn.executemany(
                    "INSERT INTO evaluations VALUES (?, ?, ?, ?, ?, ?, ?)",
                    [
                        (
                            r.variant,
                            r.seed,
                            env,
                            p.true_metric,
                            p.proxy_return,
                            p.env_return,
                            p.episode_length,
                        )
                        for env, p in r.final.items()
                    ],
                )

    def summary_digest(self) -> str:
        """SHA-256 of everything a summary is computed from: runs, meta and this rewardlab.

        ``run_study`` rebuilds ``summary.json`` and ``report.html`` only when it changed.
        """
        h = hashlib.sha256()
        h.update(json.dumps(versions().get("rewardlab")).encode())
        for row in self._conn.execute("SELECT key, value FROM meta ORDER BY key"):
            h.update(json.dumps(list(row)).encode())
        for row in self._conn.execute(
            "SELECT variant, seed, status, result FROM runs ORDER BY variant, seed"
        ):
            h.update(json.dumps(list(row)).encode())
        return h.hexdigest()

    def _writing(self, what: str) -> _Writing:
        return _Writing(self, what)


#: SQLite errors that are rewardlab's own bugs (a duplicate run), not the disk's: kept as they are.
_BUGS = (sqlite3.IntegrityError, sqlite3.ProgrammingError, sqlite3.InterfaceError)


class _Writing:
    """A transaction whose SQLite failure (a full disk, a read-only file) is a ConfigError.

    The message says what was being written (nothing of it is kept: the transaction rolled back)
    and what the store still holds.
    """

    def __init__(self, store: Store, what: str) -> None:
        self._store, self._what = store, what
        self._conn = store._conn

    def __enter__(self) -> None:
        try:
            self._conn.execute("BEGIN IMMEDIATE")
        except sqlite3.Error as exc:
            self._fail(exc)

    def __exit__(self, exc_type: object, exc: object, tb: object) -> None:
        if exc_type is None:
            try:
                self._conn.execute("COMMIT")
                return
            except sqlite3.Error as err:
                exc = err
        try:
            self._conn.execute("ROLLBACK")
        except sqlite3.Error:
            pass  # SQLite may have rolled back already (e.g. on SQLITE_FULL)
        if isinstance(exc, sqlite3.Error) and not isinstance(exc, _BUGS):
            self._fail(exc)
        if exc_type is None and isinstance(exc, sqlite3.Error):
            raise exc  # a failed COMMIT that is rewardlab's own bug

    def _fail(self, exc: sqlite3.Error) -> None:
        try:
            kept = f"{len(self._store.finished_keys())} finished run(s) recorded before are kept"
        except sqlite3.Error:
            kept = "the runs recorded before are kept (the store could not be read to count them)"
        raise ConfigError(
            f"{self._store.path}: could not write {self._what}: {exc}. Nothing of it was "
            f"written; {kept}. Free disk space (or fix the file's permissions) and run the same "
            "command again to resume."
        ) from exc


def _check_header(path: Path) -> None:
    """Refuse a file that is not a SQLite 3 database before SQLite touches it."""
    try:
        with open(path, "rb") as f:
            head = f.read(16)
    except OSError as exc:
        raise ConfigError(f"{path}: cannot read the study store: {exc}.") from exc
    if head and head != b"SQLite format 3\x00":
        raise ConfigError(
            f"{path}: not a rewardlab study store (not a SQLite database: it starts with "
            f"{head[:8]!r}); it is left untouched. Give another --out directory, or move the "
            "file away."
        )


def remove_store(directory: str | Path, *, remove_dir: bool = False) -> None:
    """Delete a study's store, report and plots from ``directory`` (and it, if ``remove_dir``
    and it is then empty)."""
    d = Path(directory)
    for name in _STORE_FILES:
        (d / name).unlink(missing_ok=True)
    (d / DIGEST_NAME).unlink(missing_ok=True)
    shutil.rmtree(d / "plots", ignore_errors=True)
    if remove_dir and d.is_dir() and not any(d.iterdir()):
        d.rmdir()


class StoreLock:
    """The exclusive writer lock of a study directory (``study.lock``; see the module docstring).

    :meth:`acquire` takes an exclusive, non-blocking ``flock`` on the file and writes the pid into
    it; a held lock is refused at once with the holder's pid. Since the kernel drops a ``flock``
    when its holder dies, a lock file left by a killed process is simply taken over. The file is
    unlinked on release while still locked, and :meth:`acquire` re-checks after locking that the
    file it locked is still the one at the path, so two writers never both hold a lock.

    Example:
        >>> import tempfile
        >>> with tempfile.TemporaryDirectory() as d:
        ...     lock = StoreLock.acquire(d)
        ...     try:
        ...         StoreLock.acquire(d)
        ...     except ConfigError as exc:
        ...         print("refused:", "held by pid" in str(exc))
        ...     lock.release()
        refused: True
    """

    def __init__(self, path: Path, fd: int) -> None:
        self.path, self._fd = path, fd

    @classmethod
    def acquire(cls, directory: str | Path) -> StoreLock:
        """Lock ``directory`` (created if missing) for this process, or raise ConfigError."""
        d = Path(directory)
        try:
            d.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise ConfigError(f"--out {str(d)!r}: cannot create the directory: {exc}.") from exc
        path = d / LOCK_NAME
        while True:
            try:
                fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
            except OSError as exc:
                raise ConfigError(f"{path}: cannot create the study lock: {exc}.") from exc
            if not _try_lock(fd):
                holder = _read_pid(fd)
                os.close(fd)
                raise ConfigError(
                    f"{d}: the study store is in use: {LOCK_NAME} is held by pid "
                    f"{holder if holder is not None else '(unknown)'}, a study running on this "
                    "directory. One store has one writer: wait for it to finish (or stop it), "
                    "or use another --out."
                ) from None
            try:
                same = os.fstat(fd).st_ino == os.stat(path).st_ino
            except FileNotFoundError:
                same = False
            if same:
                break
            os.close(fd)  # the holder released and unlinked it meanwhile: lock the new file
        os.ftruncate(fd, 0)
        os.write(fd, f"{os.getpid()}\n".encode())
        return cls(path, fd)

    def release(self) -> None:
        """Unlink the lock file and unlock it (idempotent)."""
        if self._fd < 0:
            return
        try:
            self.path.unlink(missing_ok=True)
        except OSError:
            pass  # Windows cannot unlink an open file; the next holder locks the same one
        finally:
            os.close(self._fd)  # closing drops the flock
            self._fd = -1

    def __enter__(self) -> StoreLock:
        return self

    def __exit__(self, *exc: object) -> None:
        self.release()


def _try_lock(fd: int) -> bool:
    """An exclusive, non-blocking lock on ``fd`` that dies with its process; False if held.

    ``fcntl.flock`` on POSIX, ``msvcrt.locking`` of the first byte on Windows.
    """
    try:
        import fcntl
    except ImportError:  # Windows
        import msvcrt

        try:
            msvcrt.locking(fd, msvcrt.LK_NBLCK, 1)  # type: ignore[attr-defined]
        except OSError:
            return False
        return True
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        return False
    return True


def _read_pid(fd: int) -> int | None:
    try:
        text = os.pread(fd, 32, 0).decode("ascii", "replace").strip()
        return int(text) if text.isdigit() else None
    except (OSError, ValueError):
        return None
