"""The live tests' clips: short and small (60 fps, 1.5 s at 192x108), rendered once per session."""

from __future__ import annotations

import pytest

from fwstab.synth.generate import ClipSpec, VideoConfig


@pytest.fixture
def live_clip(synthetic_clip):
    return synthetic_clip(ClipSpec("roll", 21, VideoConfig(width=192, height=108, fps=60.0, duration_s=1.5)))
