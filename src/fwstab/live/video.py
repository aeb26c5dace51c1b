"""Live video in and out with PyAV: frames decoded as they arrive, each warped frame encoded and sent at once.

**In** (:func:`open_source`, :class:`FrameReader`): a file, ``-`` (standard input), a fifo, a network URL
(``udp://``, ``rtp://``, ``rtsp://``, ``tcp://``, ``srt://``, ``http(s)://``: opened with FFmpeg's low-delay
flags and no input buffering), an RTP stream's session description (``stream.sdp``: e.g. H.264 over RTP, its
parameter sets in ``sprop-parameter-sets``) or a V4L2 device (``/dev/video0``). The decoder runs in its own thread with
slice threads only (frame threads would hold frames back). Each frame gets its **arrival** time (monotonic
clock): when its packet came off the demuxer, or, replaying a file at its real pace (``realtime``), the moment
its readout ends on the recording's clock (``t_start + readout`` after the first frame). Without ``realtime`` a
file is read as fast as the pipeline takes it. A live source that delivers nothing for ``stall_s`` ends the
stream (a *stall*), as its end does.

**Out** (:class:`LiveOutput`): H.264 (libx264 ``tune=zerolatency``: no B-frames, no look-ahead, one packet per
frame at once) into a file (``.mp4 .mov .mkv .ts``; written under a temporary name, moved into place when
the run ends however it ends: its end, Ctrl-C or SIGTERM leave a complete, playable file), ``-`` (MPEG-TS on
standard output), ``udp://host:port`` (MPEG-TS datagrams) or ``rtp://host:port`` (H.264 over RTP, payload 96,
the parameter sets in band; its session description :attr:`LiveOutput.sdp` for the receiver). Frames keep their
input timestamps.
"""

from __future__ import annotations

import contextlib
import logging
import os
import queue
import threading
import time
from dataclasses import dataclass
from fractions import Fraction
from pathlib import Path
from typing import Any

import av

from fwstab.errors import InputError
from fwstab.io.atomic import release, tmp_sibling
from fwstab.io.encoder import EncoderSettings

log = logging.getLogger(__name__)

NETWORK = ("udp", "rtp", "rtsp", "tcp", "srt", "http", "https", "rtmp")
#: live output containers by suffix
SUFFIX_FORMAT = {".mp4": "mp4", ".m4v": "mp4", ".mov": "mov", ".mkv": "matroska", ".ts": "mpegts"}


def source_kind(spec: str) -> str:
    """``file`` | ``pipe`` | ``network`` | ``device`` of a ``source=`` value (an ``.sdp`` file describes a network
    stream: RTP)."""
    if spec == "-":
        return "pipe"
    scheme = spec.split("://", 1)[0].lower() if "://" in spec else ""
    if scheme in NETWORK or Path(spec).suffix.lower() == ".sdp":
        return "network"
    if spec.startswith("/dev/video"):
        return "device"
    p = Path(spec)
    if p.exists() and not p.is_file() and not p.is_dir():
        return "pipe"  # a fifo
    return "file"


def open_source(spec: str, stall_s: float, fmt: str | None = None) -> Any:
    """The input container; one error line when it cannot be opened."""
    kind = source_kind(spec)
    options: dict[str, str] = {}
    url = spec
    if kind == "pipe":
        url = "pipe:0" if spec == "-" else spec
    if kind in ("network", "pipe"):
        # (no fflags=nobuffer: it drops the packets read while probing, the stream's first keyframe with them)
        options.update({"flags": "low_delay", "probesize": "500000", "analyzeduration": "500000"})
        if spec.startswith("udp://"):
            options.update({"overrun_nonfatal": "1", "fifo_size": "1000000"})
    if kind == "device":
        fmt = fmt or "v4l2"
    if Path(spec).suffix.lower() == ".sdp":  # an RTP stream's session description: FFmpeg reads it, then the stream
        if not Path(spec).is_file():
            raise InputError(spec, "session description (.sdp) not found")
        fmt = fmt or "sdp"
        options["protocol_whitelist"] = "file,udp,rtp,crypto,data"
    if kind == "file" and not Path(spec).is_file():
        raise InputError(spec, "source not found (a video file, -, a udp/rtp/rtsp URL or a /dev/video device)")
    try:
        return av.open(url, format=fmt, options=options, timeout=(max(stall_s, 5.0), stall_s))
    except (av.error.FFmpegError, OSError) as err:
        raise InputError(spec, f"cannot open the video source ({err})") from None


@dataclass
class Frame:
    index: int
    frame: av.VideoFrame
    t: float  # frame start (video clock, s)
    arrival: float  # monotonic s


class FrameReader(threading.Thread):
    """Decodes the source into a queue of :class:`Frame` (module docstring). ``times``: each frame's start time
    (a replayed file's, as the offline source has them), else the presentation time stamps. ``realtime``:
    paced from ``clock0`` (monotonic s, shared with the IMU replay): frame ``i`` arrives at ``clock0 + t_i -
    t_0 + readout``. The queue holds at most ``capacity`` frames (then the reader waits: a file; a live feed then
    lags, which the latency shows). ``end`` says why it stopped: ``end`` | ``stall`` | ``error: ...``."""

    def __init__(
        self,
        container: Any,
        *,
        times: Any = None,
        realtime: bool = False,
        clock0: float | None = None,
        readout: float = 0.0,
        capacity: int = 240,
        name: str = "source",
    ) -> None:
        super().__init__(name="decode", daemon=True)
        self.c, self.times, self.realtime, self.readout = container, times, bool(realtime), float(readout)
        self.clock0, self.name_ = clock0, name
        self.q: queue.Queue[Frame | None] = queue.Queue(maxsize=max(2, capacity))
        self.stopping = threading.Event()
        self.end = "end"
        self.stream = container.streams.video[0]
        self.stream.thread_type = "SLICE"
        self.decoded = 0
        self._t0: float | None = None

    def _put(self, item: Frame | None) -> None:
        while not self.stopping.is_set():
            try:
                self.q.put(item, timeout=0.1)
                return
            except queue.Full:
                continue

    def run(self) -> None:
        try:
            for pkt in self.c.demux(self.stream):
                if self.stopping.is_set():
                    break
                arrived = time.monotonic()
                try:
                    frames = pkt.decode()
                except av.error.FFmpegError as err:  # a damaged packet of a live feed: skip it
                    log.warning(f"{self.name_}: undecodable packet skipped ({err})")
                    continue
                if not self._frames(frames, arrived):
                    break
            else:
                self._flush()
        except av.error.FFmpegError as err:
            timed_out = isinstance(err, av.error.TimeoutError) or "Immediate exit" in str(err)
            self.end = "stall" if timed_out else f"error: {err}"
            if timed_out:
                self._flush()
        except BaseException as err:  # handed to the live loop
            self.end = f"error: {err}"
        finally:
            self._put(None)

    def _flush(self) -> None:
        """The frames the decoder still holds (its reorder delay), at the end of the stream."""
        if self.stopping.is_set():
            return
        try:
            self._frames(self.stream.decode(None), time.monotonic())
        except av.error.FFmpegError:
            pass

    def _frames(self, frames: Any, arrived: float) -> bool:
        """Queue decoded frames (paced when replaying); False when the reader is to stop."""
        for f in frames:
            i = self.decoded
            if self.times is not None:
                if i >= len(self.times):
                    return False
                t = float(self.times[i])
            else:
                rate = float(self.stream.average_rate or 30)
                t = float(f.pts * f.time_base) if f.pts is not None else i / rate
            if f.format.name not in ("yuv420p", "yuvj420p"):
                f = f.reformat(format="yuv420p")
            if self.realtime:
                self._t0 = t if self._t0 is None else self._t0
                if self.clock0 is None:
                    self.clock0 = time.monotonic() - self.readout
                due = self.clock0 + (t - self._t0) + self.readout
                delay = due - time.monotonic()
                if delay > 0 and self.stopping.wait(delay):
                    return False
                arrived = due
            elif self.times is not None:
                arrived = time.monotonic()
            self._put(Frame(i, f, t, arrived))
            self.decoded = i + 1
        return True

    def stop(self) -> None:
        self.stopping.set()


def output_kind(spec: str) -> str:
    if spec == "-":
        return "pipe"
    if spec.startswith("udp://"):
        return "udp"
    if spec.startswith("rtp://"):
        return "rtp"
    if Path(spec).suffix.lower() not in SUFFIX_FORMAT:
        raise InputError(
            spec, f"out= must be a video file ({', '.join(SUFFIX_FORMAT)}), -, udp://host:port or rtp://host:port"
        )
    return "file"


def rtp_session(spec: str) -> str:
    """The session description of ``out=rtp://host:port`` (H.264, payload 96, packetization mode 1; the
    parameter sets travel in band with each keyframe)."""
    from urllib.parse import urlparse

    u = urlparse(spec)
    if u.port is None:
        raise InputError(spec, "an RTP output is rtp://host:port")
    host = u.hostname or "127.0.0.1"
    return (
        f"v=0\no=- 0 0 IN IP4 {host}\ns=fwstab live\nc=IN IP4 {host}\nt=0 0\nm=video {u.port} RTP/AVP 96\n"
        "a=rtpmap:96 H264/90000\na=fmtp:96 packetization-mode=1\n"
    )


def check_output(spec: str, overwrite: bool, inputs: tuple[str | None, ...] = ()) -> None:
    """One error line, before anything is opened, for an ``out=`` that cannot be written: not a video name, an
    existing file without ``overwrite``, one of the inputs."""
    if output_kind(spec) != "file":
        return
    p = Path(spec)
    for i in inputs:
        if i is not None and Path(i).exists() and p.exists() and p.resolve() == Path(i).resolve():
            raise InputError(p, "the output is one of the inputs")
    if p.exists() and not overwrite:
        raise InputError(p, "output exists (pass overwrite=true to replace it)")


class LiveOutput:
    """The encoder and muxer of the live output (module docstring); :meth:`close` finalises it."""

    def __init__(
        self,
        spec: str,
        width: int,
        height: int,
        rate: Fraction,
        time_base: Fraction,
        pix_fmt: str,
        encoder: EncoderSettings,
        overwrite: bool = False,
        gop_s: float = 1.0,
    ) -> None:
        self.spec, self.kind = spec, output_kind(spec)
        self.path: Path | None = None
        self._tmp: Path | None = None
        self.sdp: str | None = rtp_session(spec) if self.kind == "rtp" else None
        if self.kind == "file":
            self.path = Path(spec)
            if self.path.exists() and not overwrite:
                raise InputError(self.path, "output exists (pass overwrite=true to replace it)")
            self._tmp = tmp_sibling(self.path, is_dir=False)
            target, fmt, opts = str(self._tmp), SUFFIX_FORMAT[self.path.suffix.lower()], {}
        elif self.kind == "pipe":
            target, fmt, opts = "pipe:1", "mpegts", {}
        else:
            sep = "&" if "?" in spec else "?"
            fmt = "rtp" if self.kind == "rtp" else "mpegts"
            target, opts = spec if "pkt_size" in spec else f"{spec}{sep}pkt_size=1316", {}
        try:
            self.c = av.open(target, mode="w", format=fmt, options=opts)
        except (av.error.FFmpegError, OSError) as err:
            self._discard()
            raise InputError(spec, f"cannot open the output ({err})") from None
        try:
            self.v = self.c.add_stream(encoder.codec, rate=rate)
            self.v.width, self.v.height, self.v.pix_fmt = width, height, pix_fmt
            self.v.codec_context.time_base = time_base
            if encoder.codec in ("libx264", "libx265"):
                gop = max(1, round(float(rate or 30) * gop_s))
                x264 = {"crf": str(encoder.crf), "preset": encoder.preset, "tune": "zerolatency", "g": str(gop)}
                if self.kind == "rtp":  # the parameter sets with every keyframe: a receiver may join late
                    x264["x264-params"] = "repeat-headers=1"
                self.v.options = x264
            if encoder.threads:
                self.v.codec_context.thread_count = int(encoder.threads)
        except BaseException:
            self.c.close()
            self._discard()
            raise
        self.frames = 0
        self.bytes = 0

    def _discard(self) -> None:
        if self._tmp is not None:
            with contextlib.suppress(OSError):
                self._tmp.unlink()
            release(self._tmp)

    def write(self, frame: av.VideoFrame) -> None:
        for pkt in self.v.encode(frame):
            self.bytes += pkt.size
            self.c.mux(pkt)
        self.frames += 1

    def close(self) -> Path | None:
        """Flush, write the trailer, move a file into place (kept even when no frame came: then removed)."""
        try:
            with contextlib.suppress(av.error.FFmpegError):
                for pkt in self.v.encode(None):
                    self.c.mux(pkt)
        finally:
            self.c.close()
        if self._tmp is None:
            return None
        if self.frames == 0:
            self._discard()
            return None
        os.replace(self._tmp, self.path)  # type: ignore[arg-type]
        release(self._tmp)
        return self.path
