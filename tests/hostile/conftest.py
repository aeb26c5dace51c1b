"""Fixtures of the hostile-input tests: one small synthetic clip per module, a fresh workspace per test."""

from __future__ import annotations

from pathlib import Path

import pytest
from _harness import FPS, H, N, W, Ws, make_ws

from fwstab.synth.generate import ClipSpec, VideoConfig


@pytest.fixture(scope="module")
def base_clip(synthetic_clip) -> Path:
    return synthetic_clip(ClipSpec("open_space", 5, VideoConfig(width=W, height=H, fps=FPS, duration_s=N / FPS)))


@pytest.fixture
def ws(base_clip, tmp_path) -> Ws:
    return make_ws(base_clip, tmp_path)
