"""The adapter that makes a classical IMU smoother (:class:`fwstab.smoothing.base.Smoother`) a
:class:`~fwstab.methods.contract.Method`: ``smooth(t, q_real)`` on the frames' mid-row times and the
gyro-integrated real orientations there; the warp uses the real orientation of every sampled row (rolling
shutter). Each ``conf/method/<name>.yaml`` of such a method targets the smoother class itself
(``fwstab.smoothing.<name>.<Name>``, its keys the constructor's arguments) and
:func:`fwstab.methods.build_method` wraps the built smoother in :class:`SmootherMethod`."""

from __future__ import annotations

import numpy as np

from fwstab.methods.contract import Method, PlanContext, WarpPlan
from fwstab.smoothing.base import PathStream, Smoother


class SmootherMethod(Method):
    """``plan``: the real path from the gyro, ``q_virtual = smoother.smooth(t, q_mid)``."""

    uses_imu = True

    def __init__(self, smoother: Smoother) -> None:
        if not isinstance(smoother, Smoother):
            raise TypeError(f"SmootherMethod needs a Smoother, got {type(smoother).__name__}")
        self.smoother = smoother

    @property
    def name(self) -> str:
        return self.smoother.name

    @property
    def limits_smoothing(self) -> bool:  # type: ignore[override]
        return bool(self.smoother.limits_smoothing)

    def path_stream(self) -> PathStream | None:
        return self.smoother.stream()

    def plan(self, ctx: PlanContext) -> WarpPlan:
        real = ctx.real_path()
        if ctx.smoothing_limit is not None and self.limits_smoothing:
            q_v = self.smoother.smooth_limited(real.t, real.q_mid, ctx.smoothing_limit)
        else:
            q_v = self.smoother.smooth(real.t, real.q_mid)
        q_v = np.asarray(q_v, dtype=np.float64)
        return WarpPlan(real.t, q_v, real.q_rows, real.q_mid, q_v, ctx.intended(real.t, real.q_mid))

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self.smoother!r})"
