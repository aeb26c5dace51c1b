"""Replays: a recording fed to the live loop at its real pace, and senders that play one to a socket or a pipe.

:func:`imu_replay` feeds a loaded log (:class:`~fwstab.imu.data.ImuData`) into an
:class:`~fwstab.live.imu.ImuBuffer` from a thread: with ``realtime`` sample ``k`` at ``clock0 + t_k + offset -
t_video0`` (the video clock's first frame at ``clock0``, as :class:`~fwstab.live.video.FrameReader` paces the
frames; samples before it at once), else all at once.

The senders play a recording to a live ``fwstab live`` (the tests, the benchmark, a demo without a camera):
:func:`send_video` remuxes a video's packets (no re-encoding) into MPEG-TS to ``udp://host:port`` or a binary
stream (a pipe), or into RTP to ``rtp://host:port`` (H.264, RFC 6184; :func:`rtp_sdp` is its session
description for the receiver), at their real pace; :func:`send_imu` sends a log's samples as ``t,gx,gy,gz[,ax,ay,az]``
datagrams, one sample each, on the sender's own clock (``t + clock_shift``), at their real pace.
"""

from __future__ import annotations

import socket
import threading
import time
from typing import Any, BinaryIO

import av
import numpy as np

from fwstab.imu.data import ImuData
from fwstab.live.imu import ImuBuffer, Reader, udp_address


def _wait_until(due: float, stop: threading.Event) -> bool:
    """Sleep until the monotonic time ``due``; True when ``stop`` was set meanwhile."""
    delay = due - time.monotonic()
    return stop.wait(delay) if delay > 0 else stop.is_set()


def imu_replay(
    imu: ImuData, buffer: ImuBuffer, offset: float, t_video0: float, clock0: float | None, realtime: bool
) -> Reader:
    """A thread feeding ``imu`` into ``buffer`` (module docstring); ``clock0`` None: not paced."""
    t = np.asarray(imu.t, dtype=np.float64)
    g = np.asarray(imu.gyro, dtype=np.float64)
    a = None if imu.accel is None else np.asarray(imu.accel, dtype=np.float64)

    def run(stop: threading.Event) -> None:
        due = (t + offset - t_video0) if realtime and clock0 is not None else None
        k, n = 0, len(t)
        while k < n and not stop.is_set():
            if due is not None:
                now = time.monotonic() - clock0  # type: ignore[operator]
                j = int(np.searchsorted(due, now, side="right"))
                if j <= k:
                    if _wait_until(clock0 + float(due[k]), stop):  # type: ignore[operator]
                        return
                    continue
            else:
                j = n
            for i in range(k, j):
                buffer.add(t[i], g[i], None if a is None else a[i])
            k = j

    return Reader("imu replay", buffer, run)


def mpegts_shift(src: str) -> float:
    """Seconds the MPEG-TS muxer adds to ``src``'s timestamps (its first decode time moved to 0: B-frames)."""
    with av.open(src) as ic:
        s = ic.streams.video[0]
        for pkt in ic.demux(s):
            if pkt.dts is not None:
                return max(0.0, -float(pkt.dts * pkt.time_base))
    return 0.0


def send_video(
    src: str,
    dst: str | BinaryIO,
    realtime: bool = True,
    stop: threading.Event | None = None,
    frames: int | None = None,
    clock0: float | None = None,
) -> int:
    """Remux ``src``'s video packets into MPEG-TS to ``dst`` (a URL or a writable binary stream) at their real
    pace (decode order, packet ``i`` at ``clock0 + dts_i - dts_0``; ``clock0`` default now); the receiver's
    clock is the recording's plus :func:`mpegts_shift`. ``frames``: stop after that many packets (a stall
    follows when the caller keeps the stream open). Returns the packets sent."""
    stop = stop or threading.Event()
    target: Any = dst
    if isinstance(dst, str) and dst.split("://")[0] in ("udp", "rtp") and "pkt_size" not in dst:
        target = f"{dst}{'&' if '?' in dst else '?'}pkt_size=1316"
    fmt = "rtp" if isinstance(dst, str) and dst.startswith("rtp://") else "mpegts"
    sent = 0
    with av.open(src) as ic, av.open(target, "w", format=fmt) as oc:
        s = ic.streams.video[0]
        o = oc.add_stream_from_template(s)
        clock0, t0 = (time.monotonic() if clock0 is None else clock0), None
        for pkt in ic.demux(s):
            if pkt.dts is None or stop.is_set():
                continue
            t = float(pkt.dts * pkt.time_base)
            t0 = t if t0 is None else t0
            if realtime and _wait_until(clock0 + (t - t0), stop):
                break
            pkt.stream = o
            oc.mux(pkt)
            sent += 1
            if frames is not None and sent >= frames:
                break
    return sent


def rtp_sdp(src: str, dst: str) -> str:
    """The session description of ``send_video(src, dst)`` to ``rtp://host:port``: H.264 (payload 96), the
    parameter sets from the recording's ``avcC`` (``sprop-parameter-sets``: the RTP stream does not repeat them)."""
    import base64

    host, port = udp_address(dst.replace("rtp://", "udp://", 1))
    with av.open(src) as ic:
        cc = ic.streams.video[0].codec_context
        if cc.name != "h264" or not cc.extradata or cc.extradata[0] != 1:
            raise ValueError(f"{src}: an RTP session description needs H.264 with its avcC parameter sets")
        ex = bytes(cc.extradata)
    sets, i = [], 5
    for count_mask in (0x1F, 0xFF):  # the SPS, then the PPS: a count, then (16-bit length, bytes) each
        n, i = ex[i] & count_mask, i + 1
        for _ in range(n):
            size = int.from_bytes(ex[i : i + 2], "big")
            sets.append(base64.b64encode(ex[i + 2 : i + 2 + size]).decode())
            i += 2 + size
    return (
        f"v=0\no=- 0 0 IN IP4 {host}\ns=fwstab\nc=IN IP4 {host}\nt=0 0\nm=video {port} RTP/AVP 96\n"
        f"a=rtpmap:96 H264/90000\na=fmtp:96 packetization-mode=1; sprop-parameter-sets={','.join(sets)}\n"
    )


def send_imu(
    imu: ImuData,
    addr: str,
    offset: float,
    t_video0: float,
    clock0: float,
    clock_shift: float = 0.0,
    stop: threading.Event | None = None,
    mangle: Any = None,
    clock_rate: float = 1.0,
) -> int:
    """Send ``imu`` to ``udp://host:port`` paced as :func:`imu_replay`, each timestamp on the sender's clock
    ``t * clock_rate + clock_shift`` (a rate other than 1: a drifting clock). ``mangle(i, line) -> list of
    (delay s, line)``: a test's packet loss, reordering and delay (None: each line at once). Returns the
    datagrams sent."""
    stop = stop or threading.Event()
    host, port = udp_address(addr)
    acc = imu.accel
    held: list[tuple[float, bytes]] = []
    sent = 0
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        for i in range(len(imu)):
            due = clock0 + float(imu.t[i]) + offset - t_video0
            if _wait_until(due, stop):
                break
            vals = [float(imu.t[i]) * clock_rate + clock_shift, *map(float, imu.gyro[i])]
            if acc is not None:
                vals += list(map(float, acc[i]))
            line = ",".join(f"{v:.9g}" if j else f"{v:.9f}" for j, v in enumerate(vals))
            out = [(0.0, line)] if mangle is None else mangle(i, line)
            now = time.monotonic()
            held += [(now + d, ln.encode()) for d, ln in out]
            held.sort(key=lambda x: x[0])
            while held and held[0][0] <= now:
                sock.sendto(held.pop(0)[1], (host, port))
                sent += 1
        for _, data in held:
            sock.sendto(data, (host, port))
            sent += 1
    return sent
