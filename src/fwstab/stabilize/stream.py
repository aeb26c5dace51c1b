"""The streaming path: camera path, zoom and coarse maps computed chunk by chunk, inside the transcode.

For a method whose smoother has a bounded look-ahead (:meth:`fwstab.smoothing.base.Smoother.stream`:
``method=causal``'s fixed lag ``L``), the stabilize API does not plan the whole clip before the first frame is
decoded. The maps stage of the transcode pulls coarse grids from :func:`streamed_grids`, which per chunk of
``chunk`` frames

1. evaluates the real path there (mid-row orientation and the sampled rows, one gyro track for the clip);
2. pushes it into the method's :class:`~fwstab.smoothing.base.PathStream`, which returns the virtual camera of
   the frames now final (``L`` frames behind);
3. pushes those into a :class:`~fwstab.warp.zoom_stream.ZoomStream` (``4W`` frames behind: a running max and
   a Hann mean over ``±W``);
4. makes the coarse grids of the frames with a zoom, in the same batches of ``warp.batch`` frames as the
   whole-clip path.

So the first frame is warped once ``L + 4W + chunk`` frames of path are known, the path and the zoom run
beside the decoder and the encoder, and memory holds the look-ahead window besides the path itself (kept for
the ``.path.npz`` and the plot). Every stage equals its whole-clip counterpart bit for bit (tested), so the
output is the same as with ``stream_path=false``. A live mode feeds the same three stages from a live IMU and
video instead of a file: they take chunks as they come and never look further ahead than their look-ahead.

``stream_path`` (off by default: the zoom limit's re-plans, :mod:`fwstab.stabilize.zoom_limit`, need the whole
clip; a live path cannot re-plan frames already shown, and names the frames over ``max_zoom`` instead) is as
fast as the whole-clip path offline (18.4 s against 18.0 s for a 20 s
1080p clip with ``method=causal``): the streamed zoom prunes its bisection as the whole-clip one does
(:mod:`fwstab.warp.zoom_stream`).

A fixed zoom (``warp/zoom=fixed``) streams too, its stage returning each frame's zoom at once
(:class:`~fwstab.warp.zoom_stream.FixedZoomStream`): the live mode's zoom, so a replay through ``fwstab live
path=plain`` has this plan's path. Not streamed (the whole-clip plan first, as before): smoothers that need the
whole future (``plain3d`` and ``gyroflow_default`` are forward-backward filters; Gyroflow's also normalises by
the clip's maximum), the learned model, ``optimal``. A horizon lock streams too: the post-step is per frame, and
its gravity (VQF, a causal filter) is computed for all frames at once, which equals computing it as they come.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass, field

import numpy as np
import torch

from fwstab.geometry.rolling_shutter import mid_row_time
from fwstab.geometry.rotations import SignCarry
from fwstab.methods.contract import Method, PlanContext, WarpPlan
from fwstab.methods.horizon import gravity_camera, lock_horizon
from fwstab.smoothing.base import PathStream
from fwstab.warp.core import OutputLens, output_K
from fwstab.warp.grid import CoarseGrid, GridOptions, iter_grids
from fwstab.warp.zoom import AdaptiveZoom, FixedZoom, ZoomPolicy
from fwstab.warp.zoom_stream import FixedZoomStream, ZoomStream

#: frames per chunk of real path pushed (2 s at 60 fps: fewer, larger bisection rounds in the zoom; a live feed
#: pushes what it has)
CHUNK = 120


def path_stream(method: Method, policy: ZoomPolicy, horizon_lock: float, pitch_lock: float) -> PathStream | None:
    """The method's :class:`PathStream` when the streaming path applies (module docstring), else None."""
    if method.levels_itself and (horizon_lock > 0 or pitch_lock > 0):
        return None
    return method.path_stream() if isinstance(policy, AdaptiveZoom | FixedZoom) else None


@dataclass
class StreamedPath:
    """What the streaming stages produced, gathered for the end of the run (the plan, the zoom)."""

    t: np.ndarray
    q_mid: list[np.ndarray] = field(default_factory=list)
    q_rows: list[np.ndarray] = field(default_factory=list)
    q_virtual: list[np.ndarray] = field(default_factory=list)
    plot_virtual: list[np.ndarray] = field(default_factory=list)  # with a horizon lock (else q_virtual)
    zoom: list[np.ndarray] = field(default_factory=list)

    def plan(self, ctx: PlanContext) -> WarpPlan:
        q_mid, q_v = np.concatenate(self.q_mid), np.concatenate(self.q_virtual)
        plot_v = np.concatenate(self.plot_virtual) if self.plot_virtual else q_v
        return WarpPlan(self.t, q_v, np.concatenate(self.q_rows), q_mid, plot_v, ctx.intended(self.t, q_mid))

    def zooms(self) -> np.ndarray:
        return np.concatenate(self.zoom)


@dataclass(frozen=True)
class Lock:
    """The horizon lock of the streamed frames (:func:`fwstab.methods.horizon.lock_horizon` per chunk)."""

    horizon: float = 0.0
    pitch: float = 0.0

    @property
    def on(self) -> bool:
        return self.horizon > 0 or self.pitch > 0


def streamed_grids(
    ctx: PlanContext,
    stream: PathStream,
    zoom: ZoomStream | FixedZoomStream,
    size: tuple[int, int],
    options: GridOptions,
    lens: OutputLens | None = None,
    chunk: int = CHUNK,
    lock: Lock = Lock(),
) -> tuple[Iterator[CoarseGrid], StreamedPath]:
    """The coarse grids of ``ctx.frames`` in order, planned chunk by chunk as they are pulled (module
    docstring), and the :class:`StreamedPath` they fill (complete once the grids are exhausted)."""
    src = ctx.source
    a, b = ctx.frames
    H, ro = src.camera.height, src.readout
    got = StreamedPath(mid_row_time(src.t_start[a:b], H, ro))
    return _grids(ctx, stream, zoom, size, options, lens, max(1, int(chunk)), got, lock), got


def _take(items: list[np.ndarray], m: int) -> np.ndarray:
    """The first ``m`` frames of the chunks queued in ``items`` (removed from it)."""
    whole = np.concatenate(items)
    items[:] = [whole[m:]] if len(whole) > m else []
    return whole[:m]


def _grids(ctx, stream, zoom, size, options, lens, chunk, got: StreamedPath, lock: Lock) -> Iterator[CoarseGrid]:
    src = ctx.source
    a, b = ctx.frames
    H, ro = src.camera.height, src.readout
    track = src.track(a, b)
    g_cam = gravity_camera(ctx, got.t) if lock.on else None
    signs = (SignCarry(), SignCarry())
    n_final = 0  # frames with a final virtual camera
    batch = max(1, int(options.batch))
    rows: list[np.ndarray] = []  # real rows of the frames pushed that have no virtual camera yet
    wait_v: list[np.ndarray] = []  # frames with a virtual camera and no zoom yet
    wait_r: list[np.ndarray] = []
    ready: list[list[np.ndarray]] = [[], [], []]  # q_virtual, q_rows, zoom of frames without grids yet
    n_ready = 0

    def stage(v: np.ndarray, final: bool) -> Iterator[CoarseGrid]:
        nonlocal n_ready, n_final
        zs = []
        if len(v):
            r = _take(rows, len(v))
            if lock.on:  # the post-step of plan_levelled, frame by frame (its sign continuity carried over)
                k = slice(n_final, n_final + len(v))
                part = lock_horizon(WarpPlan(got.t[k], v, r, v, v), ctx, lock.horizon, lock.pitch, g_cam[k])
                v = signs[0](part.q_virtual)
                got.plot_virtual.append(signs[1](part.plot_virtual))
            n_final += len(v)
            got.q_virtual.append(v)
            wait_v.append(v)
            wait_r.append(r)
            zs.append(zoom.push(v, r))
        if final:
            zs.append(zoom.finish())
        for z in zs:
            if len(z):
                got.zoom.append(z)
                for q, part in zip(ready, (_take(wait_v, len(z)), _take(wait_r, len(z)), z), strict=True):
                    q.append(part)
                n_ready += len(z)
        while n_ready >= batch or (final and n_ready > 0):
            m = min(batch, n_ready)
            qv, qr, z = (_take(q, m) for q in ready)
            K = output_K(src.camera, torch.as_tensor(z), size[0], size[1])
            yield from iter_grids(src.camera, K, qv, qr, width=size[0], height=size[1], options=options, lens=lens)
            n_ready -= m

    for s in range(0, b - a, chunk):
        e = min(b - a, s + chunk)
        q_mid = track.at(got.t[s:e])
        q_r = track.per_frame_rows(src.t_start[a + s : a + e], H, ro, ctx.rows)
        got.q_mid.append(q_mid)
        got.q_rows.append(q_r)
        rows.append(q_r)
        yield from stage(stream.push(got.t[s:e], q_mid), False)
    yield from stage(stream.finish(), True)
