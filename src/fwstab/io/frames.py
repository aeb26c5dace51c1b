"""Per-frame timing of a video: :class:`FrameTimes`.

It lives in ``io`` (not beside the clip layout in :mod:`fwstab.data.clip`) because the format readers
(e.g. :mod:`fwstab.io.deepfvs`) return it, and ``io`` sits below ``data``: ``data`` may import ``io``,
never the reverse.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class FrameTimes:
    """Start-of-exposure time per frame (video clock, s); exposure and readout per frame when known."""

    t_start: np.ndarray
    exposure: np.ndarray | None = None
    readout: np.ndarray | None = None

    def __len__(self) -> int:
        return int(self.t_start.shape[0])
