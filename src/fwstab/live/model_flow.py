"""The network's flow input of each frame pair in a live run (:class:`LiveFlow`, used by
:class:`~fwstab.live.model.ModelPath`), as the inference preparation (:func:`fwstab.motion.prepare.prepare_clip`)
computes it."""

from __future__ import annotations

import math
from typing import Any

import cv2
import numpy as np

from fwstab.config import build_component, to_dataclass
from fwstab.errors import InputError
from fwstab.geometry.camera import CameraModel
from fwstab.io.video import luma_of
from fwstab.methods.model import INFERENCE_SYNC
from fwstab.motion.prepare import PrepareConfig, resize_flow, working_camera


class LiveFlow:
    """The network's flow input of each frame pair as the inference preparation computes it (:mod:`fwstab.live.model`):
    the luma at the working size, the checkpoint's flow backend, the foreground removal against the
    gyro-predicted rotational flow of 9 rows per frame (only when the checkpoint's preparation syncs: without a
    sync it has no prediction either), resized to the store size and rounded to float16 as stored. Pairs
    closing within the first ``window_s`` s pass the foreground step rounded to float16 as well (the
    preparation holds those back until its sync is known)."""

    def __init__(self, cfg: dict[str, Any], camera: CameraModel, readout: float, where: Any = None) -> None:
        m = cfg.get("motion")
        if not isinstance(m, dict) or not all(k in m for k in ("flow", "foreground", "prepare")):
            raise InputError(where, "not a fwstab checkpoint (no motion flow / foreground / prepare)")
        self.flow = build_component(m["flow"], ("fwstab.motion",), "motion.flow", where)
        self.fg = build_component(m["foreground"], ("fwstab.motion",), "motion.foreground", where)
        self.pcfg = to_dataclass(PrepareConfig, m["prepare"], "checkpoint motion.prepare")
        self.cam = working_camera(camera, self.pcfg.working_width)
        self.readout = float(readout)
        self.rows = np.linspace(0, self.cam.height - 1, 9)
        self.predict = self.fg is not None and self.pcfg.sync.enabled
        self.window_s = float(INFERENCE_SYNC[0] or math.inf)
        w = cfg.get("window") or {}
        self.clean = bool(w.get("use_clean_flow", True))

    def gray(self, frame: Any) -> np.ndarray:
        return luma_of(frame, (self.cam.width, self.cam.height), lut_first=False)

    def row_times(self, t_start: float) -> np.ndarray:
        return t_start + self.rows / self.cam.height * self.readout

    def predicted(self, rows_a: np.ndarray | None, rows_b: np.ndarray | None) -> np.ndarray | None:
        """``(2, H, W)``: the gyro-predicted rotational flow of a pair at the working size from the real cameras of
        its frames' 9 rows (None where the preparation predicts none)."""
        if not (self.clean and self.fg is not None and self.predict):
            return None
        from fwstab.motion.rotational_flow import rotational_flow

        c = rotational_flow(self.cam, rows_a[None], rows_b[None], self.pcfg.predicted_step)[0]
        wh = (self.cam.width, self.cam.height)
        return np.stack([cv2.resize(x, wh, interpolation=cv2.INTER_LINEAR) for x in c])

    def stored(self, f: np.ndarray, a: np.ndarray, pred: np.ndarray | None, early: bool) -> np.ndarray:
        """``(2, h, w)`` float32: the stored flow of the pair ``a -> b`` (gray images) from its flow ``f`` (the
        flow backend's ``self.flow.compute(a, b)``, run apart: it releases the GIL) and its :meth:`predicted`
        flow ``pred``; ``early``: within the first ``window_s``."""
        size = tuple(self.pcfg.store_size)
        if not self.clean:
            return resize_flow(f, size).astype(np.float16).astype(np.float32)
        if early:
            f = f.astype(np.float16).astype(np.float32)
        fc = f if self.fg is None else self.fg(f, pred, image=a).flow_clean
        return resize_flow(fc, size).astype(np.float16).astype(np.float32)


class _Deferred:
    """A job run when its result is asked for (:class:`SerialPool`)."""

    def __init__(self, fn: Any, args: tuple) -> None:
        self.fn, self.args = fn, args

    def result(self) -> Any:
        return self.fn(*self.args)


class SerialPool:
    """The pool of ``ModelPath(worker=False)``: each job runs in the calling thread when its result is taken."""

    def submit(self, fn: Any, *args: Any) -> _Deferred:
        return _Deferred(fn, args)
