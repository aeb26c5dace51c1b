"""``fwstab sync`` names the log's faults (saturation, dropouts) in one warning line, as stabilize's notes do."""

from __future__ import annotations

import subprocess
import sys
from dataclasses import replace

from fwstab.apps.hydra_app import compose_config
from fwstab.config import to_dataclass
from fwstab.synth.faults import FaultsConfig
from fwstab.synth.generate import ClipSpec, VideoConfig


def test_the_sync_app_names_the_logs_dropouts(synthetic_clip, tmp_path):
    faults = to_dataclass(
        FaultsConfig, compose_config("synthesize", ["synth/faults=dropouts"]).synth.faults, "synth.faults"
    )
    spec = replace(ClipSpec("sky", 5, VideoConfig(width=160, height=90, fps=30.0, duration_s=2.0)), faults=faults)
    clip = synthetic_clip(spec)
    r = subprocess.run(
        [sys.executable, "-m", "fwstab", "sync", f"clip={clip}", "clock=false", "motion/flow=farneback"],
        capture_output=True,
        text=True,
        cwd=tmp_path,
    )
    assert r.returncode == 0, r.stderr[-2000:]
    warned = [ln for ln in r.stderr.splitlines() if ln.startswith("warning:")]
    assert len(warned) == 1 and "imu.csv" in warned[0] and "dropout" in warned[0], r.stderr
    assert "repair=auto" in warned[0]
