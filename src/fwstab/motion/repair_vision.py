"""Frame rotations for the gyro repair (:mod:`fwstab.motion.repair_source`) beyond consecutive pairs: the
rotation *across* each gap or vibration burst, from the last frame before it straight to the first after it (a
longer span in pieces of at most :data:`MAX_SPAN_FRAMES` frames), and the anchored ones (:func:`anchored_pairs`:
from each piece's two end frames to every frame inside it).

A span's rotation bridged from consecutive pairs is their sum, and their errors (parallax of the near scene, the
flow's own bias, moving objects) add up over its frames; the flow between its two end frames has one pair's
error instead. It enters the solve as one more vision row (:class:`~fwstab.motion.repair.PairRotations`:
body rotation from the first frame's read-out time to the last's, with :func:`~fwstab.motion.repair.pair_sigma`
from its fit), beside the consecutive pairs over the gap, and is corrected to the gyro's terms like them.
"""

from __future__ import annotations

import itertools
import logging
from collections.abc import Callable
from typing import Any

import cv2
import numpy as np

from fwstab.data.source import Source
from fwstab.motion.prepare import working_camera
from fwstab.motion.repair_solve import PairRotations, pair_sigma
from fwstab.motion.rotation import rotation_from_flow

log = logging.getLogger(__name__)

#: a flow sample rests on texture when the local mean (7x7) of its squared Sobel gradient is at least this
#: (uint8 grey levels: ~4x what the synthetic clips' pixel noise alone gives at 320 px); flow in blank sky is
#: interpolated by DIS, not measured
TEXTURE_MIN = 200.0

#: one spanning (or anchored) flow covers at most this many frames (the flow's reach: on the validation clips
#: DIS's error from an anchor frame grows slowly up to ~12 frames and breaks down beyond 15); a longer span is cut
#: in pieces
MAX_SPAN_FRAMES = 10


def blank_mask(img: np.ndarray, texture_min: float = TEXTURE_MIN) -> np.ndarray:
    """``(H, W)`` bool: the pixels of the grey image ``img`` without texture (:data:`TEXTURE_MIN`)."""
    gx = cv2.Sobel(img, cv2.CV_32F, 1, 0, ksize=3)
    gy = cv2.Sobel(img, cv2.CV_32F, 0, 1, ksize=3)
    return cv2.boxFilter(gx * gx + gy * gy, -1, (7, 7)) < texture_min


def spanning_pairs(
    frame_t: np.ndarray, spans: list[tuple[float, float]], max_frames: int = MAX_SPAN_FRAMES
) -> np.ndarray:
    """``(M, 2)`` frames ``(a, b)`` across each span ``[t0, t1]`` (video clock): ``a`` the last frame whose mid
    row ``frame_t`` is before ``t0``, ``b`` the first after ``t1``, cut into pieces of at most ``max_frames``
    frames (as even as can be); pieces of one frame are left out (the consecutive pair is measured anyway)."""
    out = set()
    for t0, t1 in spans:
        a = int(np.searchsorted(frame_t, t0)) - 1
        b = int(np.searchsorted(frame_t, t1, side="right"))
        if a < 0 or b >= len(frame_t) or b - a < 2:
            continue
        n = -(-(b - a) // max_frames)
        cuts = np.unique(np.round(np.linspace(a, b, n + 1)).astype(np.int64))
        out.update((int(x), int(y)) for x, y in itertools.pairwise(cuts.tolist()) if y - x >= 2)
    return np.array(sorted(out), dtype=np.int64).reshape(-1, 2)


def anchored_pairs(
    frame_t: np.ndarray, spans: list[tuple[float, float]], max_frames: int = MAX_SPAN_FRAMES
) -> np.ndarray:
    """``(M, 2)`` frames: the :func:`spanning_pairs` pieces ``(a, b)`` of each span and, inside each piece, the
    flow from its anchor ``a`` to every frame ``k`` between and from every ``k`` to its anchor ``b`` (each
    frame's orientation pinned from both ends with one pair's error; pairs of one frame left out)."""
    out = set()
    for a, b in spanning_pairs(frame_t, spans, max_frames).tolist():
        out.add((a, b))
        for k in range(a + 1, b):
            if k - a >= 2:
                out.add((a, k))
            if b - k >= 2:
                out.add((k, b))
    return np.array(sorted(out), dtype=np.int64).reshape(-1, 2)


def within_reach(ab: np.ndarray, pairs: PairRotations, max_deg: float, keep: np.ndarray | None = None) -> np.ndarray:
    """The rows ``(a, b)`` of ``ab`` over which the consecutive pairs ``pairs`` (``frame`` k: k to k + 1) turn by
    at most ``max_deg`` in all (the sum of their angles; a missing or invalid pair counts as 0), and every row of
    ``keep``: where the view turns further DIS loses the anchor frame's content."""
    ab = np.asarray(ab, dtype=np.int64).reshape(-1, 2)
    if not ab.size:
        return ab
    n = int(ab.max()) + 1
    ang = np.zeros(n)
    ok = pairs.valid & (pairs.frame < n) & (pairs.frame >= 0)
    ang[pairs.frame[ok]] = np.degrees(np.linalg.norm(pairs.rotvec[ok], axis=1))
    cum = np.r_[0.0, np.cumsum(ang)]
    good = cum[ab[:, 1]] - cum[ab[:, 0]] <= max_deg
    if keep is not None and len(keep):
        kept = {tuple(r) for r in np.asarray(keep).reshape(-1, 2).tolist()}
        good |= np.array([tuple(r) in kept for r in ab.tolist()])
    return ab[good]


def measure_spanning_rotations(
    src: Source,
    ab: np.ndarray,
    progress: Callable[[int], None] | None = None,
    *,
    width: int = 320,
    flow: Any = None,
    step: int = 4,
    texture_min: float = TEXTURE_MIN,
) -> PairRotations:
    """Flow rotations from frame ``a`` to frame ``b`` for each row of ``ab (M, 2)`` (DIS ``medium`` unless
    ``flow`` is given; frames at ``width`` px; samples on texture only), between the read-out times of the rows
    the fit rests on, with :func:`~fwstab.motion.repair.pair_sigma` weights. ``frame``: each pair's ``a``.
    ``progress`` is called with 1 per decoded frame."""
    ab = np.asarray(ab, dtype=np.int64).reshape(-1, 2)
    ab = ab[(ab[:, 0] >= 0) & (ab[:, 1] < src.n_frames) & (ab[:, 1] > ab[:, 0])]
    if not ab.size:
        z = np.zeros(0)
        return PairRotations(np.zeros(0, np.int64), z, z, np.zeros((0, 3)), z)
    if flow is None:
        from fwstab.motion.flow.dis import DISFlow

        flow = DISFlow()
    cam = working_camera(src.camera, width)
    need = set(ab.ravel().tolist())
    kept: dict[int, np.ndarray] = {}
    for i, img in enumerate(src.clip.gray_frames((cam.width, cam.height), int(ab.max()) + 1)):
        if i in need:
            kept[i] = img
        if progress is not None:
            progress(1)
    fits = []
    for a, b in ab.tolist():
        fits.append(
            rotation_from_flow(cam, flow.compute(kept[a], kept[b]), mask=blank_mask(kept[a], texture_min), step=step)
        )
    return fitted_pairs(src, cam, ab[:, 0].copy(), ab[:, 1], fits)


def fitted_pairs(src: Source, cam: Any, a: np.ndarray, b: np.ndarray, fits: list) -> PairRotations:
    """The :class:`~fwstab.motion.repair.PairRotations` of flow fits (:class:`~fwstab.motion.rotation.
    FlowRotation`) from frames ``a`` to frames ``b`` of ``src`` at ``cam``'s size: between the read-out times of
    the rows each fit rests on (video clock), with :func:`~fwstab.motion.repair.pair_sigma` weights."""
    H, ro = cam.height, float(src.readout)
    ts = np.asarray(src.t_start, dtype=np.float64)
    return PairRotations(
        frame=a,
        s_a=ts[a] + np.array([r.row_a for r in fits]).reshape(-1) / H * ro,
        s_b=ts[b] + np.array([r.row_b for r in fits]).reshape(-1) / H * ro,
        rotvec=np.array([r.rotvec for r in fits]).reshape(-1, 3),
        sigma=pair_sigma([r.inliers for r in fits], [r.residual_deg for r in fits], [r.n for r in fits]).reshape(-1),
    )


def stack_pairs(a: PairRotations, b: PairRotations) -> PairRotations:
    """``a``'s rows and then ``b``'s (spanning rows beside the consecutive pairs; frames may repeat)."""
    fields = ("frame", "s_a", "s_b", "rotvec", "sigma")
    return PairRotations(*(np.concatenate([getattr(a, f), getattr(b, f)]) for f in fields))
