"""The IMU orientation of a recording chosen by the sync search, when neither the user, the log
nor the camera says it: each of the 24 proper orientation strings is synced against the video's optical-flow
rotations (:func:`fwstab.motion.sync.estimate_orientation`), and the best is taken only when it is clearly
best: its fit cost at most :data:`MARGIN` of the runner-up's, at confidence >= :data:`MIN_CONFIDENCE`; or, when the
margin is narrower (up to :data:`AGREE_MARGIN`), when the same orientation also wins on each of
:data:`WINDOWS` stretches of the frame pairs on its own (independent evidence, not one lucky stretch); else an
:class:`~fwstab.errors.InputError` asks for ``orientation=`` and says what each stretch chose.

Used by the stabilizer's sync (:mod:`fwstab.stabilize.autosync`) and, through the import config's
``orientation_search`` (``_target_: fwstab.motion.orientation.OrientationSearch``), by the import.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from fwstab.errors import InputError
from fwstab.imu.data import ImuData
from fwstab.motion.sync import SyncResult, estimate_orientation

MARGIN = 0.5
MIN_CONFIDENCE = 0.3
#: a narrower margin is accepted when each of WINDOWS stretches of the pairs (at least MIN_WINDOW_PAIRS each) agrees
AGREE_MARGIN, WINDOWS, MIN_WINDOW_PAIRS = 0.8, 3, 20


def window_winners(raw: ImuData, s_a: np.ndarray, s_b: np.ndarray, rotvec: np.ndarray, **kw) -> list[str]:
    """The best orientation of each of :data:`WINDOWS` consecutive stretches of the measured pairs (fewer when
    there are too few pairs for :data:`MIN_WINDOW_PAIRS` each; none below two stretches); ``kw``: the search's
    (:func:`~fwstab.motion.sync.estimate_offset`)."""
    ok = np.flatnonzero(np.isfinite(rotvec).all(axis=1))
    k = min(WINDOWS, len(ok) // MIN_WINDOW_PAIRS)
    if k < 2:
        return []
    winners = []
    for part in np.array_split(ok, k):
        winners.append(estimate_orientation(raw, s_a[part], s_b[part], rotvec[part], **kw)[0].orientation)
    return winners


def choose_orientation(
    raw: ImuData, s_a: np.ndarray, s_b: np.ndarray, rotvec: np.ndarray, where=None, **kw
) -> tuple[SyncResult, str]:
    """The clearly best orientation's sync result and a one-line note saying how clear (module docstring);
    ``kw``: the offset search's (``search``, ``coarse_step``: :func:`~fwstab.motion.sync.estimate_offset`)."""
    res = estimate_orientation(raw, s_a, s_b, rotvec, **kw)
    best, second = res[0], res[1]
    margin = best.cost / max(second.cost, 1e-30)
    how = ""
    if margin > MARGIN or best.confidence < MIN_CONFIDENCE:
        winners = window_winners(raw, s_a, s_b, rotvec, **kw) if margin <= AGREE_MARGIN else []
        agreed = bool(winners) and all(w == best.orientation for w in winners)
        if not agreed or best.confidence < MIN_CONFIDENCE:
            said = f"; the {len(winners)} stretches of the video chose {', '.join(winners)}" if winners else ""
            raise InputError(
                where,
                f"the IMU orientation is unknown and the sync search cannot tell it: best {best.orientation} (cost "
                f"{margin:.2f} of the runner-up {second.orientation}'s, confidence {best.confidence:.2f}){said}; is "
                "there enough rotation in the video? Pass orientation=<string>",
            )
        how = f", and the best on each of {len(winners)} stretches of the video on its own"
    note = (
        f"IMU orientation {best.orientation} chosen by the sync search (24 candidates; fit cost {margin:.2f} of "
        f"the runner-up {second.orientation}'s, confidence {best.confidence:.2f}{how}); orientation= overrides it"
    )
    return best, note


@dataclass(frozen=True)
class OrientationSearch:
    """``search(video, imu_raw, camera, readout, frame_times)`` -> ``(orientation, note)`` over the first
    ``window_s`` seconds of ``video`` (DIS flow at ``working_width`` px)."""

    window_s: float = 10.0
    working_width: int = 320

    def __call__(self, video: Path, imu_raw: ImuData, camera, readout: float, t_start: np.ndarray):
        import math

        from fwstab.io.video import iter_frames
        from fwstab.motion.flow.dis import DISFlow
        from fwstab.motion.prepare import working_camera
        from fwstab.motion.rotation import flow_rotations

        cam = working_camera(camera, int(self.working_width))
        fps = 1.0 / float(np.median(np.diff(t_start))) if len(t_start) > 1 else 30.0
        stop = min(len(t_start), int(math.ceil(self.window_s * fps)) + 1)
        frames = (img for _, _, img in iter_frames(video, fmt="gray", stop=stop))
        rv_a, rows_a = flow_rotations(frames, DISFlow(), cam)
        k = len(rv_a)
        s_a = t_start[:k] + rows_a[:, 0] * readout
        s_b = t_start[1 : k + 1] + rows_a[:, 1] * readout
        best, note = choose_orientation(imu_raw, s_a, s_b, rv_a, video)
        return best.orientation, note
