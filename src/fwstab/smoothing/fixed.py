"""Fixed camera: the virtual camera holds one orientation for the whole clip (Gyroflow's "Fixed").

Only sensible for short clips of a roughly stationary platform (a tripod shot, a hover): any real pan leaves
the crop, so expect black borders or a large adaptive zoom. With the *true* orientations on a synthetic clip
it is the cleanest test of the warp: the output should then show no rotation at all (SPEC 5.8).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from fwstab.smoothing.base import Smoother, as_path


class Fixed(Smoother):
    """Hold the orientation of frame ``frame`` (default the first; negative counts from the end), or the
    given ``reference`` quaternion ``(w, x, y, z)`` (camera-to-world, normalised here) when set. The output is
    exactly the same quaternion for every frame."""

    def __init__(self, reference: Sequence[float] | None = None, frame: int = 0) -> None:
        self.reference = None if reference is None else np.asarray(reference, dtype=np.float64).reshape(4)
        if self.reference is not None:
            n = float(np.linalg.norm(self.reference))
            if not np.isfinite(n) or n < 1e-9:
                raise ValueError(f"Fixed: reference must be a non-zero quaternion, got {reference}")
            self.reference = self.reference / n
        self.frame = int(frame)

    def smooth(self, t: np.ndarray, q_real: np.ndarray) -> np.ndarray:
        _, q = as_path(t, q_real)
        if self.reference is not None:
            ref = self.reference
        else:
            if not -len(q) <= self.frame < len(q):
                raise ValueError(f"Fixed: frame {self.frame} outside the clip's {len(q)} frames")
            ref = q[self.frame]
        return np.repeat(ref[None, :], len(q), axis=0)

    def __repr__(self) -> str:
        ref = None if self.reference is None else self.reference.tolist()
        return f"Fixed(reference={ref}, frame={self.frame})"
