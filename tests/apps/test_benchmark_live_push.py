"""``fwstab benchmark live-push``: the live model's calls of one replay replayed alone per variant, on a tiny clip."""

from __future__ import annotations

from fwstab.apps.hydra_app import compose_config
from fwstab.synth.generate import ClipSpec, VideoConfig


def test_every_variant_replays_the_same_path_and_is_timed(synthetic_clip, capsys):
    from fwstab.benchmark.live_push import benchmark_live_push

    clip = synthetic_clip(ClipSpec("pan", 4, VideoConfig(width=160, height=90, fps=60.0, duration_s=1.0)))
    rows = benchmark_live_push(compose_config("benchmark_live_push", [f"clip={clip}", "repeats=1"]))
    assert [r["variant"] for r in rows] == ["rerun", "kept", "together", "worker"]
    for r in rows:
        assert 0 < r["median_ms"] <= r["p99_ms"] and r["cpu_ms"] > 0, r
        assert r["vs_first_deg"] < 1e-5, r  # the same path to float rounding
    assert "ModelPath alone: 60 frames" in capsys.readouterr().out
