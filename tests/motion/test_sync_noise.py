"""The whole-flight sync on noisy video: its frames smoothed (``fwstab.motion.rotation.sync_sigma``) only where
the sensor noise is high, and the model's sync then on the sync's own frames."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from fwstab.data import Clip
from fwstab.synth.generate import ClipSpec, VideoConfig

SMALL = VideoConfig(width=320, height=180, fps=30.0, duration_s=4.0)


def test_frame_noise_reads_the_noise_not_the_texture():
    """A strongly textured frame (±60 levels every few pixels) reads 0.23 without noise; white noise of σ 1 / 3
    / 5 levels reads 0.84 / 2.40 / 4.03 (about 0.8 σ: the flattest tiles)."""
    from fwstab.motion.rotation import frame_noise

    rng = np.random.default_rng(0)
    y, x = np.mgrid[0:180, 0:320]
    base = 128 + 60 * np.sin(x / 7.0) * np.cos(y / 5.0)
    got = [
        frame_noise(np.clip(base + rng.normal(0, s, base.shape), 0, 255).round().astype(np.uint8)) for s in (0, 1, 3, 5)
    ]
    assert got[0] < 0.3 and 0.7 < got[1] < 1.0 and 2.1 < got[2] < 2.7 and 3.6 < got[3] < 4.4, got


@pytest.fixture(scope="module")
def dark(synthetic_clip) -> Path:
    from fwstab.apps.hydra_app import compose_config
    from fwstab.config import to_dataclass
    from fwstab.synth.faults import FaultsConfig

    faults = to_dataclass(FaultsConfig, compose_config("synthesize", ["synth/faults=low_light"]).synth.faults, "f")
    return synthetic_clip(ClipSpec("roll", 21, SMALL, faults=faults))


def test_a_noisy_videos_sync_rests_on_smoothed_frames(dark, synthetic_clip, monkeypatch):
    """The low-light flight (noise 3.2 levels; the same flight clean 0.27): the whole-flight sync on its frames
    smoothed (σ 2 px) is 0.06-0.08 ms off the truth, on the frames as they are 0.15 ms."""
    import fwstab.motion.rotation as rotation
    from fwstab.data.source import load_source
    from fwstab.stabilize.autosync import whole_flight

    clean = synthetic_clip(ClipSpec("roll", 21, SMALL))
    size = (320, 180)
    assert rotation.sync_sigma(Clip.load(dark).video_path, size) == rotation.SYNC_SIGMA
    assert rotation.sync_sigma(Clip.load(clean).video_path, size) == 0.0
    true = Clip.load(dark).gt().time_offset
    errs = []
    for sigma in (rotation.SYNC_SIGMA, 0.0):
        monkeypatch.setattr(rotation, "SYNC_SIGMA", sigma)
        rotation._sync_sigma.cache_clear()
        res = whole_flight(load_source(dark), 10.0, 300)
        assert res.model.is_constant, res.kind
        errs.append(abs(res.model.offsets[0] - true))
    rotation._sync_sigma.cache_clear()
    assert errs[0] < 0.10e-3 and errs[1] > 0.12e-3, errs  # the bitstream varies a little between runs (x264 mbtree)


def test_a_blocky_videos_sync_rests_on_smoothed_frames(synthetic_clip):
    """CRF 40 (noise 0.03, its deblocking changes the frames by 2.1 gray levels at the working size) is smoothed;
    the same flight clean (0.3) is not."""
    import fwstab.motion.rotation as rotation
    from fwstab.apps.hydra_app import compose_config
    from fwstab.config import to_dataclass
    from fwstab.io.video import decode_gap
    from fwstab.synth.faults import FaultsConfig

    faults = to_dataclass(FaultsConfig, compose_config("synthesize", ["synth/faults=compression"]).synth.faults, "f")
    blocky = Clip.load(synthetic_clip(ClipSpec("pan", 21, SMALL, faults=faults))).video_path
    clean = Clip.load(synthetic_clip(ClipSpec("pan", 21, SMALL))).video_path
    size = (320, 180)
    gaps = [decode_gap(v, size, True) for v in (blocky, clean)]
    assert gaps[0] > 1.5 and gaps[1] < 0.5 and gaps[0] > rotation.MAX_SYNC_GAP > gaps[1], gaps
    assert rotation.sync_sigma(blocky, size) == rotation.SYNC_SIGMA
    assert rotation.sync_sigma(clean, size) == 0.0


def test_a_missing_video_is_one_clear_line(tmp_path):
    from fwstab.errors import InputError
    from fwstab.motion.rotation import sync_sigma

    with pytest.raises(InputError, match=r"missing\.mp4: video file not found"):
        sync_sigma(tmp_path / "missing.mp4", (320, 180))


def test_the_models_sync_on_a_noisy_video_is_the_classical_one(dark, tmp_path, monkeypatch):
    """The preparation's frames are not smoothed: on the noisy video the model's sync decodes its own windows
    (the decode gap, which could not change that, not decoded), and its offset is ``gyroflow_default``'s to the
    last bit."""
    import fwstab.methods.model as model
    from fwstab.apps.stabilize import method_and_options
    from fwstab.data.source import load_source
    from fwstab.stabilize.api import synced_source

    gaps: list = []
    real = model.decode_gap
    monkeypatch.setattr(model, "decode_gap", lambda *a, **k: gaps.append(a) or real(*a, **k))

    offsets = []
    for name in ("gyroflow_default", "model"):
        method, opts = method_and_options([f"method={name}"])
        method.scratch = tmp_path / name
        src, _ = synced_source(load_source(dark), method, replace(opts, path_plot=False), [])
        offsets.append(src.time_offset)
        if name == "model":
            assert method.pairs is None and gaps == []  # the preparation measured no pair for the sync
    assert offsets[0] == offsets[1], offsets
