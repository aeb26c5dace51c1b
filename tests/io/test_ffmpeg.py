"""The ffmpeg CLI lookup: the system one first, the bundled imageio-ffmpeg build when it lacks a filter."""

from __future__ import annotations

import os
import stat

import pytest

from fwstab.io import ffmpeg as F


def _fake(dir_, filters: list[str]):
    exe = dir_ / "ffmpeg"
    rows = "\n".join(f" ... {f} V->V  a filter" for f in filters)
    exe.write_text(f"#!/bin/sh\ncat <<'X'\nFilters:\n{rows}\nX\n")
    exe.chmod(exe.stat().st_mode | stat.S_IEXEC)
    return str(exe)


def test_the_system_ffmpeg_first_and_the_bundled_one_for_what_it_lacks(tmp_path, monkeypatch):
    bundled = F.bundled_ffmpeg()
    if bundled is None:
        pytest.skip("imageio-ffmpeg has no ffmpeg binary here")
    system = _fake(tmp_path, ["scale", "hflip"])
    monkeypatch.setenv("PATH", f"{tmp_path}{os.pathsep}{os.environ['PATH']}")
    F.ffmpeg_filters.cache_clear()
    assert F.ffmpeg_candidates() == [system, bundled]
    assert F.find_ffmpeg(filters=("scale",)) == (system, system)
    exe, _ = F.find_ffmpeg(filters=("vidstabdetect", "vidstabtransform"))
    assert exe == bundled  # the bundled build has libvidstab
    assert {"vidstabdetect", "vidstabtransform", "scale"} <= F.ffmpeg_filters(bundled)


def test_a_named_ffmpeg_that_does_not_exist_is_a_reason_not_a_crash():
    exe, why = F.find_ffmpeg("/nonexistent/ffmpeg", ("vidstabdetect",))
    assert exe is None and "'/nonexistent/ffmpeg' not found on the PATH" == why
