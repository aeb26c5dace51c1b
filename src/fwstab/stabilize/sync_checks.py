"""Checks of the time and axis model against the video, made with the sync's frame-pair rotations (the flow's
and the gyro's), so that a wrong model is said before it becomes an output shakier than its input:

- :func:`units_problem`: the gyro's rotation against the video's: a gyro about ``π / 180`` or ``180 / π`` of the
  video's is a unit mistake (deg/s read as rad/s, or back), one that hardly turns while the video does has a
  wrong scale (a ``.gcsv``'s ``gscale``), one far off either way cannot be this video's;
- :func:`declared_orientation`: a declared orientation (the log's, the camera's or the user's) against all 24: a
  clearly better one is named (a warning with the option to use it), a declared one that fits not at all while
  another does is refused;
- :func:`eis_check`: the video turning much less than its gyro says, frame pair by frame pair: frames already
  stabilized in the camera are refused; flow that only measured less of the gyro's motion (heavy compression,
  blur, noise: it still follows the gyro pair by pair) is a warning;
- :func:`shake_check`: after planning, the output's own frame-to-frame motion (the flow's rotations composed
  with the stabilizing corrections) against the input's: an output that shakes more than its input is said.
"""

from __future__ import annotations

import logging
import math

import numpy as np

from fwstab.errors import InputError
from fwstab.geometry.rotations import qconj, qexp, qlog, qmul
from fwstab.motion.orientation import MARGIN, MIN_CONFIDENCE
from fwstab.motion.sync import SyncResult, estimate_orientation, gyro_rates_at

log = logging.getLogger(__name__)

#: another orientation this much better (cost ratio) at this confidence makes the declared one impossible
DECISIVE_MARGIN, DECISIVE_CONFIDENCE = 0.1, 0.8
#: a pair counts for the unit checks when the video turns at least this much over it (rad)
MIN_TURN = math.radians(0.05)


def units_problem(imu, s_a: np.ndarray, s_b: np.ndarray, rotvec: np.ndarray, offset: float) -> str | None:
    """One line when the gyro's rotation per frame pair, at ``offset``, cannot be the video's (module docstring),
    else None (also when the video is too still to judge)."""
    f = np.linalg.norm(rotvec, axis=1)
    ok = np.isfinite(f) & (f > MIN_TURN)
    if ok.sum() < 10:
        return None
    g = np.linalg.norm(gyro_rates_at(imu, s_a, s_b, offset) * (s_b - s_a)[:, None], axis=1)
    fm, gm = float(np.median(f[ok])), float(np.median(g[ok]))
    video = f"the video turns {math.degrees(fm):.3g} deg per frame pair (median)"
    if gm < fm / 200.0:
        return (
            f"the gyro hardly turns ({math.degrees(gm):.2g} deg per frame pair) while {video}: its scale is wrong "
            "(a .gcsv's gscale line? a log of another recording?)"
        )
    ratio = fm / gm
    if 1 / 80 < ratio < 1 / 40:
        return (
            f"the gyro turns {1 / ratio:.0f}x as much as the video ({video}): deg/s given as rad/s? (a plain csv "
            "is rad/s: convert it, or import it with import_format.gyro_unit=deg/s)"
        )
    if 40 < ratio < 80:
        return f"the gyro turns 1/{ratio:.0f} of the video's rotation ({video}): rad/s given as deg/s?"
    if ratio > 4:
        return f"the gyro turns 1/{ratio:.1f} of the video's rotation ({video}): a wrong gyro scale or another log?"
    return None


def declared_orientation(
    imu_raw, declared: str, s_a: np.ndarray, s_b: np.ndarray, rotvec: np.ndarray, where
) -> tuple[str | None, list[SyncResult]]:
    """``(warning or None, the 24 fits best first)`` for the ``declared`` orientation of a log whose raw axes are
    ``imu_raw``: a warning when another fits clearly better (at most :data:`~fwstab.motion.orientation.MARGIN` of
    the declared one's cost, at confidence :data:`~fwstab.motion.orientation.MIN_CONFIDENCE` or more); an
    :class:`InputError` naming ``where`` when the declared one cannot be right: it fits below that confidence, or
    the other decisively (:data:`DECISIVE_MARGIN` of its cost at :data:`DECISIVE_CONFIDENCE`)."""
    fits = estimate_orientation(imu_raw, s_a, s_b, rotvec)
    best = fits[0]
    mine = next((r for r in fits if r.orientation == declared), None)
    if mine is None or best.orientation == declared:
        return None, fits
    margin = best.cost / max(mine.cost, 1e-30)
    if margin > MARGIN or best.confidence < MIN_CONFIDENCE:
        return None, fits
    said = (
        f"{best.orientation} fits the video far better than the declared IMU orientation {declared} (cost "
        f"{margin:.2f} of {declared}'s, confidence {best.confidence:.2f} against {mine.confidence:.2f})"
    )
    if mine.confidence < MIN_CONFIDENCE or (margin < DECISIVE_MARGIN and best.confidence >= DECISIVE_CONFIDENCE):
        raise InputError(where, f"{said}: the declared one cannot be right; pass orientation={best.orientation}")
    return f"{said}; orientation={best.orientation} uses it", fits


#: the EIS check: the video's rotation from optical flow below EIS_RATIO of the gyro's means the frames were
#: already stabilized in the camera (EIS, HyperSmooth, RockSteady; warping them with the gyro adds shake), unless
#: the flow's rotation still follows the gyro's pair by pair: a share TRACKING_R2 or more of its variance
#: explained by a scaled gyro (an EIS-held video: ~0.04; H.264 at CRF 40, where DIS sees 0.16-0.32x: 0.65-0.82)
EIS_RATIO, TRACKING_R2 = 0.35, 0.5
EIS_MESSAGE = (
    "the video turns {ratio:.2f}x as much as its gyro says: it looks stabilized in the camera (EIS / HyperSmooth "
    "/ RockSteady). Record with in-camera stabilization off, or use method=flow_only; allow_eis=true goes on anyway"
)


def rotation_tracking(
    imu, s_a: np.ndarray, s_b: np.ndarray, rotvec: np.ndarray, offset: float
) -> tuple[float, float] | None:
    """``(ratio, r2)`` over the frame pairs where the gyro turns more than 0.1 deg at ``offset``: the median
    rotation the flow sees over the gyro's, and the share of the flow's rotation vectors explained by the gyro's
    times one least-squares scale (1: a scaled copy; ~0: unrelated). None with fewer than 10 such pairs (too
    still to judge)."""
    g = gyro_rates_at(imu, s_a, s_b, offset) * (s_b - s_a)[:, None]
    gn, f = np.linalg.norm(g, axis=1), np.asarray(rotvec, dtype=np.float64)
    ok = np.isfinite(f).all(axis=1) & (gn > math.radians(0.1))
    if ok.sum() < 10:
        return None
    f, g, gn = f[ok], g[ok], gn[ok]
    ratio = float(np.median(np.linalg.norm(f, axis=1)) / np.median(gn))
    k = float(np.sum(f * g) / np.sum(g * g))
    ff = float(np.sum(f * f))
    r2 = 1.0 - float(np.sum((f - k * g) ** 2)) / ff if ff > 0 else 0.0
    return ratio, r2


def eis_check(
    imu, s_a: np.ndarray, s_b: np.ndarray, rotvec: np.ndarray, offset: float, video, allow_eis: bool, notes: list
) -> float | None:
    """The flow-to-gyro rotation ratio (:func:`rotation_tracking`; None: too still to judge) after the EIS check:
    under :data:`EIS_RATIO` without tracking the gyro an error naming ``video`` (unless ``allow_eis``), with it a
    warning appended to ``notes``."""
    got = rotation_tracking(imu, s_a, s_b, rotvec, offset)
    if got is None:
        return None
    ratio, r2 = got
    if ratio < EIS_RATIO and r2 < TRACKING_R2 and not allow_eis:
        raise InputError(video, EIS_MESSAGE.format(ratio=ratio))
    if ratio < EIS_RATIO and r2 >= TRACKING_R2:
        msg = (
            f"the video turns {ratio:.2f}x as much as its gyro says, but in step with it (R² {r2:.2f}): the flow "
            "measures less of the motion (heavy compression, blur, noise), or a weak in-camera stabilization was "
            "on; going on with the gyro"
        )
        notes.append(msg)
        log.warning(msg)
    return ratio


def _rates(q: np.ndarray) -> np.ndarray:
    return qlog(q)


def shake_check(
    pair_frames: np.ndarray,
    pair_rotvec: np.ndarray,
    q_real: np.ndarray,
    q_virtual: np.ndarray,
    first: int,
    tolerance: float = 1.05,
) -> str | None:
    """One line when the output shakes more than its input at the flow's measured frame pairs, else None.

    ``pair_frames (M,)``: the first frame (absolute index) of each measured pair ``k -> k + 1``, ``pair_rotvec
    (M, 3)`` the video's rotation over it (flow, camera axes of frame ``k``); ``q_real`` / ``q_virtual`` ``(N, 4)``
    the plan's real and virtual cameras of frames ``first .. first + N - 1`` (one world frame). The output's
    rotation over a pair is ``c_k^-1 ⊗ R_k ⊗ c_{k+1}`` with ``c = q_real^-1 ⊗ q_virtual``; the shake is the RMS
    change of the rotation rate between successive measured pairs at most 3 frames apart."""
    k = np.asarray(pair_frames, dtype=np.int64) - int(first)
    rv = np.asarray(pair_rotvec, dtype=np.float64)
    n = len(q_real)
    ok = (k >= 0) & (k + 1 < n) & np.isfinite(rv).all(axis=1)
    k, rv = k[ok], rv[ok]
    if len(k) < 20:
        return None
    c = qmul(qconj(np.asarray(q_real, float)), np.asarray(q_virtual, float))
    r_out = _rates(qmul(qmul(qconj(c[k]), qexp(rv)), c[k + 1]))
    near = np.diff(k) <= 3
    if near.sum() < 10:
        return None
    shake_in = float(np.sqrt(np.mean(np.sum(np.diff(rv, axis=0)[near] ** 2, axis=1))))
    shake_out = float(np.sqrt(np.mean(np.sum(np.diff(r_out, axis=0)[near] ** 2, axis=1))))
    if shake_out <= tolerance * shake_in:
        return None
    return (
        f"the output shakes more than its input ({math.degrees(shake_out):.3f} against "
        f"{math.degrees(shake_in):.3f} deg of rate change per frame at {int(near.sum())} measured frame pairs): the "
        "gyro path does not describe this video; check orientation=, time_offset=, readout= and lens="
    )
