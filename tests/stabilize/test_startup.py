"""What a stabilize process loads: a classical run imports only what it needs (start-up time)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from fwstab.synth.generate import ClipSpec, VideoConfig

#: what a classical run must not load: torch (~0.75 s of a start) and what comes with it or the training code
HEAVY = ("torch", "kornia", "lightning", "sympy", "sklearn")


@pytest.fixture(scope="module")
def clip_dir(synthetic_clip) -> Path:
    return synthetic_clip(ClipSpec("open_space", 5, VideoConfig(width=640, height=360, fps=30.0, duration_s=0.5)))


def _run(code: str) -> str:
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr[-2000:]
    return r.stdout


def _stabilize_code(clip: Path, out: Path, overrides: list[str], path_plot: bool = False) -> str:
    return (
        "import sys\n"
        "from dataclasses import replace\n"
        "from fwstab.apps.stabilize import method_and_options\n"
        "from fwstab.stabilize.api import stabilize_source\n"
        f"m, o = method_and_options({overrides!r})\n"
        f"r = stabilize_source({str(clip)!r}, m, {str(out)!r}, replace(o, path_plot={path_plot}))\n"
        "print('FRAMES', r.stats.frames)\n"
        "print('IMPORTED', sorted({k.split('.')[0] for k in sys.modules} & set(sys.argv[1:])), "
        "[k for k in ('scipy.ndimage', 'matplotlib') if k in sys.modules])\n"
    )


@pytest.mark.parametrize(
    "overrides",
    [
        ["method=gyroflow_default", "time_offset=0.0"],
        ["method=causal", "stream_path=true", "time_offset=0.0"],
    ],
    ids=["gyroflow_default", "causal-streamed"],
)
def test_a_classical_run_imports_nothing_it_does_not_need(clip_dir, tmp_path, overrides):
    """A classical run (the whole-clip path and the streamed one) warps without torch: the camera models, the
    gyro integration, the coarse maps, the zoom are numpy (:mod:`fwstab.geometry.xp`). Nor lightning, kornia,
    sympy (torch's symbolic shapes) or sklearn, scipy.ndimage; matplotlib only for the plot."""
    code = _stabilize_code(clip_dir, tmp_path / "o.mp4", overrides)
    r = subprocess.run([sys.executable, "-c", code, *HEAVY], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr[-2000:]
    assert "FRAMES 15" in r.stdout, r.stdout
    assert "IMPORTED [] []" in r.stdout, r.stdout


def test_the_app_imports_without_torch_and_its_import_time():
    """``import fwstab.apps.stabilize`` loads none of :data:`HEAVY`; its import time is printed (the target is
    < 0.5 s on an idle machine; not asserted: the test machine is shared)."""
    out = _run(
        "import sys, time\n"
        "t0, c0 = time.perf_counter(), time.process_time()\n"
        "import fwstab.apps.stabilize\n"
        "dt, cpu = time.perf_counter() - t0, time.process_time() - c0\n"
        f"print('HEAVY', sorted({{k.split('.')[0] for k in sys.modules}} & {set(HEAVY)!r}))\n"
        "print(f'IMPORT_S {dt:.3f} {cpu:.3f}')\n"
    )
    assert "HEAVY []" in out, out
    seconds, cpu = (float(v) for v in out.split("IMPORT_S")[1].split())
    print(f"import fwstab.apps.stabilize: {seconds:.3f} s wall, {cpu:.3f} s CPU (target < 0.5 s on an idle machine)")
    assert 0.0 < cpu and 0.0 < seconds < 60.0
