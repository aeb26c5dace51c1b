"""``method=flow_only``: no IMU; the camera path is integrated from optical-flow rotations and smoothed with
``inner`` (see :mod:`fwstab.smoothing.flow_only` for why the per-frame correction relative to the real camera
is drift-free and what the warp then gets)."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from fwstab.errors import InputError
from fwstab.geometry.rolling_shutter import mid_row_time
from fwstab.methods.contract import Method, PlanContext, WarpPlan
from fwstab.motion.flow.dis import DISFlow
from fwstab.motion.prepare import working_camera
from fwstab.motion.rotation import clip_flow_rotations
from fwstab.smoothing.base import Smoother
from fwstab.smoothing.flow_only import FlowPath, flow_path, rescale_to_mid_rows
from fwstab.smoothing.gyroflow_default import GyroflowDefault


class FlowOnly(Method):
    """Smooth the flow-integrated path with ``inner`` (default :class:`GyroflowDefault`); no IMU is used.
    The flow is computed with ``flow`` (default OpenCV DIS "medium") at ``working_width``, rotations fitted on
    samples ``step`` px apart."""

    uses_imu = False

    def __init__(
        self, inner: Smoother | None = None, flow: Any = None, working_width: int = 320, step: int = 4
    ) -> None:
        self.inner = GyroflowDefault() if inner is None else inner
        self.flow = flow
        self.working_width = int(working_width)
        self.step = int(step)

    def path(self, t: np.ndarray, rotvecs: np.ndarray, q0: np.ndarray | None = None) -> FlowPath:
        """Integrate ``rotvecs (N-1, 3)`` (between consecutive frames' mid rows) and smooth with ``inner``."""
        return flow_path(t, rotvecs, self.inner, q0)

    def corrections_from_rotations(self, t: np.ndarray, rotvecs: np.ndarray) -> np.ndarray:
        """Per-frame corrections ``Δ (N, 4)`` relative to the real camera."""
        return self.path(t, rotvecs).corrections

    @staticmethod
    def rotations_from_clip(
        clip: Any,
        flow_backend: Any = None,
        working_width: int = 320,
        step: int = 4,
        progress: Callable[[int], None] | None = None,
    ) -> tuple[np.ndarray, np.ndarray]:
        """Flow rotations ``(N-1, 3)`` between the clip's frames' mid rows (and the fitted rows ``(N-1, 2)``),
        streaming the clip once with ``flow_backend`` (default DIS medium) at ``working_width``."""
        backend = DISFlow() if flow_backend is None else flow_backend
        cam = working_camera(clip.camera, working_width)
        rv, rows = clip_flow_rotations(clip, backend, cam, step=step, progress=progress)
        ft = clip.frame_times()
        rv = rescale_to_mid_rows(rv, ft.t_start, rows, clip.camera.height, clip.meta.readout)
        return rv, rows

    def run(self, clip: Any, progress: Callable[[int], None] | None = None) -> FlowPath:
        """The whole IMU-free method on a :class:`~fwstab.data.Clip` (its IMU, if any, is ignored)."""
        rv, _ = self.rotations_from_clip(clip, self.flow, self.working_width, self.step, progress)
        ft = clip.frame_times()
        t = mid_row_time(ft.t_start, clip.camera.height, clip.meta.readout)
        return self.path(t, rv)

    def plan(self, ctx: PlanContext) -> WarpPlan:
        if not ctx.whole_clip:
            raise InputError(None, "an IMU-free method stabilizes whole clips only (no allow_partial)")
        src = ctx.source
        path = self.run(src.clip, ctx.progress)
        q_v, q_rows = path.warp_inputs(src.camera.height, src.readout, ctx.rows)
        return WarpPlan(path.t, q_v, q_rows, path.q_flow, path.q_virtual)

    def __repr__(self) -> str:
        return f"FlowOnly(inner={self.inner!r}, flow={self.flow!r}, working_width={self.working_width})"
