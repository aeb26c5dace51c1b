"""Streaming decode -> warp -> encode with PyAV, overlapped in threads, bounded memory.

Threads (PyAV's decode / encode / mux and OpenCV's remap / resize release the GIL, so they overlap):

1. **decode**: demuxes the input (video and, when kept, audio packets in file order) and decodes the video
   with FFmpeg's own frame threads; frames stay 4:2:0 (``yuv420p`` / ``yuvj420p`` as decoded; other formats
   are converted to ``yuv420p``);
2. **maps**: computes each frame's coarse map (numpy) ahead of the warp (and, for the OpenCV kernel, upsamples
   it to the dense ``cv2.remap`` maps; see :mod:`fwstab.warp.backends`);
3. **warp**: warps the Y, U, V planes straight from the decoded frame's buffers into a new frame's buffers
   (no BGR conversion, no extra copies): the native kernel from the coarse map (:mod:`fwstab.warp.backends`),
   or ``cv2.remap`` with the dense maps;
4. the calling thread **encodes** (libx264 by default) and muxes video and audio packets.

Queues between the stages hold a few frames (``queue_size``), so memory does not grow with the clip length.
Timestamps: every output frame keeps its input presentation timestamp, in the input stream's time base,
and the output stream's frame rate is the input's; audio packets are remuxed unchanged (no re-encoding).
The output is written to a temporary name beside ``dst`` and renamed only when complete
(:func:`fwstab.io.atomic.atomic_file`): an interrupted or failed run leaves nothing at ``dst``.
"""

from __future__ import annotations

import contextlib
import queue
import sys
import threading
import time
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import av
import cv2
import numpy as np

from fwstab.errors import InputError
from fwstab.io.atomic import atomic_file
from fwstab.io.encoder import EncoderSettings
from fwstab.io.video import display_rotation, plane_views
from fwstab.warp.backends import PreparedWarp

_END = object()
#: maps computed ahead of the warp; a ring of MAPS_QUEUE + 2 map buffers is then never overwritten in use
#: (one being written, MAPS_QUEUE queued, one being used by the warp)
MAPS_QUEUE = 2
MAP_RING = MAPS_QUEUE + 3
#: encoders that copy a frame's pixels when it is sent (output frames can then be reused from a ring)
COPYING_ENCODERS = {"libx264", "libx265"}
#: audio codecs the MP4 / MOV muxer takes as they are (others are dropped with a note)
MP4_AUDIO = {"aac", "mp3", "ac3", "eac3", "alac", "opus", "flac", "mp2"}


@dataclass(frozen=True)
class TranscodeStats:
    frames: int
    seconds: float
    audio_packets: int
    out: Path
    side_by_side: Path | None
    notes: tuple[str, ...] = ()
    cpu_seconds: float = float("nan")  # the process's CPU time (all threads) while transcoding

    @property
    def fps(self) -> float:
        return self.frames / self.seconds if self.seconds > 0 else float("nan")


# --------------------------------------------------------------------------------------- plane views
def new_frame(width: int, height: int, pix_fmt: str, like: av.VideoFrame | None = None) -> av.VideoFrame:
    f = av.VideoFrame(width, height, pix_fmt)
    if like is not None:
        f.pts, f.time_base = like.pts, like.time_base
    return f


# ---------------------------------------------------------------------------------------- threading
class _Stage(threading.Thread):
    """A daemon thread running ``fn(put)``; ``put`` blocks on a bounded queue, aborting when ``stop`` is set.
    An exception ends the stage and is re-raised by the consumer."""

    def __init__(
        self, name: str, fn: Callable[[Callable[[Any], None]], None], stop: threading.Event, size: int
    ) -> None:
        super().__init__(name=name, daemon=True)
        self.fn, self.stop, self.q = fn, stop, queue.Queue(maxsize=max(1, size))
        self.error: BaseException | None = None

    def put(self, item: Any) -> None:
        while not self.stop.is_set():
            try:
                self.q.put(item, timeout=0.1)
                return
            except queue.Full:
                continue
        raise _Stopped

    def run(self) -> None:
        try:
            self.fn(self.put)
        except _Stopped:
            return
        except BaseException as err:  # handed to the consumer
            self.error = err
        with contextlib.suppress(_Stopped):
            self.put(_END)

    def items(self) -> Iterator[Any]:
        while True:
            try:
                item = self.q.get(timeout=0.1)
            except queue.Empty:
                if self.stop.is_set():
                    raise _Stopped from None
                if not self.is_alive() and self.q.empty():
                    if self.error is not None:
                        raise self.error from None
                    return
                continue
            if item is _END:
                if self.error is not None:
                    raise self.error
                return
            yield item


class _Stopped(Exception):
    pass


# ------------------------------------------------------------------------------------------- decode
def _decoder(src: Path, start: int, stop_at: int, audio: bool, window: tuple[float, float]):
    def run(put: Callable[[Any], None]) -> None:
        with av.open(str(src)) as c:
            vs = c.streams.video[0]
            vs.thread_type = "AUTO"
            streams = [vs] + ([c.streams.audio[0]] if audio and c.streams.audio else [])
            i = -1
            for pkt in c.demux(*streams):
                if pkt.stream.type == "audio":
                    if (
                        pkt.pts is not None
                        and pkt.size
                        and window[0] - 1e-6 <= float(pkt.pts * pkt.time_base) < window[1]
                    ):
                        put(("a", pkt))
                    continue
                try:
                    frames = pkt.decode()
                except av.error.FFmpegError as err:
                    raise InputError(src, f"cannot decode the video after frame {i}: {err}") from None
                for frame in frames:
                    i += 1
                    if i < start:
                        continue
                    if i >= stop_at:
                        return
                    if frame.format.name not in ("yuv420p", "yuvj420p"):
                        frame = frame.reformat(format="yuv420p")
                    put(("v", i, frame))
            if i + 1 < stop_at:
                raise InputError(src, f"the video decoded to {i + 1} frames, {stop_at} were expected")

    return run


# ------------------------------------------------------------------------------------------ encoder
class _Output:
    """One output file: H.264 video (+ remuxed audio)."""

    def __init__(
        self,
        path: Path,
        width: int,
        height: int,
        pix_fmt: str,
        rate,
        time_base,
        enc: EncoderSettings,
        audio_template=None,
        rotation: int = 0,
    ) -> None:
        fmt = {".mov": "mov", ".mkv": "matroska"}.get(path.suffix.lower(), "mp4")
        self.c = av.open(str(path), mode="w", format=fmt)
        try:
            self.v = self.c.add_stream(enc.codec, rate=rate)
            self.v.width, self.v.height, self.v.pix_fmt = width, height, pix_fmt
            if rotation:  # the input's display rotation, so players show the output as they show the input
                self.v.set_display_rotation(rotation)
            self.v.codec_context.time_base = time_base  # frames keep the input's timestamps exactly
            if enc.codec in ("libx264", "libx265"):
                self.v.options = {"crf": str(enc.crf), "preset": enc.preset}
            if enc.threads:
                self.v.codec_context.thread_count = int(enc.threads)
            # frame threads, as the ffmpeg CLI (PyAV's default SLICE makes x264 cut every frame into slices:
            # slower, and a different bitstream from the CLI's)
            self.v.codec_context.thread_type = "AUTO"
            self.a = self.c.add_stream_from_template(audio_template) if audio_template is not None else None
        except BaseException:
            self.c.close()
            raise
        self.frames = 0

    def video(self, frame: av.VideoFrame) -> None:
        self.c.mux(self.v.encode(frame))
        self.frames += 1

    def audio(self, pkt: av.Packet) -> None:
        pkt.stream = self.a
        self.c.mux(pkt)

    def close(self, ok: bool) -> None:
        try:
            if ok:
                self.c.mux(self.v.encode(None))
        finally:
            self.c.close()


def _side_by_side(a: av.VideoFrame, b: av.VideoFrame, w: int, h: int, pix_fmt: str) -> av.VideoFrame:
    """``a | b`` each resized to ``w x h`` (4:2:0 planes resized directly)."""
    out = new_frame(2 * w, h, pix_fmt, like=b)
    for dst, pa, pb in zip(plane_views(out), plane_views(a), plane_views(b), strict=True):
        half = dst.shape[1] // 2
        for d, p in ((dst[:, :half], pa), (dst[:, half:], pb)):
            if p.shape == d.shape:
                d[...] = p
            else:
                cv2.resize(p, (d.shape[1], d.shape[0]), dst=d, interpolation=cv2.INTER_AREA)
    return out


# ---------------------------------------------------------------------------------------- transcode
def transcode(
    src: str | Path,
    dst: str | Path,
    maps: Iterable[PreparedWarp] | None,
    *,
    out_size: tuple[int, int],
    frames: tuple[int, int],
    encoder: EncoderSettings | None = None,
    audio: bool = True,
    side_by_side: str | Path | None = None,
    side_by_side_scale: float = 0.5,
    overwrite: bool = False,
    queue_size: int = 4,
    progress: Callable[[int], None] | None = None,
    audio_window: tuple[float, float] | None = None,
    opencv_threads: int | None = 1,
    torch_threads: int | None = 1,
) -> TranscodeStats:
    """Decode frames ``frames = (start, stop)`` of ``src``, warp each with the next :class:`PreparedWarp` of
    ``maps`` (:func:`fwstab.warp.backends.prepare_stream`; None: no warp, a plain re-encode),
    encode to ``dst`` (``out_size = (w, h)``); optionally also
    ``side_by_side`` (input | output, each scaled by ``side_by_side_scale``, no audio). ``audio_window``:
    the audio packets kept, ``[t0, t1)`` s presentation time (default all: for a partial run, the span of
    the frames written). ``opencv_threads``: OpenCV's thread count while transcoding (restored after);
    1 by default: the stages already run in parallel, and OpenCV's own pool only competes with them (None:
    leave it); ``torch_threads`` likewise for torch's intra-op threads when torch is loaded (a learned method's
    process; the maps are numpy): OpenMP threads spin-waiting beside a busy decoder and encoder cost more CPU
    than they save."""
    src, dst = Path(src), Path(dst)
    encoder = EncoderSettings() if encoder is None else encoder
    torch = sys.modules.get("torch")  # not imported here: a classical run never loads it
    with (
        _threads(cv2.getNumThreads, cv2.setNumThreads, opencv_threads),
        _threads(torch.get_num_threads, torch.set_num_threads, torch_threads) if torch else contextlib.nullcontext(),
    ):
        start, stop_at = frames
        out_w, out_h = out_size
        if out_w % 2 or out_h % 2:
            raise InputError(None, f"output size must be even for 4:2:0 video, got {out_w}x{out_h}")
        notes: list[str] = []
        t0, c0 = time.perf_counter(), time.process_time()
        with av.open(str(src)) as probe:
            vs = probe.streams.video[0]
            rate = vs.average_rate or vs.guessed_rate
            tb = vs.time_base
            in_fmt = vs.codec_context.format.name if vs.codec_context.format else "yuv420p"
            rotation = display_rotation(probe)
            a_tpl = probe.streams.audio[0] if audio and probe.streams.audio else None
            if (
                a_tpl is not None
                and dst.suffix.lower() in (".mp4", ".m4v", ".mov", "")
                and a_tpl.codec_context.name not in MP4_AUDIO
            ):
                notes.append(f"audio ({a_tpl.codec_context.name}) not copied: the MP4 container does not take it")
                a_tpl = None
            pix_fmt = "yuvj420p" if in_fmt == "yuvj420p" else "yuv420p"
            border = (0, 128, 128) if pix_fmt == "yuvj420p" else (16, 128, 128)
            window = (-np.inf, np.inf) if audio_window is None else audio_window
            stop = threading.Event()
            dec = _Stage("decode", _decoder(src, start, stop_at, a_tpl is not None, window), stop, queue_size)
            stages = [dec]
            if maps is not None:
                map_stage = _Stage("maps", _feeder(maps), stop, MAPS_QUEUE)
                warp_stage = _Stage(
                    "warp",
                    _warper(
                        dec,
                        map_stage,
                        out_w,
                        out_h,
                        pix_fmt,
                        border,
                        side_by_side is not None,
                        queue_size + 3 if encoder.codec in COPYING_ENCODERS else 0,
                    ),
                    stop,
                    queue_size,
                )
                stages += [map_stage, warp_stage]
                source = warp_stage
            else:
                source = dec
            n_audio = 0
            sbs_path = Path(side_by_side) if side_by_side is not None else None
            with contextlib.ExitStack() as files:
                tmp = files.enter_context(atomic_file(dst, overwrite=overwrite))
                tmp_sbs = files.enter_context(atomic_file(sbs_path, overwrite=overwrite)) if sbs_path else None
                out = _Output(tmp, out_w, out_h, pix_fmt, rate, tb, encoder, a_tpl, rotation)
                sbs = None
                if tmp_sbs is not None:
                    sw = max(2, int(round(out_w * side_by_side_scale / 2)) * 2)
                    sh = max(2, int(round(out_h * side_by_side_scale / 2)) * 2)
                    sbs = _Output(tmp_sbs, 2 * sw, sh, pix_fmt, rate, tb, encoder, rotation=rotation)
                ok = False
                try:
                    for s in stages:
                        s.start()
                    for item in source.items():
                        if item[0] == "a":
                            out.audio(item[1])
                            n_audio += 1
                            continue
                        frame = item[2]
                        out.video(frame)
                        if sbs is not None:
                            orig = item[3] if len(item) > 3 and item[3] is not None else frame
                            sbs.video(_side_by_side(orig, frame, sw, sh, pix_fmt))
                        if progress is not None:
                            progress(1)
                    if out.frames == 0:
                        raise InputError(src, f"no video frames in [{start}, {stop_at})")
                    ok = True
                finally:
                    if not ok:
                        stop.set()  # unblock the producers before closing
                    for o in (out, sbs):
                        if o is not None:
                            o.close(ok)
                    stop.set()
                    for s in stages:
                        if s.ident is not None:  # a signal can land while the stages start
                            s.join(timeout=5.0)
        dt, cpu = time.perf_counter() - t0, time.process_time() - c0
        return TranscodeStats(out.frames, dt, n_audio, dst, sbs_path, tuple(notes), cpu)


@contextlib.contextmanager
def _threads(get: Callable[[], int], set_: Callable[[int], None], n: int | None) -> Iterator[None]:
    """A library's thread count (``get`` / ``set_``: OpenCV's, torch's) set to ``n`` for the block (None: left),
    restored after."""
    prev = get()
    if n is not None:
        set_(int(n))
    try:
        yield
    finally:
        set_(prev)


def _feeder(items: Iterable[Any]):
    def run(put: Callable[[Any], None]) -> None:
        for m in items:
            put(m)

    return run


def _warper(
    dec: _Stage,
    map_stage: _Stage,
    out_w: int,
    out_h: int,
    pix_fmt: str,
    border: tuple[int, int, int],
    keep_input: bool,
    ring: int,
):
    """The warp stage: each frame warped by the next :class:`PreparedWarp` of ``map_stage``. Output frames
    come from a ring of ``ring`` frames (the encoder copies a frame's pixels into its own buffers when it is
    sent, so a frame is free again once the consumer has encoded it; at most ``queue_size + 2`` are in
    flight); ``ring = 0``: a new frame each time."""

    def run(put: Callable[[Any], None]) -> None:
        maps_it = map_stage.items()
        pool: list[tuple[av.VideoFrame, tuple[np.ndarray, ...]]] = []
        k = 0
        for item in dec.items():
            if item[0] == "a":
                put(item)
                continue
            _, i, frame = item
            try:
                m = next(maps_it)
            except StopIteration:
                raise RuntimeError(f"no warp maps for frame {i}") from None
            if ring <= 0:
                out = new_frame(out_w, out_h, pix_fmt)
                views = plane_views(out)
            else:
                if len(pool) < ring:
                    f = new_frame(out_w, out_h, pix_fmt)
                    pool.append((f, plane_views(f)))
                out, views = pool[k % ring]
                k += 1
            out.pts, out.time_base = frame.pts, frame.time_base
            m.warp_yuv420(plane_views(frame), out=views, border=border)
            put(("v", i, out, frame if keep_input else None))

    return run
