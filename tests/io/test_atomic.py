"""Atomic outputs (fwstab.io.atomic): a folder or file appears whole or not at all, an old output survives a
failed replacement, permissions are the umask's."""

from __future__ import annotations

import os
import stat

import pytest

from fwstab.errors import InputError
from fwstab.io.atomic import atomic_dir, atomic_file, only_names, remove_stale, write_text_atomic


def test_atomic_dir_success_failure_and_permissions(tmp_path):
    target = tmp_path / "a" / "out"
    with pytest.raises(ValueError), atomic_dir(target) as tmp:
        (tmp / "x.txt").write_text("partial")
        raise ValueError("interrupted")
    assert not target.exists() and os.listdir(tmp_path / "a") == []
    with atomic_dir(target) as tmp:
        assert tmp.parent == target.parent and tmp.name.startswith(".out.tmp-")
        (tmp / "x.txt").write_text("done")
        assert not target.exists()
    assert (target / "x.txt").read_text() == "done"
    assert os.listdir(tmp_path / "a") == ["out"]
    ref = tmp_path / "plain"
    ref.mkdir()
    assert stat.S_IMODE(target.stat().st_mode) == stat.S_IMODE(ref.stat().st_mode)
    # overwrite: the old folder is replaced only once the new one is complete
    with pytest.raises(InputError, match="output folder exists"), atomic_dir(target):
        pass
    ours = only_names({"x.txt", "y.txt"})  # what this writer produces: only such a folder is replaced
    with pytest.raises(ValueError), atomic_dir(target, overwrite=True, replaceable=ours) as tmp:
        (tmp / "y.txt").write_text("new")
        raise ValueError
    assert (target / "x.txt").read_text() == "done" and not (target / "y.txt").exists()
    with pytest.raises(InputError, match="holds files this step did not write"), atomic_dir(target, overwrite=True):
        pass  # the default: only an empty folder may be replaced
    with atomic_dir(target, overwrite=True, replaceable=ours) as tmp:
        (tmp / "y.txt").write_text("new")
    assert sorted(os.listdir(target)) == ["y.txt"] and os.listdir(tmp_path / "a") == ["out"]


def test_atomic_dir_restores_old_output_when_final_rename_fails(tmp_path, monkeypatch):
    target = tmp_path / "out"
    with atomic_dir(target) as tmp:
        (tmp / "v1").write_text("1")
    real_replace = os.replace

    def replace(src, dst):
        if ".tmp-" in str(src):
            raise OSError("rename failed")
        return real_replace(src, dst)

    monkeypatch.setattr(os, "replace", replace)
    ours = only_names({"v1", "v2"})
    with pytest.raises(OSError, match="rename failed"), atomic_dir(target, overwrite=True, replaceable=ours) as tmp:
        (tmp / "v2").write_text("2")
    monkeypatch.undo()
    assert os.listdir(target) == ["v1"] and os.listdir(tmp_path) == ["out"]


def test_atomic_file(tmp_path):
    target = tmp_path / "sub" / "data.yaml"
    with pytest.raises(KeyError), atomic_file(target) as tmp:
        assert tmp.suffix == ".yaml" and tmp.parent == target.parent
        tmp.write_text("partial")
        raise KeyError
    assert os.listdir(tmp_path / "sub") == []
    write_text_atomic(target, "a: 1\n")
    assert target.read_text() == "a: 1\n" and os.listdir(tmp_path / "sub") == ["data.yaml"]
    ref = tmp_path / "ref.txt"
    ref.write_text("x")
    assert stat.S_IMODE(target.stat().st_mode) == stat.S_IMODE(ref.stat().st_mode)
    with pytest.raises(InputError, match="output exists"), atomic_file(target, overwrite=False):
        pass
    write_text_atomic(target, "a: 2\n")
    assert target.read_text() == "a: 2\n"


def test_overwrite_never_replaces_a_folder_of_user_files_or_a_file(tmp_path):
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "thesis.tex").write_text("years of work")
    (mine / "x.txt").write_text("an earlier output")
    with pytest.raises(InputError, match="did not write"), atomic_dir(mine, True, only_names({"x.txt"})) as tmp:
        (tmp / "x.txt").write_text("new")
    assert (mine / "thesis.tex").read_text() == "years of work"
    f = tmp_path / "f"
    f.write_text("a file")
    with pytest.raises(InputError, match="not a folder"), atomic_dir(f, overwrite=True, replaceable=lambda p: True):
        pass
    assert f.read_text() == "a file" and sorted(os.listdir(tmp_path)) == ["f", "mine"]


def _dead_pid() -> int:
    import subprocess
    import sys

    p = subprocess.Popen([sys.executable, "-c", "pass"])
    p.wait()
    return p.pid


def test_temporaries_of_killed_runs_are_removed_by_the_next_run(tmp_path):
    dead, alive = _dead_pid(), os.getppid()
    out = tmp_path / "o.mp4"
    stale = [tmp_path / f".o.tmp-{dead}-abc123.mp4", tmp_path / f".o.tmp-{dead}.mp4"]
    kept = [tmp_path / f".o.tmp-{alive}-abc123.mp4", tmp_path / f".other.tmp-{dead}-abc123.mp4"]
    for p in stale + kept:
        p.write_bytes(b"partial")
    folder = tmp_path / "prep"
    stale_dirs = [tmp_path / f".prep.tmp-{dead}-0a0b0c", tmp_path / f".prep.old-{dead}"]
    for d in stale_dirs:
        d.mkdir()
        (d / "flow.npy").write_bytes(b"x" * 100)
    with atomic_file(out) as tmp:
        assert tmp.name.startswith(f".o.tmp-{os.getpid()}-")
        tmp.write_bytes(b"whole")
    assert out.read_bytes() == b"whole"
    assert not any(p.exists() for p in stale) and all(p.exists() for p in kept)
    assert sorted(p.name for p in remove_stale(folder, is_dir=True)) == sorted(d.name for d in stale_dirs)
    assert not any(d.exists() for d in stale_dirs)


def test_a_signal_between_creating_a_temporary_and_holding_it_leaves_nothing(tmp_path, monkeypatch, capsys):
    """SIGTERM lands in ``tmp_sibling`` after the file exists, before ``atomic_file`` holds it: no ``finally``
    knows the file, so the app's stop hook must remove it (and put the signal handlers back)."""
    import signal

    from fwstab.errors import Terminated, cli_errors

    real_close, fired = os.close, []

    def close_then_signal(fd):
        real_close(fd)
        if not fired:
            fired.append(fd)
            raise Terminated()

    handler = signal.getsignal(signal.SIGINT)
    monkeypatch.setattr(os, "close", close_then_signal)
    with pytest.raises(SystemExit) as stop, cli_errors(), atomic_file(tmp_path / "o.mp4"):
        raise AssertionError("not reached")
    monkeypatch.undo()
    assert fired and stop.value.code == 143
    assert os.listdir(tmp_path) == []
    assert capsys.readouterr().err.splitlines() == [
        "error: stopped by SIGTERM; the outputs of this run were not written"
    ]
    assert signal.getsignal(signal.SIGINT) is handler
    # a temporary moved into place is no longer listed: a later stop leaves the output alone
    with atomic_file(tmp_path / "o.txt") as tmp:
        tmp.write_text("kept")
    with pytest.raises(SystemExit), cli_errors():
        raise KeyboardInterrupt
    assert os.listdir(tmp_path) == ["o.txt"] and (tmp_path / "o.txt").read_text() == "kept"
