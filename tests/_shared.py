"""Shared test helpers: the repository root, and where the read-only ``../shared`` data lives (skip when it is
absent). Importable from every test module (``pythonpath`` in pyproject.toml)."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

#: the repository root
REPO = Path(__file__).resolve().parents[1]
#: ``../shared`` beside the repository root (override with ``FWSTAB_SHARED``).
SHARED = Path(os.environ.get("FWSTAB_SHARED", REPO.parent / "shared"))


def shared_dir(*parts: str) -> Path:
    """``SHARED / parts``; skips the calling test with a clear reason when it does not exist."""
    p = SHARED.joinpath(*parts)
    if not p.exists():
        pytest.skip(f"shared data not found: {p} (the ../shared folder is absent here)")
    return p
