"""``fwstab benchmark live-gaps``: the live real camera across an IMU gap against the truth, per row."""

from __future__ import annotations

import pytest
from hydra import compose, initialize_config_module

from fwstab.benchmark.live_gaps import benchmark_live_gaps
from fwstab.errors import InputError
from fwstab.synth.generate import ClipSpec, VideoConfig


def _cfg(overrides):
    with initialize_config_module("fwstab.conf", version_base="1.3"):
        return compose("benchmark_live_gaps", overrides=overrides)


def test_the_rows_score_the_gap_against_the_truth(synthetic_clip, tmp_path):
    """A 1.5 s clip losing 0.3 s of its log from 0.5 s: the rate interpolation is 8.3 deg off after the gap, the
    flow's bridge 1.3 (192 px), each gap frame bridged; the JSON written."""
    clip = synthetic_clip(ClipSpec("roll", 21, VideoConfig(width=192, height=108, fps=60.0, duration_s=1.5)))
    rows = "rows=[{name: held, imu_bridge: false},{name: flow}]"
    res = benchmark_live_gaps(_cfg([f"clips=[{clip}]", "gap_at=0.5", rows, f"out={tmp_path / 'g.json'}"]))
    held, flow = res["rows"]
    assert held["after_deg"] > 5.0 and held["bridged"] == 0 and held["clips"][0]["clip"] == clip.name
    assert flow["after_deg"] < 1.6 and flow["inside_deg"] < 1.6 and 18 <= flow["bridged"] <= 21
    assert flow["vs_gyro_deg"] < 1.6 and flow["cpu_ms"] > 0 and (tmp_path / "g.json").exists()
    with pytest.raises(InputError, match="a row is"):
        benchmark_live_gaps(_cfg([f"clips=[{clip}]", "rows=[{name: x, zoom: 2}]"]))
