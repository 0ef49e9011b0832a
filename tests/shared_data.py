"""The shared test data (``../shared/data`` beside the checkout, or ``$REWARDLAB_SHARED_DATA``)."""

from __future__ import annotations

import os
from pathlib import Path

import pytest


def shared_data(name: str) -> Path:
    """Path of a shared data file; a missing file fails the test (it is never skipped)."""
    root = os.environ.get("REWARDLAB_SHARED_DATA")
    base = Path(root) if root else Path(__file__).resolve().parents[1].parent / "shared" / "data"
    path = base / name
    if not path.is_file():
        pytest.fail(f"shared data file {path} not found (set REWARDLAB_SHARED_DATA)")
    return path
