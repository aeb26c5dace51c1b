"""OpenCV DIS optical flow (Kroeger et al., "Fast Optical Flow using Dense Inverse Search", ECCV 2016).

The default backend (SPEC 5.3): the paper used SEA-RAFT, whose weights are not available here; DIS "medium"
is within ~0.3 px median end-point error of the true rotational flow on the synthetic clips
(``tests/motion/test_flow.py``) at a few ms per 320x180 frame pair on one core.

Presets are OpenCV's: ``ultrafast`` (finest scale 2, patch 8, stride 4, 12 gradient-descent iterations, no
variational refinement), ``fast`` (2 / 8 / 4 / 16 / 5 refinement iterations), ``medium`` (1 / 8 / 3 / 25 / 5).
Any parameter given explicitly overrides the preset's value. The cache key holds the *effective* values
(read back from OpenCV), so a preset and the same values spelled out share cached flow.
"""

from __future__ import annotations

from typing import Any

import cv2
import numpy as np

from fwstab.motion.flow.base import FlowBackend, to_chw

PRESETS: dict[str, int] = {
    "ultrafast": cv2.DISOPTICAL_FLOW_PRESET_ULTRAFAST,
    "fast": cv2.DISOPTICAL_FLOW_PRESET_FAST,
    "medium": cv2.DISOPTICAL_FLOW_PRESET_MEDIUM,
}


def _preset_id(preset: str) -> int:
    key = str(preset).lower()
    if key not in PRESETS:
        raise ValueError(f"unknown DIS preset {preset!r} (known: {', '.join(PRESETS)})")
    return PRESETS[key]


class DISFlow(FlowBackend):
    """OpenCV DIS flow with a preset and optional overrides.

    Args:
        preset: ``ultrafast`` | ``fast`` | ``medium`` (default).
        finest_scale: finest pyramid level computed (0 = full resolution; the flow is upsampled from there).
        patch_size: patch side in pixels.
        patch_stride: distance between patch centres (smaller = denser, slower).
        gradient_descent_iterations: inverse-search iterations per patch and scale.
        variational_refinement_iterations: iterations of the variational refinement (0 = off).
        variational_refinement_alpha / _delta / _gamma: smoothness, colour-constancy and gradient-constancy
            weights of the refinement.
        use_mean_normalization: normalise patch means (robust to illumination change).
        use_spatial_propagation: propagate good matches to neighbours (fewer outliers).
    ``None`` keeps the preset's value.
    """

    name = "dis"
    version = 1

    def __init__(
        self,
        preset: str = "medium",
        finest_scale: int | None = None,
        patch_size: int | None = None,
        patch_stride: int | None = None,
        gradient_descent_iterations: int | None = None,
        variational_refinement_iterations: int | None = None,
        variational_refinement_alpha: float | None = None,
        variational_refinement_delta: float | None = None,
        variational_refinement_gamma: float | None = None,
        use_mean_normalization: bool | None = None,
        use_spatial_propagation: bool | None = None,
    ) -> None:
        self.preset = str(preset).lower()
        _preset_id(self.preset)
        self.overrides: dict[str, Any] = {
            "finest_scale": finest_scale,
            "patch_size": patch_size,
            "patch_stride": patch_stride,
            "gradient_descent_iterations": gradient_descent_iterations,
            "variational_refinement_iterations": variational_refinement_iterations,
            "variational_refinement_alpha": variational_refinement_alpha,
            "variational_refinement_delta": variational_refinement_delta,
            "variational_refinement_gamma": variational_refinement_gamma,
            "use_mean_normalization": use_mean_normalization,
            "use_spatial_propagation": use_spatial_propagation,
        }
        for k in ("finest_scale", "gradient_descent_iterations", "variational_refinement_iterations"):
            v = self.overrides[k]
            if v is not None and int(v) < 0:
                raise ValueError(f"DIS {k} must be >= 0, got {v}")
        for k in ("patch_size", "patch_stride"):
            v = self.overrides[k]
            if v is not None and int(v) < 1:
                raise ValueError(f"DIS {k} must be >= 1, got {v}")
        ps, st = self.overrides["patch_size"], self.overrides["patch_stride"]
        self._dis = self._make()  # validates the combination once, here
        if ps is not None or st is not None:
            if self._dis.getPatchStride() > self._dis.getPatchSize():
                raise ValueError(
                    f"DIS patch_stride ({self._dis.getPatchStride()}) must not exceed patch_size "
                    f"({self._dis.getPatchSize()})"
                )

    def _make(self) -> cv2.DISOpticalFlow:
        d = cv2.DISOpticalFlow_create(_preset_id(self.preset))
        o = self.overrides
        setters = {
            "finest_scale": (d.setFinestScale, int),
            "patch_size": (d.setPatchSize, int),
            "patch_stride": (d.setPatchStride, int),
            "gradient_descent_iterations": (d.setGradientDescentIterations, int),
            "variational_refinement_iterations": (d.setVariationalRefinementIterations, int),
            "variational_refinement_alpha": (d.setVariationalRefinementAlpha, float),
            "variational_refinement_delta": (d.setVariationalRefinementDelta, float),
            "variational_refinement_gamma": (d.setVariationalRefinementGamma, float),
            "use_mean_normalization": (d.setUseMeanNormalization, bool),
            "use_spatial_propagation": (d.setUseSpatialPropagation, bool),
        }
        for k, (setter, typ) in setters.items():
            if o[k] is not None:
                setter(typ(o[k]))
        return d

    # the OpenCV object cannot be pickled (joblib workers): rebuild it on the other side
    def __getstate__(self) -> dict[str, Any]:
        s = dict(self.__dict__)
        s.pop("_dis", None)
        return s

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)
        self._dis = self._make()

    def params(self) -> dict[str, Any]:
        d = self._dis
        return {
            "finest_scale": int(d.getFinestScale()),
            "patch_size": int(d.getPatchSize()),
            "patch_stride": int(d.getPatchStride()),
            "gradient_descent_iterations": int(d.getGradientDescentIterations()),
            "variational_refinement_iterations": int(d.getVariationalRefinementIterations()),
            "variational_refinement_alpha": round(float(d.getVariationalRefinementAlpha()), 6),
            "variational_refinement_delta": round(float(d.getVariationalRefinementDelta()), 6),
            "variational_refinement_gamma": round(float(d.getVariationalRefinementGamma()), 6),
            "use_mean_normalization": bool(d.getUseMeanNormalization()),
            "use_spatial_propagation": bool(d.getUseSpatialPropagation()),
        }

    def cache_key(self) -> dict[str, Any]:
        return {**super().cache_key(), "opencv": cv2.__version__}

    def __repr__(self) -> str:
        over = ", ".join(f"{k}={v!r}" for k, v in self.overrides.items() if v is not None)
        return f"DISFlow(preset={self.preset!r}{', ' + over if over else ''})"

    def _compute(self, prev: np.ndarray, nxt: np.ndarray) -> np.ndarray:
        return to_chw(self._dis.calc(prev, nxt, None))
