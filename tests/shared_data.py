"""The test data that travels with the repository (``tests/data``; provenance in its README)."""

from __future__ import annotations

from pathlib import Path

import pytest

DATA_DIR = Path(__file__).resolve().parent / "data"


def shared_data(name: str) -> Path:
    """Path of a file in ``tests/data``; a missing file fails the test (it is never skipped)."""
    path = DATA_DIR / name
    if not path.is_file():
        pytest.fail(f"test data file {path} not found: it belongs in tests/data (see its README)")
    return path
