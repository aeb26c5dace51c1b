"""Chosen frame ranges of a video, decoded without the rest: seek to the keyframe at or before each range.

:func:`packet_index` demuxes the packets (no decoding) for every frame's presentation time and the keyframes
(display indices); :func:`iter_luma_ranges` then decodes frame ranges ``[start, stop)`` as
:func:`fwstab.io.video.iter_luma` would (the same decoder threads and the same luma conversion, bit for bit),
seeking to the keyframe at or before a range's start unless going on decoding from where the previous range
stopped is no more work, so no frame is decoded twice. A range that starts at a keyframe decodes nothing
outside itself; :func:`window_starts` picks such starts.
"""

from __future__ import annotations

import os
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path

import av
import numpy as np

from fwstab.errors import InputError
from fwstab.io.video import _check_complete, _decode, _open, luma_of


@dataclass(frozen=True)
class PacketIndex:
    """The video stream's frames in display order: ``pts`` (stream time-base units, increasing) and the
    display indices of its keyframes (increasing; the first frame is one in any decodable stream); ``pixels``:
    the coded frame's width x height (0: unknown)."""

    pts: np.ndarray  # (N,) int64
    keyframes: np.ndarray  # (K,) int64
    time_base: float
    pixels: int = 0

    @property
    def n_frames(self) -> int:
        return len(self.pts)

    def keyframe_at_or_before(self, index: int) -> int:
        """The last keyframe with a display index ``<= index`` (0 when none is: decoding starts there)."""
        k = int(np.searchsorted(self.keyframes, int(index), side="right")) - 1
        return int(self.keyframes[k]) if k >= 0 else 0


def packet_index(path: str | os.PathLike[str]) -> PacketIndex:
    """Every frame's presentation time and the keyframes of the first video stream, from its packets."""
    path = Path(path)
    c = _open(path)
    try:
        s = c.streams.video[0]
        pts, key = [], []
        for p in c.demux(s):
            if p.pts is not None and p.size > 0:
                pts.append(int(p.pts))
                key.append(bool(p.is_keyframe))
        tb = float(s.time_base)
        pixels = int(s.codec_context.width or 0) * int(s.codec_context.height or 0)
    except av.error.FFmpegError as err:
        raise InputError(path, f"unreadable video packets ({err})") from None
    finally:
        c.close()
    if not pts:
        raise InputError(path, "no video frames")
    order = np.argsort(np.asarray(pts, dtype=np.int64), kind="stable")
    p = np.asarray(pts, dtype=np.int64)[order]
    k = np.flatnonzero(np.asarray(key, dtype=bool)[order]).astype(np.int64)
    return PacketIndex(p, k, tb, pixels)


def window_starts(index: PacketIndex, wanted: Sequence[int]) -> list[int]:
    """Each wanted start moved back to the keyframe at or before it (duplicates dropped, order kept): windows
    that start there decode no frame outside themselves."""
    out: list[int] = []
    for w in wanted:
        k = index.keyframe_at_or_before(int(w))
        if k not in out:
            out.append(k)
    return sorted(out)


def merged_ranges(ranges: Sequence[tuple[int, int]]) -> list[tuple[int, int]]:
    """Sorted, non-empty, overlapping or touching ranges joined."""
    out: list[list[int]] = []
    for a, b in sorted((int(a), int(b)) for a, b in ranges if int(b) > int(a)):
        if out and a <= out[-1][1]:
            out[-1][1] = max(out[-1][1], b)
        else:
            out.append([a, b])
    return [(a, b) for a, b in out]


def iter_luma_ranges(
    path: str | os.PathLike[str],
    ranges: Sequence[tuple[int, int]],
    size: tuple[int, int] | None = None,
    index: PacketIndex | None = None,
    prefetch: int = 8,
) -> Iterator[tuple[int, np.ndarray]]:
    """``(frame index, gray)`` of every frame in ``ranges`` (``[start, stop)`` display indices; merged and
    sorted first), gray as :func:`fwstab.io.video.iter_luma` makes it. Decoding runs in a background thread
    ``prefetch`` frames ahead. ``index``: :func:`packet_index` of the file, when the caller has it."""
    from fwstab.utils.prefetch import prefetched

    path = Path(path)
    idx = packet_index(path) if index is None else index
    todo = [(a, min(b, idx.n_frames)) for a, b in merged_ranges(ranges) if a < idx.n_frames]
    return prefetched(_ranged(path, todo, size, idx), prefetch)


def _ranged(path: Path, ranges: list[tuple[int, int]], size, idx: PacketIndex) -> Iterator[tuple[int, np.ndarray]]:
    if not ranges:
        return
    c = _open(path)
    try:
        s = c.streams.video[0]
        s.thread_type = "AUTO"  # as iter_luma
        fps = float(s.average_rate or s.guessed_rate or 0)
        frames, nxt, last_t = None, -1, float("nan")
        for a, b in ranges:
            kf = idx.keyframe_at_or_before(a)
            if frames is None or not kf <= nxt <= a:  # seeking re-decodes less than going on
                if frames is not None:
                    frames.close()
                if frames is not None or kf > 0:
                    c.seek(int(idx.pts[kf]), stream=s, backward=True, any_frame=False)
                frames = _decode(path, c, s, fps)
                nxt = kf
            for frame in frames:
                i = int(np.searchsorted(idx.pts, int(frame.pts))) if frame.pts is not None else nxt
                nxt = i + 1
                if frame.pts is not None:
                    last_t = float(frame.pts) * idx.time_base
                if i >= a:
                    yield i, luma_of(frame, size, True)
                if i >= b - 1:
                    break
            else:
                if nxt < b:
                    _check_complete(path, s, nxt, last_t)
                    raise InputError(path, f"the video ended at frame {nxt}, before frame {b - 1} (of {idx.n_frames})")
        if frames is not None:
            frames.close()
    finally:
        c.close()
