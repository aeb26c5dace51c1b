"""What a stabilize process loads: a classical run imports only what it needs (start-up time)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from fwstab.synth.generate import ClipSpec, VideoConfig


@pytest.fixture(scope="module")
def clip_dir(synthetic_clip) -> Path:
    return synthetic_clip(ClipSpec("open_space", 5, VideoConfig(width=640, height=360, fps=30.0, duration_s=0.5)))


def test_a_classical_run_imports_nothing_it_does_not_need(clip_dir, tmp_path):
    """The start-up cost of a gyroflow_default run: no lightning, scipy.ndimage, sympy (torch's symbolic
    shapes, pulled in by torch.broadcast_shapes on first use: ~0.45 s) or sklearn; matplotlib only for the plot."""
    code = (
        "import sys\n"
        "from fwstab.apps.stabilize import method_and_options\n"
        "from fwstab.stabilize.api import stabilize_source\n"
        "from dataclasses import replace\n"
        f"m, o = method_and_options(['method=gyroflow_default', 'time_offset=0.0'])\n"
        f"stabilize_source({str(clip_dir)!r}, m, {str(tmp_path / 'o.mp4')!r}, replace(o, path_plot=False))\n"
        "bad = [k for k in ('lightning', 'scipy.ndimage', 'sympy', 'sklearn', 'matplotlib') if k in sys.modules]\n"
        "print('IMPORTED', bad)\n"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr[-2000:]
    assert "IMPORTED []" in r.stdout, r.stdout
