"""No stabilization: virtual = real (the raw input, for reference). Through the shared warp this still
undistorts the lens and removes rolling-shutter skew within each frame (every row is mapped to the mid-row
orientation), so it isolates what the smoothing itself adds."""

from __future__ import annotations

import numpy as np

from fwstab.smoothing.base import Smoother, as_path


class None_(Smoother):
    """``method=none``: ``q_virtual = q_real`` (normalised, sign-continuous copy). The trailing underscore is
    PEP 8's for a name that is a keyword (config ``none``, file ``none.py``)."""

    def smooth(self, t: np.ndarray, q_real: np.ndarray) -> np.ndarray:
        return as_path(t, q_real)[1]

    def __repr__(self) -> str:
        return "None_()"
