"""fwstab benchmark throughput on a tiny clip: one stabilize job per warp kernel against the baseline."""

from __future__ import annotations

import pytest
from hydra import compose, initialize_config_module

from fwstab.benchmark.throughput import benchmark
from fwstab.errors import InputError
from fwstab.synth.generate import ClipSpec, VideoConfig
from fwstab.warp.backends import native

N = 12


@pytest.fixture(scope="module")
def clip_dir(synthetic_clip):
    return synthetic_clip(ClipSpec("pan", 3, VideoConfig(width=320, height=180, fps=30.0, duration_s=N / 30.0)))


def _run(overrides):
    with initialize_config_module("fwstab.conf", version_base="1.3"):
        return benchmark(compose("benchmark_throughput", overrides=overrides))


def test_one_stabilize_job_per_kernel(clip_dir, tmp_path, capsys):
    if not native.available():
        pytest.skip("fwstab.warp._kernel is not built (no C compiler)")
    base = [f"clip={clip_dir}", f"work_dir={tmp_path}", "isolate=false"]
    s = _run([*base, "kernels=[native,opencv]", "stabilize_overrides=['sync=meta']"])
    assert set(s) == {"baseline", "stabilize:native", "stabilize:opencv", "runs"}
    for job in ("stabilize:native", "stabilize:opencv"):
        st = s[job]
        assert st["frames"] == N and st["fps"] > 0 and st["loop_cpu_ms"] > 0 and len(st["ratios"]) == 1
        assert st["ratio"] == pytest.approx(st["fps"] / s["baseline"]["fps"])
    assert s["stabilize:native"]["kernel"].startswith("native (") and s["stabilize:opencv"]["kernel"] == "opencv"
    out = capsys.readouterr().out
    assert "native (" in out and "opencv kernel: ratio" in out and "x baseline" in out
    assert not list(tmp_path.glob("*.mp4"))  # the jobs' outputs are deleted
    with pytest.raises(InputError, match="distinct"):
        _run([*base, "kernels=[native,native]"])


def test_whole_processes_against_the_ffmpeg_cli(clip_dir, tmp_path, capsys):

    from fwstab.io.ffmpeg import find_ffmpeg

    exe, why = find_ffmpeg()
    if exe is None:
        pytest.skip(f"no ffmpeg CLI: {why}")
    base = [f"clip={clip_dir}", f"work_dir={tmp_path}", "process=true", "loop=false", "repeats=2"]
    s = _run([*base, "process_jobs=[offset_known]"])["process"]
    assert set(s) == {"ffmpeg", "offset_known", "runs"} and len(s["runs"]["offset_known"]) == 2
    st = s["offset_known"]
    assert st["seconds"] > 0 and st["max_rss_mb"] > 50 and len(st["ratios"]) == 2
    runs = zip(s["runs"]["ffmpeg"], s["runs"]["offset_known"], strict=True)
    assert st["ratios"] == [b["seconds"] / r["seconds"] for b, r in runs]
    out = capsys.readouterr().out
    assert "whole process" in out and "stabilize, offset known" in out and "x the ffmpeg CLI" in out
    assert not list(tmp_path.glob("process-*"))  # outputs (and their plots) deleted
    with pytest.raises(InputError, match="unknown job"):
        _run([*base, "process_jobs=[fast]"])


def test_a_process_job_reports_its_own_peak_memory(tmp_path):
    """The launcher forks the job from a small process: a job that allocates ~200 MB reports about that, a
    trivial job a few MB, however large the benchmarking process itself is (a child forked from it
    directly counts its pages up to the exec)."""
    import sys

    from fwstab.benchmark.process import _timed

    ballast = bytearray(400 * 2**20)
    ballast[::4096] = b"x" * len(ballast[::4096])  # touched: resident in this process
    code = "x = bytearray(200 * 2**20); x[::4096] = b'a' * len(x[::4096])"
    wall, cpu, rss = _timed([sys.executable, "-c", code], tmp_path)
    assert 200 < rss < 300 and wall >= cpu * 0.5 > 0
    assert _timed(["true"], tmp_path)[2] < 50
    with pytest.raises(InputError, match="exit 3"):
        _timed([sys.executable, "-c", "raise SystemExit(3)"], tmp_path)
    del ballast
