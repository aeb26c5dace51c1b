"""What a stabilize process loads: a classical run imports only what it needs (start-up time)."""

from __future__ import annotations

import os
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


def _app_code(clip: Path, out: Path, overrides: list[str]) -> str:
    """``fwstab stabilize`` as its command line runs it (``python -m fwstab.stabilize``, Hydra and all), printing at
    exit the modules of ``sys.argv[1:]`` it loaded."""
    argv = ["fwstab.stabilize", f"input={clip}", f"out={out}", "path_plot=false", "hydra.output_subdir=null"]
    argv += [f"hydra.run.dir={out.parent / 'hydra'}", *overrides]
    return (
        "import atexit, runpy, sys\n"
        "heavy = sys.argv[1:]\n"
        "atexit.register(lambda: print('IMPORTED', sorted({k.split('.')[0] for k in sys.modules} & set(heavy)), "
        "[k for k in ('scipy', 'matplotlib') if k in sys.modules]))\n"
        f"sys.argv = {argv!r}\n"
        "runpy.run_module('fwstab.stabilize', run_name='__main__')\n"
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
    """A classical run (the whole-clip path and the streamed one, through the app's command line) warps without
    torch: the camera models, the gyro integration, the coarse maps, the zoom are numpy
    (:mod:`fwstab.geometry.xp`), and the app's one torch thread is set only if torch is ever imported. Nor
    lightning, kornia, sympy (torch's symbolic shapes) or sklearn; nor scipy (~0.2 s), which only the gyro repair's
    solve needs, for a log with faults; matplotlib only for the plot."""
    out = tmp_path / "o.mp4"
    env = {k: v for k, v in os.environ.items() if k != "OMP_NUM_THREADS"}  # the app then sets torch's threads
    code = _app_code(clip_dir, out, overrides)
    r = subprocess.run([sys.executable, "-c", code, *HEAVY], capture_output=True, text=True, timeout=120, env=env)
    assert r.returncode == 0, r.stderr[-2000:]
    assert out.exists() and out.with_name("o.path.npz").exists()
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
