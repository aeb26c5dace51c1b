"""Fixtures of the path-level benchmark tests: one tiny prepared synthetic dataset per test session."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest

from _shared import tiny_prepared_dataset


@pytest.fixture(scope="session")
def path_dataset(tmp_path_factory) -> tuple[Path, Any]:
    """``(root, prepare config)``: two 1 s val clips (architecture, sky; 160x90, 60 fps), prepared (the sync in
    the prepare cache). Shared: a test that changes it copies it first."""
    root = tmp_path_factory.mktemp("pathlevel") / "ds"
    overrides = ["splits.train=0", "splits.val=2", "splits.test=0", "synth.video.duration_s=1.0"]
    return tiny_prepared_dataset(root, overrides)


@pytest.fixture
def path_data(path_dataset) -> Path:
    """The root of :func:`path_dataset`."""
    return path_dataset[0]


@pytest.fixture
def path_cfg(path_data):
    """``make(config, overrides)``: a path-level benchmark's config on :func:`path_data` (``data=`` first)."""
    from hydra import compose, initialize_config_module

    def make(config: str, overrides: list[str] = ()):  # type: ignore[assignment]
        with initialize_config_module("fwstab.conf", version_base="1.3"):
            return compose(config, overrides=[f"data={path_data}", *overrides])

    return make
