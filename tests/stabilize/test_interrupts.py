"""An interrupted transcode: Ctrl-C during the run or while its stages start leaves no output and ends as an
interrupt (its one line), never a traceback."""

from __future__ import annotations

from pathlib import Path

import pytest

from fwstab.stabilize.pipeline import transcode
from fwstab.synth.generate import ClipSpec, VideoConfig

W, H, FPS, N = 640, 360, 30.0, 15


@pytest.fixture(scope="module")
def clip_dir(synthetic_clip) -> Path:
    return synthetic_clip(ClipSpec("open_space", 5, VideoConfig(width=W, height=H, fps=FPS, duration_s=N / FPS)))


def test_interrupted_run_leaves_no_output(clip_dir, tmp_path):
    seen = []

    def boom(n: int) -> None:
        seen.append(n)
        if len(seen) == 3:
            raise KeyboardInterrupt

    out = tmp_path / "never.mp4"
    with pytest.raises(KeyboardInterrupt):
        transcode(clip_dir / "video.mp4", out, None, out_size=(W, H), frames=(0, N), progress=boom)
    assert not out.exists() and list(tmp_path.iterdir()) == []


def test_a_signal_while_the_stages_start_is_an_interrupt_not_a_traceback(clip_dir, tmp_path, monkeypatch):
    """Ctrl-C landing inside a stage's ``start()``: the stage never ran, and the clean-up must not join it (that
    raised ``RuntimeError: cannot join thread before it is started`` over the interrupt)."""
    import fwstab.stabilize.pipeline as pipeline

    def interrupted_start(self):
        raise KeyboardInterrupt

    monkeypatch.setattr(pipeline._Stage, "start", interrupted_start)
    out = tmp_path / "never.mp4"
    with pytest.raises(KeyboardInterrupt):
        transcode(clip_dir / "video.mp4", out, None, out_size=(W, H), frames=(0, N))
    assert not out.exists() and list(tmp_path.iterdir()) == []
