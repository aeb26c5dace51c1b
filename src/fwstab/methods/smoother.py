"""The adapter that makes a classical IMU smoother (:class:`fwstab.smoothing.base.Smoother`) a
:class:`~fwstab.methods.contract.Method`: ``smooth(t, q_real)`` on the frames' mid-row times and the
gyro-integrated real orientations there; the warp uses the real orientation of every sampled row (rolling
shutter). Each ``conf/method/<name>.yaml`` of such a method targets a subclass in ``methods/<name>.py`` that
names its smoother class; the config keys are the smoother's constructor arguments."""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np

from fwstab.methods.contract import Method, PlanContext, WarpPlan
from fwstab.smoothing.base import PathStream, Smoother


class SmootherMethod(Method):
    """``plan``: the real path from the gyro, ``q_virtual = smoother.smooth(t, q_mid)``. Subclasses set
    :attr:`smoother_class`; ``SmootherMethod(smoother=obj)`` wraps an already built smoother."""

    smoother_class: ClassVar[type[Smoother] | None] = None
    uses_imu = True

    def __init__(self, smoother: Smoother | None = None, **options: Any) -> None:
        if smoother is None:
            if self.smoother_class is None:
                raise TypeError(f"{type(self).__name__} needs a smoother")
            smoother = self.smoother_class(**options)
        elif options:
            raise TypeError(f"{type(self).__name__}: options {sorted(options)} given with a built smoother")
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
