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

import json
import shutil
import sqlite3
import time
from collections.abc import Iterable
from pathlib import Path
from typing import Any

from rewardlab.errors import ConfigError
from rewardlab.study.types import RunResult

__all__ = ["DB_NAME", "Store", "versions"]

DB_NAME = "study.sqlite"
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
    """Versions of Python and of the libraries a result depends on."""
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
    return out


class Store:
    """A study's SQLite store (see the module docstring). Use :meth:`create` or :meth:`open`."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self._conn = sqlite3.connect(str(path), isolation_level=None, timeout=30.0)
        self._conn.execute("PRAGMA journal_mode=WAL")
        self._conn.execute("PRAGMA synchronous=FULL")
        self._conn.executescript(_SCHEMA)

    # -- opening --------------------------------------------------------------------------------
    @classmethod
    def create(
        cls, directory: str | Path, spec: dict[str, Any], spec_hash: str, vers: dict[str, str]
    ) -> Store:
        """Create a new store in ``directory`` (which must not hold one)."""
        d = Path(directory)
        d.mkdir(parents=True, exist_ok=True)
        if (d / DB_NAME).exists():
            raise ConfigError(f"{d}: already holds a study store ({DB_NAME}).")
        store = cls(d / DB_NAME)
        with store._transaction():
            store._conn.executemany(
                "INSERT INTO meta (key, value) VALUES (?, ?)",
                [
                    ("spec", json.dumps(spec, default=str)),  # keeps the variants' order
                    ("spec_hash", spec_hash),
                    ("created_at", repr(time.time())),
                    ("versions", json.dumps(vers, sort_keys=True)),
                ],
            )
        return store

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
                for name in (DB_NAME, DB_NAME + "-wal", DB_NAME + "-shm"):
                    (d / name).unlink(missing_ok=True)
                for name in ("report.html", "summary.json"):
                    (d / name).unlink(missing_ok=True)
                shutil.rmtree(d / "plots", ignore_errors=True)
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
        with self._transaction():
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
        with self._transaction():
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

    def _transaction(self) -> _Transaction:
        return _Transaction(self._conn)


class _Transaction:
    """``BEGIN IMMEDIATE`` … ``COMMIT`` (``ROLLBACK`` on error)."""

    def __init__(self, conn: sqlite3.Connection) -> None:
        self._conn = conn

    def __enter__(self) -> None:
        self._conn.execute("BEGIN IMMEDIATE")

    def __exit__(self, exc_type: object, *rest: object) -> None:
        self._conn.execute("ROLLBACK" if exc_type is not None else "COMMIT")
