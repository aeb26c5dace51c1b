"""torch's thread count set before torch is imported (the apps' one thread, for a process that may never load it)."""

from __future__ import annotations

import os
import subprocess
import sys


def _run(code: str) -> str:
    env = {k: v for k, v in os.environ.items() if k not in ("OMP_NUM_THREADS", "MKL_NUM_THREADS")}
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, env=env)
    assert r.returncode == 0, r.stderr[-2000:]
    return r.stdout


def test_the_count_applies_when_torch_is_imported_later():
    out = _run(
        "import sys\n"
        "from fwstab.utils.torch_threads import limit_torch_threads\n"
        "limit_torch_threads(5)\n"
        "limit_torch_threads(3)\n"  # the last call wins, one hook
        "print('LOADED', 'torch' in sys.modules)\n"
        "import torch, importlib.resources\n"
        "print('THREADS', torch.get_num_threads(), type(sys.meta_path[0]).__name__ != '_OnTorchImport')\n"
        "print('FILES', importlib.resources.files('torch').joinpath('__init__.py').is_file())\n"
        "limit_torch_threads(2)\n"
        "print('NOW', torch.get_num_threads())\n"
    )
    assert "LOADED False" in out and "THREADS 3 True" in out and "FILES True" in out and "NOW 2" in out, out
