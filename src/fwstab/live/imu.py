"""Live IMU samples: the packet format, the readers, and the buffer that orders, counts and integrates them.

**Format**: one sample per line (a serial device, a pipe, a file) or per UDP datagram (a datagram may also hold
several lines): ``t,gx,gy,gz[,ax,ay,az]`` in ASCII, ``t`` in seconds on the sender's clock, the rates in rad/s
and the accelerations in m/s^2, in the IMU's axes (``orientation`` maps them to the camera's, as a Gyroflow
string; ``None``: not known yet, the samples kept in the IMU's own axes until
:meth:`ImuBuffer.set_orientation` sets it: ``orientation=auto``, :mod:`fwstab.live.sync`). A line starting with
``#`` and a first line that is not numbers (a header) are ignored; anything else that does not parse (a wrong
field count, a non-number, a non-finite or implausible value) is a *malformed* packet: counted, skipped, and
named in one warning (the first).

**Ordering** (:class:`ImuBuffer`): samples wait in a heap until a frame needs them; the track integrates them in
time order, up to the first sample at or after the time it is asked for. A sample older than the newest one
received but not yet integrated is *reordered* (used, counted); one at or before the last integrated sample
is *late* (dropped, counted), as is a repeated timestamp (*duplicate*). A step between integrated samples over
``gap_factor`` nominal periods is a *gap*: counted (and its length summed); the track bridges one over
``bridge_gap_s`` from the optical flow (:mod:`fwstab.live.bridge`), a shorter one by the integrator's rate
interpolation between its two ends. A frame whose rows lie beyond the last sample when it must be processed is
bridged from the flow too, or where the flow cannot tell computed with the last orientation *held*
(:mod:`fwstab.live.track`), counted there.

Readers (one thread each, :func:`open_imu`): ``udp://host:port`` (a bound socket), a serial device (pyserial when
installed, ``?baud=``), ``-`` (standard input), a fifo; ``mavlink:<connection>`` through pymavlink
(:mod:`fwstab.live.mavlink`); a log file is replayed from the loaded :class:`~fwstab.imu.data.ImuData` instead
(:mod:`fwstab.live.replay`).
"""

from __future__ import annotations

import heapq
import logging
import math
import socket
import threading
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, BinaryIO
from urllib.parse import parse_qs, urlparse

import numpy as np

from fwstab.errors import InputError
from fwstab.imu.axes import apply_orientation, parse_orientation
from fwstab.imu.data import MAX_ACCEL, MAX_GYRO

log = logging.getLogger(__name__)


@dataclass
class ImuCounts:
    """What the buffer saw (the live run's report)."""

    received: int = 0
    used: int = 0
    malformed: int = 0
    reordered: int = 0
    late: int = 0
    duplicate: int = 0
    gaps: int = 0
    gap_s: float = 0.0
    first_problem: str | None = None

    def line(self) -> str:
        s = f"{self.received} received, {self.used} used"
        extra = [(self.malformed, "malformed"), (self.reordered, "reordered"), (self.late, "late (dropped)")]
        extra += [(self.duplicate, "duplicate (dropped)")]
        s += "".join(f", {n} {what}" for n, what in extra if n)
        if self.gaps:
            s += f", {self.gaps} gap(s) in the log ({self.gap_s * 1e3:.0f} ms)"
        return s


def parse_sample(text: str) -> tuple[float, tuple[float, ...], tuple[float, ...] | None]:
    """``(t, gyro, accel or None)`` of one ``t,gx,gy,gz[,ax,ay,az]`` line; ``ValueError`` saying what is wrong."""
    fields = [f.strip() for f in text.strip().split(",")]
    if len(fields) not in (4, 7):
        raise ValueError(f"{len(fields)} fields (t,gx,gy,gz[,ax,ay,az] expected)")
    v = [float(f) for f in fields]
    if not all(math.isfinite(x) for x in v):
        raise ValueError("a non-finite value")
    g, a = tuple(v[1:4]), (tuple(v[4:7]) if len(v) == 7 else None)
    if max(map(abs, g)) > MAX_GYRO:
        raise ValueError(f"a rate beyond {MAX_GYRO:g} rad/s (rad/s expected)")
    if a is not None and max(map(abs, a)) > MAX_ACCEL:
        raise ValueError(f"an acceleration beyond {MAX_ACCEL:g} m/s^2")
    return v[0], g, a


@dataclass(order=True)
class _Sample:
    t: float
    gyro: tuple[float, ...] = field(compare=False)
    accel: tuple[float, ...] | None = field(compare=False)


class ImuBuffer:
    """Thread-safe: reader threads :meth:`add` samples (or :meth:`add_text` packets), the live loop takes them
    in time order (:meth:`take_until`) as camera-axes arrays. ``name``: the feed, for the messages;
    ``orientation`` None: pending (the samples in the IMU's axes until :meth:`set_orientation`)."""

    def __init__(self, orientation: str | None = "XYZ", name: str = "imu", gap_factor: float = 3.0) -> None:
        if orientation is not None:
            parse_orientation(orientation)
        self.orientation = None if orientation is None else str(orientation)
        self.name, self.gap_factor = str(name), float(gap_factor)
        self.counts = ImuCounts()
        self._heap: list[_Sample] = []
        self._newest = -math.inf  # newest timestamp received (pending or not)
        self._last = -math.inf  # last integrated timestamp
        self._period: float | None = None  # nominal sample period (median of the first steps)
        self._steps: list[float] = []
        self._cond = threading.Condition()
        self._closed = False
        self._header_ok = True  # a first non-numeric line is a header

    # ------------------------------------------------------------------------------------------ producers
    def add(self, t: float, gyro: Any, accel: Any = None) -> None:
        s = _Sample(float(t), tuple(float(x) for x in gyro), None if accel is None else tuple(float(x) for x in accel))
        with self._cond:
            self.counts.received += 1
            self._header_ok = False
            if s.t <= self._last:
                if s.t == self._last:
                    self.counts.duplicate += 1
                else:
                    self.counts.late += 1
                return
            if s.t < self._newest:
                self.counts.reordered += 1
            self._newest = max(self._newest, s.t)
            heapq.heappush(self._heap, s)
            self._cond.notify_all()

    def add_text(self, text: str) -> None:
        """One packet: a line, or lines (each a sample)."""
        for line in text.splitlines():
            line = line.strip()
            if not line or line.startswith("#"):
                continue
            try:
                t, g, a = parse_sample(line)
            except ValueError as err:
                if self._header_ok and not line[:1].lstrip("+-").replace(".", "").isdigit():
                    self._header_ok = False  # a header line (t,gx,...)
                    continue
                self.malformed(f"{line[:60]!r}: {err}")
                continue
            self.add(t, g, a)

    def malformed(self, what: str) -> None:
        with self._cond:
            self.counts.received += 1
            self.counts.malformed += 1
            first = self.counts.first_problem is None
            if first:
                self.counts.first_problem = what
        if first:
            log.warning(f"{self.name}: malformed IMU packet skipped ({what}); further ones are only counted")

    def close(self) -> None:
        """The feed has ended (no more samples will come)."""
        with self._cond:
            self._closed = True
            self._cond.notify_all()

    def set_orientation(self, orientation: str) -> None:
        """The IMU-to-camera axes, once known (from the sync thread: ``orientation=auto``)."""
        parse_orientation(orientation)
        with self._cond:
            self.orientation = str(orientation)

    # ------------------------------------------------------------------------------------------ consumer
    @property
    def closed(self) -> bool:
        return self._closed

    def covers(self, t: float) -> bool:
        """Whether a sample at or after ``t`` (IMU clock) was received or integrated."""
        with self._cond:
            return self._newest >= t or self._last >= t

    def wait_for(self, t: float, timeout: float) -> bool:
        """Block until a sample at or after ``t`` arrived (True), the feed closed or ``timeout`` s passed."""
        with self._cond:
            return self._cond.wait_for(lambda: self._newest >= t or self._last >= t or self._closed, timeout) and (
                self._newest >= t or self._last >= t
            )

    def take_until(self, t: float, accel: bool = False, raw: bool = False) -> tuple[np.ndarray, ...]:
        """The pending samples in time order up to and including the first at or after ``t``: ``(times (n,),
        camera-axes rates (n, 3))`` (no more is taken, so samples still travelling may be reordered); ``accel``:
        also the camera-axes accelerations ``(n, 3)`` (zeros where a sample had none); ``raw`` (or the orientation
        pending): in the IMU's own axes."""
        out: list[_Sample] = []
        with self._cond:
            while self._heap and (not out or out[-1].t < t):
                out.append(heapq.heappop(self._heap))
            for s in out:
                self._step(s.t)
                self._last = s.t
            self.counts.used += len(out)
        if not out:
            return (np.empty(0), np.empty((0, 3))) + ((np.empty((0, 3)),) if accel else ())
        ts = np.array([s.t for s in out])
        g = np.array([s.gyro for s in out], dtype=np.float64)
        o = None if raw else self.orientation
        cam = (lambda v: v) if o in (None, "XYZ") else (lambda v: apply_orientation(v, o))
        if not accel:
            return ts, cam(g)
        a = np.array([s.accel if s.accel is not None else (0.0, 0.0, 0.0) for s in out], dtype=np.float64)
        return ts, cam(g), cam(a)

    def _step(self, t: float) -> None:
        if not math.isfinite(self._last):
            return
        dt = t - self._last
        if self._period is None:
            self._steps.append(dt)
            if len(self._steps) >= 32:
                self._period = float(np.median(self._steps))
            return
        if dt > self.gap_factor * self._period:
            self.counts.gaps += 1
            self.counts.gap_s += dt - self._period

    @property
    def rate_hz(self) -> float | None:
        return None if self._period is None else 1.0 / self._period

    def window(self) -> tuple[float, float] | None:
        """``(first, newest)`` times received, None when nothing was."""
        return None if not math.isfinite(self._newest) else (self._last, self._newest)


# ---------------------------------------------------------------------------------------------- readers
class Reader(threading.Thread):
    """A daemon thread feeding a buffer until :meth:`stop` (or its feed ends: then the buffer is closed).
    ``close``: releases what the reader holds (its socket, device) when it is stopped without having started
    (the run closes it itself)."""

    def __init__(
        self,
        name: str,
        buffer: ImuBuffer,
        run: Callable[[threading.Event], None],
        close: Callable[[], Any] | None = None,
    ) -> None:
        super().__init__(name=name, daemon=True)
        self.buffer, self._run, self.stopping = buffer, run, threading.Event()
        self.error: BaseException | None = None
        self._close = close

    def run(self) -> None:
        try:
            self._run(self.stopping)
        except BaseException as err:  # reported by the live loop
            self.error = err
        finally:
            self.buffer.close()

    def stop(self) -> None:
        self.stopping.set()
        if self.ident is None and self._close is not None:  # never started (the source failed to open)
            self._close()
            self.buffer.close()


def udp_address(url: str) -> tuple[str, int]:
    u = urlparse(url)
    if u.scheme != "udp" or u.port is None:
        raise InputError(url, "an IMU socket is udp://host:port")
    return u.hostname or "0.0.0.0", int(u.port)


def udp_reader(url: str, buffer: ImuBuffer) -> Reader:
    """Bind ``udp://host:port`` now (so no datagram sent after this returns is lost) and read it in a thread."""
    host, port = udp_address(url)
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 20)
        sock.bind((host, port))
    except OSError as err:
        sock.close()
        raise InputError(url, f"cannot listen there ({err.strerror or err})") from None
    sock.settimeout(0.1)

    def run(stop: threading.Event) -> None:
        with sock:
            while not stop.is_set():
                try:
                    data = sock.recv(65536)
                except TimeoutError:
                    continue
                try:
                    buffer.add_text(data.decode("ascii"))
                except UnicodeDecodeError:
                    buffer.malformed(f"{len(data)} bytes that are not ASCII text")

    reader = Reader(f"imu {url}", buffer, run, close=sock.close)
    reader.address = sock.getsockname()  # type: ignore[attr-defined]  # (port 0: the one chosen)
    return reader


def stream_reader(name: str, stream: BinaryIO, buffer: ImuBuffer) -> Reader:
    """Lines from a byte stream (a pipe, a fifo, a serial device), until it ends."""

    def run(stop: threading.Event) -> None:
        with stream:
            for raw in stream:
                if stop.is_set():
                    return
                try:
                    buffer.add_text(raw.decode("ascii"))
                except UnicodeDecodeError:
                    buffer.malformed(f"{len(raw)} bytes that are not ASCII text")

    return Reader(f"imu {name}", buffer, run, close=stream.close)


def serial_stream(spec: str) -> BinaryIO:
    """A serial device (``/dev/ttyUSB0``, ``serial:///dev/ttyACM0?baud=921600``): pyserial when installed (the
    ``live`` extra), else the device opened as a file (its line settings as the system left them)."""
    u = urlparse(spec)
    path = u.path if u.scheme == "serial" else spec
    baud = int(parse_qs(u.query).get("baud", ["115200"])[0]) if u.scheme == "serial" else 115200
    try:
        import serial  # type: ignore[import-not-found]
    except ImportError:
        try:
            return open(path, "rb", buffering=0)  # closed by its reader
        except OSError as err:
            raise InputError(path, f"cannot open the IMU device ({err.strerror or err})") from None
    try:
        return serial.Serial(path, baudrate=baud)  # blocking reads: a line at a time
    except (serial.SerialException, OSError) as err:
        raise InputError(path, f"cannot open the serial device ({err})") from None
