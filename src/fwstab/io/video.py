"""Streaming video read/write with PyAV.

Frames are yielded one at a time (uint8 BGR ``(H, W, 3)`` by default) with their presentation time in
seconds; nothing holds the whole video. :class:`VideoWriter` encodes H.264 (libx264, yuv420p) to a temporary
file and renames it into place when closed without error.
"""

from __future__ import annotations

import functools
import math
import os
from collections.abc import Iterator
from dataclasses import dataclass
from fractions import Fraction
from pathlib import Path

import av
import numpy as np

from fwstab.errors import InputError
from fwstab.io.atomic import release, tmp_sibling


@dataclass(frozen=True)
class VideoInfo:
    path: str
    width: int
    height: int
    fps: Fraction  # average frame rate of the container's video stream
    n_frames: int  # from the container (0 if unknown; then counted by decoding)
    duration: float  # seconds
    codec: str
    has_audio: bool


def _open(path: Path) -> av.container.InputContainer:
    if not path.exists():
        raise InputError(path, "video file not found")
    if path.is_dir():
        raise InputError(path, "is a folder, a video file was expected")
    if path.stat().st_size == 0:
        raise InputError(path, "not a video: the file is empty")
    try:
        c = av.open(str(path))
    except (av.error.FFmpegError, OSError, UnicodeDecodeError) as err:
        what = getattr(err, "strerror", None) or str(err)
        raise InputError(path, f"not a readable video ({what})") from None
    if not c.streams.video:
        c.close()
        raise InputError(path, "no video stream in the file")
    return c


def display_rotation(c: av.container.InputContainer) -> int:
    """The display rotation of the first video stream (its display matrix, read from the first decoded frame;
    0 when none, or when the first frame does not decode: the decoder reports that later)."""
    try:
        frame = next(c.decode(video=0), None)
    except (av.error.FFmpegError, OSError, ValueError):
        return 0
    return int(round(float(getattr(frame, "rotation", 0) or 0))) % 360 if frame is not None else 0


def video_rotation(path: str | os.PathLike[str]) -> int:
    """The display rotation (deg, counter-clockwise, as PyAV's ``VideoFrame.rotation``; 0..359) players apply
    to ``path`` (decodes its first frame: not part of :func:`probe_video`, which stays decode-free)."""
    c = _open(Path(path))
    try:
        return display_rotation(c)
    finally:
        c.close()


def probe_video(path: str | os.PathLike[str]) -> VideoInfo:
    """Size, frame rate, frame count and duration of the first video stream."""
    path = Path(path)
    c = _open(path)
    try:
        s = c.streams.video[0]
        fps = s.average_rate or s.guessed_rate or Fraction(0)
        n = int(s.frames or 0)
        if s.duration is not None and s.time_base is not None:
            duration = float(s.duration * s.time_base)
        elif c.duration is not None:
            duration = c.duration / 1e6
        else:
            duration = n / float(fps) if fps else 0.0
        if n == 0 and fps:
            n = round(duration * float(fps))
        return VideoInfo(
            str(path),
            s.codec_context.width,
            s.codec_context.height,
            Fraction(fps),
            n,
            duration,
            s.codec_context.name,
            bool(c.streams.audio),
        )
    finally:
        c.close()


def iter_frames(
    path: str | os.PathLike[str], fmt: str = "bgr24", start: int = 0, stop: int | None = None
) -> Iterator[tuple[int, float, np.ndarray]]:
    """Yield ``(index, pts_seconds, image)`` for frames ``start <= index < stop``.

    ``fmt`` is a PyAV pixel format (``bgr24``, ``rgb24``, ``gray``). A frame that fails to decode raises
    :class:`InputError` naming the file and the frame index, and so does a stream that ends more than two
    frames before the duration its container declares (a truncated file whose index survived, e.g. an MP4
    written with ``faststart``), rather than silently yielding fewer frames.
    """
    path = Path(path)
    c = _open(path)
    try:
        s = c.streams.video[0]
        s.thread_type = "AUTO"
        tb = s.time_base
        fps = float(s.average_rate or s.guessed_rate or 0)
        i = -1
        last_t = float("nan")
        for frame in _decode(path, c, s, fps):
            i += 1
            t = float(frame.pts * tb) if frame.pts is not None else float("nan")
            last_t = t if math.isfinite(t) else last_t
            if i < start:
                continue
            if stop is not None and i >= stop:
                return
            yield i, t, frame.to_ndarray(format=fmt)
        _check_complete(path, s, i + 1, last_t)
    finally:
        c.close()


def plane_views(frame: av.VideoFrame) -> tuple[np.ndarray, ...]:
    """Writable numpy views ``(height, width)`` of a planar 8-bit frame's planes (no copy)."""
    out = []
    for p in frame.planes:
        buf = np.frombuffer(p, np.uint8)
        out.append(buf[: p.height * p.line_size].reshape(p.height, p.line_size)[:, : p.width])
    return tuple(out)


#: 8-bit formats whose first plane is the luma (read without a conversion)
_LUMA_FORMATS = {"yuv420p", "yuvj420p", "yuv422p", "yuvj422p", "yuv444p", "yuvj444p", "nv12", "nv21", "gray"}
#: limited-range luma (16..235) to full-range gray (0..255), as FFmpeg's ``gray`` conversion does
_LIMITED_TO_FULL = np.clip(np.round((np.arange(256) - 16) * (255.0 / 219.0)), 0, 255).astype(np.uint8)


def iter_luma(
    path: str | os.PathLike[str],
    size: tuple[int, int] | None = None,
    stop: int | None = None,
    prefetch: int = 8,
) -> Iterator[np.ndarray]:
    """Gray frames ``(h, w)`` uint8 of the first ``stop`` frames (None: all), for optical flow: the decoded
    luma plane read in place and mapped to full range (0..255) by a table (bit for bit FFmpeg's ``gray``
    conversion, which :func:`iter_frames` ``fmt="gray"`` runs), then resized to ``size = (w, h)`` with
    ``INTER_AREA`` when given. Decoding and resizing run in a background thread, ``prefetch`` frames ahead
    (:func:`fwstab.utils.prefetch.prefetched`), beside the consumer's work. Bad input raises as
    :func:`iter_frames` does."""
    from fwstab.utils.prefetch import prefetched

    return prefetched((g for g, _ in _luma_frames(Path(path), size, stop, None, "AUTO", True, False)), prefetch)


def iter_luma_rgb(
    path: str | os.PathLike[str],
    size: tuple[int, int] | None,
    rgb_size: tuple[int, int] | None,
    stop: int | None = None,
    prefetch: int = 8,
    threads: str = "AUTO",
    skip_loop_filter: bool = False,
) -> Iterator[tuple[np.ndarray, np.ndarray | None]]:
    """``(gray, rgb)`` per frame, for motion analysis: ``gray`` the luma plane resized to ``size = (w, h)``
    (``INTER_AREA``), then mapped to full range by :func:`iter_luma`'s table (the resize first: 1 ms less per
    1080p frame, within one level of FFmpeg's ``gray`` resized); ``rgb`` the frame as RGB ``(h, w, 3)`` uint8
    resized to ``rgb_size = (w, h)`` (None: not made). ``threads``: the decoder's ``thread_type`` (``"AUTO"``:
    frame threads; ``"SLICE"``: one thread, the cheapest in CPU when the consumer keeps the other core busy).
    ``skip_loop_filter``: the decoder skips H.264/HEVC deblocking (~17 % less decoding; the block edges it
    leaves are sub-pixel at a flow working size a few times smaller than the video)."""
    from fwstab.utils.prefetch import prefetched

    frames = _luma_frames(Path(path), size, stop, rgb_size, threads, False, skip_loop_filter)
    return prefetched(frames, prefetch)


def decode_gap(video, size: tuple[int, int], skip_loop_filter: bool, frames: int = 6) -> float:
    """Mean absolute difference (gray levels) between the first ``frames`` gray frames at ``size = (w, h)`` of a
    preparation's decode (:func:`iter_luma_rgb`, ``skip_loop_filter``) and of the sync's own
    (:func:`iter_luma`, as :func:`~fwstab.io.video_ranges.iter_luma_ranges` makes them); measured once per
    file version (the sync's smoothing and the model's preparation both ask)."""
    try:
        mtime = os.stat(video).st_mtime_ns
    except OSError:
        raise InputError(video, "video file not found") from None
    return _decode_gap(str(video), mtime, (int(size[0]), int(size[1])), bool(skip_loop_filter), int(frames))


@functools.lru_cache(maxsize=16)
def _decode_gap(video: str, mtime_ns: int, size: tuple[int, int], skip_loop_filter: bool, frames: int) -> float:
    prep = iter_luma_rgb(video, size, None, frames, threads="SLICE", skip_loop_filter=skip_loop_filter)
    own = iter_luma(video, size, frames)
    gaps = [np.abs(a.astype(np.int16) - b).mean() for (a, _), b in zip(prep, own, strict=True)]
    return float(np.mean(gaps)) if gaps else 0.0


def _luma_frames(
    path: Path, size, stop, rgb_size, threads: str, lut_first: bool, skip_loop_filter: bool
) -> Iterator[tuple[np.ndarray, np.ndarray | None]]:
    import cv2

    c = _open(path)
    try:
        s = c.streams.video[0]
        s.thread_type = threads
        if threads != "AUTO":
            s.codec_context.thread_count = 1
        if skip_loop_filter:
            s.codec_context.options = {"skip_loop_filter": "all"}
        fps = float(s.average_rate or s.guessed_rate or 0)
        n, last_t = 0, float("nan")
        for frame in _decode(path, c, s, fps):
            if stop is not None and n >= stop:
                return
            n += 1
            if frame.pts is not None:
                last_t = float(frame.pts * s.time_base)
            rgb = None
            if rgb_size is not None:
                rgb = cv2.resize(frame.to_ndarray(format="rgb24"), tuple(rgb_size), interpolation=cv2.INTER_AREA)
            yield luma_of(frame, size, lut_first), rgb
        _check_complete(path, s, n, last_t)
    finally:
        c.close()


def luma_of(frame: av.VideoFrame, size: tuple[int, int] | None, lut_first: bool = True) -> np.ndarray:
    """A decoded frame's gray image as :func:`iter_luma` (``lut_first``) or :func:`iter_luma_rgb` make it:
    the luma plane mapped to full range by a table and resized to ``size = (w, h)`` (``INTER_AREA``)."""
    import cv2

    if frame.format.name in _LUMA_FORMATS:
        y = plane_views(frame)[0]
        full = frame.format.name.startswith("yuvj") or frame.format.name == "gray"
        full = full or frame.color_range == 2  # AVCOL_RANGE_JPEG
    else:
        y, full = frame.to_ndarray(format="gray"), True
    resize = size is not None and (y.shape[1], y.shape[0]) != tuple(size)
    if lut_first or not resize:
        y = y.copy() if full else cv2.LUT(y, _LIMITED_TO_FULL)  # FFmpeg's gray, bit for bit
    if resize:
        y = cv2.resize(y, tuple(int(v) for v in size), interpolation=cv2.INTER_AREA)
        if not (lut_first or full):
            y = cv2.LUT(y, _LIMITED_TO_FULL)
    return y


def _decode(path: Path, c, s, fps: float) -> Iterator[av.VideoFrame]:
    """Decode packet by packet; an undecodable packet raises :class:`InputError` naming its frame index
    (display order, from its presentation time). The threaded decoder reports errors a few packets late, so
    the failing packet is located by a single-threaded pass (only on this error path)."""
    for pkt in c.demux(s):
        try:
            frames = pkt.decode()
        except av.error.FFmpegError as err:
            idx = _locate_bad_frame(path, fps)
            raise InputError(path, f"cannot decode frame {idx}: {err}") from None
        yield from frames


def _locate_bad_frame(path: Path, fps: float) -> int | str:
    try:
        with av.open(str(path)) as c:
            s = c.streams.video[0]
            s.thread_type = "NONE"
            t0 = s.start_time or 0
            n = 0
            for pkt in c.demux(s):
                try:
                    pkt.decode()
                except av.error.FFmpegError:
                    if pkt.pts is not None and fps > 0:
                        return int(round(float((pkt.pts - t0) * s.time_base) * fps))
                    return n
                n += 1
    except av.error.FFmpegError:
        pass
    return "?"


def _check_complete(path: Path, s: av.video.stream.VideoStream, n_decoded: int, last_t: float) -> None:
    """Raise when the decoded frames end well before the stream's declared end (``start + duration``)."""
    fps = float(s.average_rate or 0)
    if s.duration is None or s.time_base is None or fps <= 0:
        return
    end = float(((s.start_time or 0) + s.duration) * s.time_base)
    if n_decoded == 0:
        raise InputError(path, f"no decodable video frame (the container declares {end:.3f} s): truncated?")
    if math.isfinite(last_t) and last_t + 1.0 / fps < end - 2.0 / fps:
        raise InputError(
            path,
            f"video stream ends after {n_decoded} frames at {last_t:.3f} s but the container declares "
            f"{end:.3f} s ({s.frames} frames): truncated file?",
        )


class VideoWriter:
    """H.264 writer; use as a context manager. The file appears at ``path`` only after a clean close.

    ``fps`` may be a Fraction (kept exactly: 60000/1001 stays NTSC). Frames are uint8 BGR ``(H, W, 3)``.
    """

    def __init__(
        self,
        path: str | os.PathLike[str],
        width: int,
        height: int,
        fps: Fraction | float,
        crf: int = 18,
        preset: str = "veryfast",
        codec: str = "libx264",
        pix_fmt: str = "yuv420p",
        overwrite: bool = True,
    ) -> None:
        self.path = Path(path)
        if self.path.exists() and not overwrite:
            raise InputError(self.path, "output exists (pass overwrite=true to replace it)")
        self.width, self.height = int(width), int(height)
        if pix_fmt.startswith(("yuv420", "yuvj420", "nv12")) and (self.width % 2 or self.height % 2):
            raise ValueError(f"{pix_fmt} needs an even width and height, got {self.width}x{self.height}")
        rate = Fraction(fps).limit_denominator(1001) if not isinstance(fps, Fraction) else fps
        self._c = None
        self._tmp = tmp_sibling(self.path, is_dir=False)
        try:
            self._c = av.open(str(self._tmp), mode="w", format=_format_for(self.path))
            self._s = self._c.add_stream(codec, rate=rate)
            self._s.width, self._s.height, self._s.pix_fmt = self.width, self.height, pix_fmt
            if codec in ("libx264", "libx265"):
                self._s.options = {"crf": str(crf), "preset": preset}
        except BaseException:
            if self._c is not None:
                self._c.close()
                self._c = None
            self._tmp.unlink(missing_ok=True)
            release(self._tmp)
            raise
        self.frames = 0

    def write(self, image: np.ndarray, fmt: str = "bgr24") -> None:
        if image.shape[0] != self.height or image.shape[1] != self.width:
            got = f"{image.shape[1]}x{image.shape[0]}"
            raise ValueError(f"frame is {got}, writer is {self.width}x{self.height}")
        frame = av.VideoFrame.from_ndarray(np.ascontiguousarray(image), format=fmt)
        if frame.format.name != self._s.pix_fmt:
            # swscale's default (inexact) rounding shifts levels: BGR gray 255 came back as (250, 253, 251).
            frame = frame.reformat(format=self._s.pix_fmt, interpolation=_CONVERT)
        for pkt in self._s.encode(frame):
            self._c.mux(pkt)
        self.frames += 1

    def close(self, ok: bool = True) -> None:
        if self._c is None:
            return
        done = False
        try:
            if ok and self.frames == 0:
                raise ValueError(f"{self.path}: no frames were written (an empty video is unreadable)")
            if ok:
                for pkt in self._s.encode():
                    self._c.mux(pkt)
            self._c.close()
            done = ok
        finally:
            if not done:
                try:
                    self._c.close()  # a no-op when already closed
                except av.error.FFmpegError:
                    pass
            self._c = None
            if done:
                os.replace(self._tmp, self.path)
            else:
                self._tmp.unlink(missing_ok=True)
            release(self._tmp)

    def __enter__(self) -> VideoWriter:
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        self.close(ok=exc_type is None)


_CONVERT = av.video.reformatter.Interpolation.BILINEAR | av.video.reformatter.Interpolation.ACCURATE_RND


def _format_for(path: Path) -> str:
    ext = path.suffix.lower()
    return {".mp4": "mp4", ".m4v": "mp4", ".mov": "mov", ".mkv": "matroska", ".avi": "avi"}.get(ext, "mp4")


def container_frame_times(path: str | os.PathLike[str]) -> tuple[np.ndarray, Fraction]:
    """Presentation times ``(N,)`` (s, as decoded frames report them) and the average frame rate of the first
    video stream, from its packets (no decoding)."""
    probe_video(path)  # one-line errors for missing / unreadable files
    with av.open(str(path)) as c:
        s = c.streams.video[0]
        tb = s.time_base
        pts = sorted(p.pts for p in c.demux(s) if p.pts is not None and p.size > 0)
        rate = Fraction(s.average_rate or s.guessed_rate or 0)
    if not pts:
        raise InputError(path, "no video frames")
    t = np.asarray(pts, dtype=np.float64) * float(tb)
    dup = np.flatnonzero(np.diff(t) <= 0)
    if dup.size:
        raise InputError(
            path,
            f"{dup.size} frame(s) share a timestamp with the frame before (first: frame {int(dup[0]) + 1} at "
            f"{t[dup[0]]:.4f} s): a variable-frame-rate file fwstab cannot time; re-encode it at a constant rate "
            "(e.g. ffmpeg -i in.mp4 -fps_mode cfr out.mp4)",
        )
    return t, rate
