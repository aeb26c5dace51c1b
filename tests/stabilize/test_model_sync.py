"""sync=auto with method=model: the offset comes from the model's own preparation (the one its network inputs
use), not from a second flow pass; a temporary preparation syncs on the app's ``sync_window_s`` /
``sync_pairs``."""

from __future__ import annotations

import re
from dataclasses import replace
from pathlib import Path

import pytest

from fwstab.data import Clip
from fwstab.synth.generate import ClipSpec, VideoConfig


@pytest.fixture(scope="module")
def clip_dir(synthetic_clip) -> Path:
    return synthetic_clip(ClipSpec("pan", 21, VideoConfig(width=320, height=180, fps=30.0, duration_s=1.5)))


def test_the_models_preparation_gives_the_offset(clip_dir, tmp_path, monkeypatch):
    import fwstab.stabilize.autosync as autosync
    from fwstab.apps.stabilize import method_and_options
    from fwstab.stabilize.api import stabilize_source

    def no_flow_pass(*_a, **_k):
        raise AssertionError("sync=auto ran its own flow pass")

    monkeypatch.setattr(autosync, "flow_band_rotations", no_flow_pass)
    monkeypatch.setattr(autosync, "clip_band_rotations", no_flow_pass)
    method, opts = method_and_options(["method=model"])
    assert method.prepares_clip
    res = stabilize_source(clip_dir, method, tmp_path / "m.mp4", replace(opts, path_plot=False))
    note = next(n for n in res.notes if n.startswith("sync: IMU offset"))
    assert "from the method's preparation" in note, note
    est = float(re.search(r"offset ([+-][\d.]+) ms", note).group(1)) / 1e3
    true = Clip.load(clip_dir).gt().time_offset
    assert abs(est - true) < 2e-3, (est, true)
    assert res.stats.frames == Clip.load(clip_dir).n_frames


def test_the_preparation_syncs_on_the_apps_window_and_pairs(clip_dir, tmp_path):
    """``sync_window_s=1 sync_pairs=10`` (30 fps): the preparation's sync rests on the first 30 pairs, every
    3rd measured (the flow rotations of the others are not computed), and still finds the offset; the
    foreground pass then runs beside the flow (every pair's cleaned flow is written)."""
    import numpy as np
    import yaml

    from fwstab.apps.stabilize import method_and_options
    from fwstab.motion.prepare import PreparedClip
    from fwstab.stabilize.api import stabilize_source

    method, opts = method_and_options(["method=model", "sync_window_s=1", "sync_pairs=10"])
    method.scratch = tmp_path / "scratch"  # kept after the run (the run's own scratch folder is removed)
    res = stabilize_source(clip_dir, method, tmp_path / "m.mp4", replace(opts, path_plot=False))
    note = next(n for n in res.notes if n.startswith("sync: IMU offset"))
    est = float(re.search(r"offset ([+-][\d.]+) ms", note).group(1)) / 1e3
    assert abs(est - Clip.load(clip_dir).gt().time_offset) < 2e-3, (est, note)
    (prep,) = method._done.values()
    info = yaml.safe_load((prep.dir / "info.yaml").read_text())
    assert info["inference_only"] and info["sync_pairs"] == {"first": 30, "stride": 3}, info
    rv = PreparedClip(prep.dir).rotations()["rotvec"]
    measured = np.isfinite(rv).all(1)
    assert measured[:30:3].all() and measured.sum() == 10, np.nonzero(measured)
    clean = PreparedClip(prep.dir).flow_clean
    assert np.abs(np.asarray(clean[-5:], dtype=np.float32)).sum() > 0 and np.isfinite(np.asarray(clean)).all()
