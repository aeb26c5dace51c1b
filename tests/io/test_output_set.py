"""A run's outputs claimed at the start and committed together: a second run on the same outputs is refused
while the first runs, a failure anywhere leaves no output, a killed run's temporaries go with the next run."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

from fwstab.errors import InputError
from fwstab.io.atomic import OutputSet


def test_staged_files_appear_together_at_commit(tmp_path):
    a, b = tmp_path / "o.mp4", tmp_path / "o.path.npz"
    with OutputSet([a, None, b]) as outs:
        outs.stage(a).write_bytes(b"video")
        outs.stage(b).write_bytes(b"path")
        assert not a.exists() and not b.exists() and outs.lock.is_file()
        outs.commit()
    assert a.read_bytes() == b"video" and b.read_bytes() == b"path"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["o.mp4", "o.path.npz"]  # lock, temporaries gone


def test_a_failure_before_the_commit_leaves_nothing_and_keeps_an_old_output(tmp_path):
    a, b = tmp_path / "o.mp4", tmp_path / "o.path.png"
    b.write_bytes(b"previous plot")
    with pytest.raises(OSError, match="No space left"), OutputSet([a, b]) as outs:
        outs.stage(a).write_bytes(b"video")
        outs.scratch().joinpath("model").mkdir()
        raise OSError(28, "No space left on device")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["o.path.png"] and b.read_bytes() == b"previous plot"


def test_a_second_run_on_the_same_outputs_is_refused_while_the_first_runs(tmp_path):
    a = tmp_path / "o.mp4"
    holder = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(30)"])
    try:
        (tmp_path / ".o.mp4.lock").write_text(str(holder.pid))
        with pytest.raises(InputError, match=rf"another fwstab run \(process {holder.pid}\) is writing"):
            OutputSet([a]).__enter__()
    finally:
        holder.kill()
        holder.wait()
    with OutputSet([a]) as outs:  # its process is gone: the lock is taken over
        assert outs.lock.read_text() == str(os.getpid())


def test_a_killed_runs_scratch_is_removed_by_the_next_run(tmp_path):
    a = tmp_path / "o.mp4"
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    stale = tmp_path / f".o.mp4.work.tmp-{dead.pid}-abcdef"
    (stale / "model").mkdir(parents=True)
    (stale / "model" / "flow.npy").write_bytes(b"0" * 1000)
    with OutputSet([a]):
        pass
    assert not stale.exists()
