"""The ``ffmpeg`` command-line tool, for what runs it (``method=vidstab``, the throughput benchmark's baseline).

A fresh machine often has no system ffmpeg; the ``imageio-ffmpeg`` package (a dependency) ships a static
build with libx264 and libvidstab. :func:`ffmpeg_candidates` lists the system ``ffmpeg`` on the PATH first
(what a user compares with), then that build; :func:`find_ffmpeg` returns the first that has the filters a
caller needs.
"""

from __future__ import annotations

import functools
import shutil
import subprocess


def bundled_ffmpeg() -> str | None:
    """imageio-ffmpeg's static ffmpeg (None when the package or its binary is missing)."""
    try:
        import imageio_ffmpeg
    except ImportError:
        return None
    try:
        return str(imageio_ffmpeg.get_ffmpeg_exe())
    except RuntimeError:  # the package without a binary for this platform
        return None


def ffmpeg_candidates(name: str = "ffmpeg") -> list[str]:
    """Executables to try for ``name``: it as given (a path, or looked up on the PATH), then — when ``name`` is
    the plain ``ffmpeg`` — the bundled build."""
    found = [exe for exe in [shutil.which(name)] if exe]
    if name == "ffmpeg":
        found += [exe for exe in [bundled_ffmpeg()] if exe and exe not in found]
    return found


@functools.lru_cache(maxsize=16)
def ffmpeg_filters(exe: str) -> frozenset[str]:
    """The filter names ``exe -filters`` lists (empty when it cannot run)."""
    try:
        r = subprocess.run([exe, "-hide_banner", "-filters"], capture_output=True, text=True, timeout=30)
    except (OSError, subprocess.TimeoutExpired):
        return frozenset()
    names = set()
    for line in r.stdout.splitlines():
        parts = line.split()
        if len(parts) >= 3 and "->" in parts[2]:
            names.add(parts[1])
    return frozenset(names)


def find_ffmpeg(name: str = "ffmpeg", filters: tuple[str, ...] = ()) -> tuple[str | None, str]:
    """``(executable, why)``: the first candidate of :func:`ffmpeg_candidates` with every filter in
    ``filters``; ``(None, reason)`` when none has them."""
    cands = ffmpeg_candidates(name)
    if not cands:
        return None, f"{name!r} not found on the PATH" + (
            " and imageio-ffmpeg has no ffmpeg" if name == "ffmpeg" else ""
        )
    for exe in cands:
        if set(filters) <= ffmpeg_filters(exe):
            return exe, exe
    return None, f"{', '.join(cands)} lack the filter(s) {', '.join(filters)}"
