"""The path plot drawn in a thread of its own beside the transcode (:func:`fwstab.stabilize.outputs.
draw_path_plot_beside`): its failure is the run's, and no staged file outlives a failed run."""

from __future__ import annotations

from pathlib import Path

import pytest
from hydra import compose, initialize_config_module

from fwstab.apps.stabilize import stabilize
from fwstab.errors import InputError
from fwstab.synth.generate import ClipSpec, VideoConfig


@pytest.fixture(scope="module")
def clip_dir(synthetic_clip) -> Path:
    return synthetic_clip(ClipSpec("open_space", 5, VideoConfig(width=640, height=360, fps=30.0, duration_s=0.5)))


def _cfg(overrides: list[str]):
    with initialize_config_module("fwstab.conf", version_base="1.3"):
        return compose("stabilize", overrides=overrides)


def test_the_plot_drawn_beside_the_transcode_fails_the_run_and_commits_nothing(clip_dir, tmp_path, monkeypatch):
    """The path plot runs in its own thread beside the transcode: what it raises is the run's error, and no
    output (video, plot, path file) is committed."""
    import fwstab.smoothing.plots as plots

    def broken(*_a, **_k):
        raise InputError(None, "the plot broke")

    monkeypatch.setattr(plots, "path_plot", broken)
    out = tmp_path / "stab.mp4"
    with pytest.raises(InputError, match="the plot broke"):
        stabilize(_cfg([f"input={clip_dir}", f"out={out}"]))
    assert sorted(p.name for p in tmp_path.iterdir()) == []


def test_a_transcode_failing_beside_a_slow_plot_leaves_nothing_behind(clip_dir, tmp_path, monkeypatch):
    """The transcode fails while the plot (its own thread) is still drawing: the run waits for the plot before
    its temporaries are removed, so no staged plot appears in the folder afterwards."""
    import time

    import fwstab.smoothing.plots as plots
    import fwstab.stabilize.api as api

    def slow(png, *_a, **_k):
        time.sleep(0.5)
        Path(png).write_bytes(b"png")

    def broken(*_a, **_k):
        raise InputError(None, "the transcode broke")

    monkeypatch.setattr(plots, "path_plot", slow)
    monkeypatch.setattr(api, "_warp", broken)
    with pytest.raises(InputError, match="the transcode broke"):
        stabilize(_cfg([f"input={clip_dir}", f"out={tmp_path / 'stab.mp4'}"]))
    time.sleep(0.8)  # (a plot left running would write its staged file by now)
    assert sorted(p.name for p in tmp_path.iterdir()) == []
