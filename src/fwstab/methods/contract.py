"""The contract between the stabilize API and its methods (SPEC 5.8, 9).

A method is one of two kinds, each an abstract base class:

- :class:`Method`: the in-house kind. ``plan(ctx: PlanContext) -> WarpPlan`` returns the warp's inputs for
  the frames ``ctx.frames`` of ``ctx.source``: the virtual camera per frame and the real camera per sampled
  row (rolling shutter). Every in-house method then goes through the same warp and zoom, so comparisons are
  fair. ``uses_imu`` says whether the source must bring an IMU log covering those frames (then the real path
  comes from :meth:`PlanContext.real_path`).
- :class:`ExternalMethod`: a tool with its own warp and zoom (ffmpeg's vid.stab): it gets the video and
  writes the output itself; no IMU, lens or camera path.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from fwstab.data.source import Source
from fwstab.errors import InputError
from fwstab.geometry.rolling_shutter import mid_row_time
from fwstab.geometry.rotations import qconj, qmul, sign_continuous
from fwstab.io.encoder import EncoderSettings
from fwstab.smoothing.base import PathStream


@dataclass(frozen=True)
class RealPath:
    """The real camera over a frame range from the gyro: mid-row times ``t (N,)``, the orientation there
    ``q_mid (N, 4)`` and per sampled row ``q_rows (N, R, 4)`` (one world frame, camera-to-world)."""

    t: np.ndarray
    q_mid: np.ndarray
    q_rows: np.ndarray


@dataclass(frozen=True)
class PlanContext:
    """What :meth:`Method.plan` gets: the input, the frames ``[start, stop)`` to stabilize, the source rows
    ``rows (R,)`` (px) the warp samples the real camera at, and a progress callback (called with a count of
    work done, or None). ``horizon_lock`` / ``pitch_lock`` (0..1) are set only for a method that levels its
    own path (:attr:`Method.levels_itself`); every other IMU method is levelled after ``plan``
    (:mod:`fwstab.methods.horizon`). ``lens_correction``: the warp's (``warp.lens_correction``), for a method
    that plans against the output's projection (``optimal``'s crop budget). ``smoothing_limit``: per frame
    of ``frames``, a factor in ``(0, 1]`` by which a method that :attr:`~Method.limits_smoothing` lowers its
    smoothing there (the zoom limit's feedback, :mod:`fwstab.stabilize.zoom_limit`); None = not lowered."""

    source: Source
    frames: tuple[int, int]
    rows: np.ndarray
    progress: Callable[[int], None] | None = None
    horizon_lock: float = 0.0
    pitch_lock: float = 0.0
    lens_correction: float = 1.0
    smoothing_limit: np.ndarray | None = None

    @property
    def whole_clip(self) -> bool:
        return self.frames == (0, self.source.n_frames)

    def real_path(self) -> RealPath:
        """The gyro-integrated real path of ``frames`` (``source.imu`` with its orientation and time offset)."""
        src = self.source
        a, b = self.frames
        H, ro = src.camera.height, src.readout
        t_mid = mid_row_time(src.t_start[a:b], H, ro)
        track = src.track(a, b)
        return RealPath(t_mid, track.at(t_mid), track.per_frame_rows(src.t_start[a:b], H, ro, self.rows))

    def intended(self, t: np.ndarray, q_real: np.ndarray) -> np.ndarray | None:
        """A synthetic clip's intended path at ``t``, moved into the frame of ``q_real`` (the IMU track's world
        frame) at the first sample; None without ground truth."""
        clip = self.source.clip
        if not clip.has_gt:
            return None
        gt = clip.gt()
        q_true0 = gt.true_track().at(t[:1], extrapolate=True)[0]
        align = qmul(q_real[0], qconj(q_true0))
        return qmul(align[None], gt.intended_track().at(t, extrapolate=True))


@dataclass(frozen=True)
class WarpPlan:
    """The warp's inputs for frames ``[start, stop)``: ``q_virtual (N, 4)`` and the real per-row orientations
    ``q_rows (N, R, 4)`` (same world frame; rows as :attr:`PlanContext.rows`); for the plot and the saved
    path, the mid-row times ``t (N,)`` and the real / virtual paths in a common frame (``plot_intended`` on
    synthetic clips). ``q_fallback (N, 4)``: a path the method accepts in place of its own, frame by frame (the
    learned model: its classical prior, the network's residual zeroed), toward which the zoom guard moves
    ``q_virtual`` where it would need more zoom than the fallback (:func:`fwstab.stabilize.zoom_limit.guard_zoom`);
    None: no guard."""

    t: np.ndarray
    q_virtual: np.ndarray
    q_rows: np.ndarray
    plot_real: np.ndarray
    plot_virtual: np.ndarray
    plot_intended: np.ndarray | None = None
    q_fallback: np.ndarray | None = None
    #: frames (absolute indices) the method itself says it could not hold inside its own budget (``optimal``)
    unheld: np.ndarray | None = None

    def with_virtual(self, q_virtual: np.ndarray) -> WarpPlan:
        """This plan with the virtual camera ``q_virtual``; the plot's virtual path (in the plot's frame) gets the
        same change relative to the old one (the horizon lock, the zoom limit)."""
        corr = qmul(qconj(np.asarray(self.q_virtual, float)), q_virtual)
        plot_v = sign_continuous(qmul(np.asarray(self.plot_virtual, float), corr))
        return replace(self, q_virtual=q_virtual, plot_virtual=plot_v)


class Method(ABC):
    """An in-house stabilization method: the virtual camera for our shared warp and zoom."""

    #: whether the source must bring an IMU log covering the frames (False: the method estimates motion)
    uses_imu: bool = True
    #: a folder the run owns for the method's temporaries (set by the stabilize run: beside its output, removed
    #: at its end and, after a killed run, by the next one); None: the method uses the system's temporary folder
    scratch: Path | None = None
    #: whether ``plan`` applies ``ctx.horizon_lock`` / ``ctx.pitch_lock`` itself (else a post-step does)
    levels_itself: bool = False
    #: whether ``plan`` follows ``ctx.smoothing_limit`` (smooths less where the zoom limit is exceeded)
    limits_smoothing: bool = False

    @property
    def name(self) -> str:
        return type(self).__name__

    @abstractmethod
    def plan(self, ctx: PlanContext) -> WarpPlan:
        """The warp's inputs for ``ctx.frames`` of ``ctx.source``."""

    def path_stream(self) -> PathStream | None:
        """A :class:`~fwstab.smoothing.base.PathStream` computing ``plan``'s virtual camera from the real path
        fed chunk by chunk (bounded look-ahead: the streaming path of :mod:`fwstab.stabilize.stream`, a live
        mode's), or None (the default): the method plans the whole clip at once."""
        return None

    #: whether :meth:`prepared_sync` prepares the clip (the model: flow and foreground over every frame)
    prepares_clip: bool = False

    def prepared_sync(
        self,
        source: Source,
        progress: Callable[[int], None] | None = None,
        window_s: float | None = 10.0,
        max_pairs: int | None = 300,
    ) -> tuple[float, float] | None:
        """``(offset s, confidence)`` of the IMU time offset this method's own clip preparation estimates (the
        model's sync, from the flow it computes anyway), which ``sync=auto`` then uses instead of a flow pass of
        its own; None (the default): the method prepares nothing. ``progress`` counts the frames prepared;
        ``window_s`` and ``max_pairs`` are the app's ``sync_window_s`` and ``sync_pairs``."""
        return None

    def prepared_pairs(self, source: Source, pairs: Any, step: int, cam: Any, bands: int = 1, progress=None) -> Any:
        """``(rotvec (M, 3), rows (M, 2), band_rotvec (M, bands, 3), band_rows (M, bands, 2))``: the flow
        rotations of the whole-flight sync's measured frame pairs (first frames ``pairs``, fitted at ``step``, DIS
        ``medium`` at ``cam``'s size) from this method's clip preparation, made now on its own gray frames, so
        that the sync decodes no frame; None (the default): the sync decodes its windows. ``progress`` counts
        the frames prepared."""
        return None


def require_method(obj: object) -> Method | ExternalMethod:
    """``obj`` if it is a :class:`Method` or an :class:`ExternalMethod`, else one error line."""
    if not isinstance(obj, (Method, ExternalMethod)):
        raise InputError(None, f"method {type(obj).__name__} is neither a Method nor an ExternalMethod")
    return obj


class ExternalStats(Protocol):
    frames: int
    seconds: float
    out: Path
    side_by_side: Path | None

    @property
    def fps(self) -> float: ...


@dataclass(frozen=True)
class ExternalJob:
    """What an :class:`ExternalMethod` is asked to do: stabilize ``video`` into ``out`` (atomically) with the
    ``encoder`` settings, optionally also writing ``side_by_side`` (input | output) and copying the audio."""

    video: Path
    out: Path
    encoder: EncoderSettings
    overwrite: bool = False
    side_by_side: Path | None = None
    audio: bool = True


class ExternalMethod(ABC):
    """A stabilizer with its own warp and zoom that writes the output video itself."""

    @property
    def name(self) -> str:
        return type(self).__name__

    @abstractmethod
    def stabilize_video(self, job: ExternalJob) -> ExternalStats:
        """Carry out ``job``."""
