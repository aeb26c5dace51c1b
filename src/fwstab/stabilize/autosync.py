"""The IMU time offset a stabilization uses when none is given (``sync=auto``).

A synthetic or freshly imported clip has ``meta.time_offset = 0`` although its IMU is off by up to hundreds of
milliseconds; warping with that path would add shake instead of removing it. So, unless ``time_offset=`` is
given or ``sync=meta``, the offset comes from (in order): with the orientation and the readout known and a
video long enough to split, a sync over the whole flight (:func:`whole_flight`, :mod:`fwstab.motion.clock_sync`,
before any cache: a single cached offset would hide a drifting clock); else the prepare cache's sync result for
this clip (``<root>/cache/prepare-*/<id>/sync.yaml``, the newest; :mod:`fwstab.data.cache`); else a sync run now
(DIS flow at 320 px wide) on the first window, its offset resting on each pair's bands of rows with the gyro's
gain fitted, as the whole-flight sync's final estimate. The whole-flight sync: the frames of ``window_s`` seconds
decoded as windows spread over the video, and the log's clock fitted as a constant, a drift or drift and
steps. A constant sets ``time_offset`` as before; a drifting or stepped clock moves the IMU onto the video clock
(:func:`fwstab.imu.clock.to_video_clock`): the Source then carries that log with ``time_offset`` 0 and the
clip's ``meta.clock`` (so every IMU method, the model's preparation included, reads it through
:meth:`fwstab.data.clip.Clip.imu`), and the coverage check runs on it. A video too short to split (under 3 s),
an unknown orientation (the search over the 24) or an unknown readout (fitted per row band) keeps the single
offset over the first ``window_s`` seconds (:mod:`fwstab.motion.sync`; the flow of a 1080p frame pair costs
about as much as its warp and encode). A result below ``min_confidence`` is reported and not used.
"""

from __future__ import annotations

import logging
import math
import warnings
from dataclasses import replace

import numpy as np

from fwstab.data.cache import dataset_root_of, prepared_files
from fwstab.data.source import Source
from fwstab.errors import InputError
from fwstab.imu.clock import to_video_clock
from fwstab.io.safety import load_yaml
from fwstab.motion.clock_sync import ClockSync, band_samples, clock_sync, plan_windows, search_centre, sync_bands
from fwstab.motion.flow.dis import DISFlow
from fwstab.motion.orientation import choose_orientation
from fwstab.motion.prepare import frame_pair_times, working_camera
from fwstab.motion.readout import clip_band_rotations, estimate_readout, readout_summary
from fwstab.motion.rotation import flow_band_rotations
from fwstab.motion.sync import MIN_SYNC_CONFIDENCE, estimate_offset
from fwstab.stabilize.options import check_sync_pairs
from fwstab.stabilize.sync_checks import declared_orientation, eis_check, units_problem

log = logging.getLogger(__name__)


def cached_offset(src: Source) -> tuple[float, float] | None:
    d = src.clip.dir
    if dataset_root_of(d) is None:
        return None
    found = sorted(prepared_files(d, "sync.yaml"), key=lambda p: p.stat().st_mtime)
    for p in reversed(found):
        s = load_yaml(p) or {}
        if "offset" in s and s.get("orientation", src.clip.meta.imu_orientation) == src.clip.meta.imu_orientation:
            return float(s["offset"]), float(s.get("confidence", 0.0))
    return None


def sync_frames(src: Source, window_s: float | None) -> int:
    """How many frames from the start :func:`auto_sync` reads (``window_s`` None: all)."""
    if window_s is None:
        return src.n_frames
    if not float(window_s) > 0:
        raise InputError(None, f"sync_window_s must be positive or null, got {window_s}")
    return min(src.n_frames, int(math.ceil(float(window_s) * float(src.fps))) + 1)


def pair_stride(frames: int, max_pairs: int | None) -> int:
    """Every how many frame pairs the sync measures so that ``frames - 1`` pairs give at most ~``max_pairs``
    (1 when they already do, or ``max_pairs`` is None)."""
    check_sync_pairs(max_pairs)
    return 1 if max_pairs is None else max(1, math.ceil((frames - 1) / max_pairs))


def _tell(notes: list[str], msg: str, level: int = logging.INFO) -> None:
    """A line of the run's notes, logged as it is added."""
    notes.append(msg)
    log.log(level, msg)


def _warn(notes: list[str], msg: str) -> None:
    _tell(notes, msg, logging.WARNING)


def _checked(src: Source, s_a, s_b, rv, offset: float, notes: list[str], declared: bool) -> Source:
    """The sync's pairs checked against the time and axis model (:mod:`fwstab.stabilize.sync_checks`): the gyro's
    units / scale (an error naming the log), a ``declared`` orientation against the 24 when the log's raw axes
    are known (a warning naming a far better one, an error when the declared one cannot be right); ``src`` with
    the measured pairs kept for the output's shake check."""
    problem = units_problem(src.imu, s_a, s_b, rv, offset)
    if problem is not None:
        raise InputError(src.imu_path, problem)
    if declared and src.imu_raw is not None:
        said, _ = declared_orientation(src.imu_raw, src.clip.meta.imu_orientation, s_a, s_b, rv, src.imu_path)
        if said is not None:
            _warn(notes, said)
    ok = np.isfinite(rv).all(axis=1)
    first = np.searchsorted(src.t_start, np.asarray(s_a)[ok], side="right") - 1
    return replace(src, flow_pairs=(first.astype(np.int64), np.asarray(rv)[ok]))


def _orientation(src: Source, s_a, s_b, rv, notes: list[str]) -> tuple[Source, object]:
    """Choose the IMU orientation by the sync search over the 24 proper orientations
    (:func:`fwstab.motion.orientation.choose_orientation`: refused when none is clearly best)."""
    raw = src.imu_raw
    if raw is None:
        raise InputError(src.imu_path, "the IMU orientation is unknown: pass orientation=<string> (e.g. YxZ)")
    best, note = choose_orientation(raw, s_a, s_b, rv, src.imu_path)
    _tell(notes, note)
    clip = src.clip.with_meta(imu_orientation=best.orientation)
    return replace(src, clip=clip, imu=raw.oriented(best.orientation), orientation_known=True), best


#: a fitted readout is used as it is when its band (the readouts within 5 % of the best cost) is at most this
#: fraction of the frame period either side; a wider band's best value is used with a warning when plausible
READOUT_BAND_OF_FRAME = 0.1


def _fit_readout(src: Source, bands, offset: float, offset_known: bool, notes: list[str]) -> tuple[Source, float]:
    """The readout fitted with the offset (:mod:`fwstab.motion.readout`) when neither the log, the lens nor
    the user gave one; used when clear enough, else 0 (global shutter) is kept, with a note either way."""
    try:
        res = estimate_readout(src.imu, src.t_start, bands[0], bands[1], offset)
    except InputError as err:
        _warn(notes, f"readout unknown and not estimable ({err.problem}): 0 assumed (global shutter)")
        return src, offset
    period = float(np.median(np.diff(src.t_start))) if src.n_frames > 1 else 1.0 / 30.0
    if res.uncertainty > READOUT_BAND_OF_FRAME * period:
        if not 0.0 < res.readout <= period:
            _warn(
                notes,
                f"readout unknown; the fit is unclear ({readout_summary(res)}): 0 assumed (global shutter); give "
                "readout=<s> (a lens profile with frame_readout_time also has it)",
            )
            return src, offset
        _warn(
            notes,
            f"readout unknown; the fit is broad ({readout_summary(res)}): its best value used; give readout=<s> "
            "when known (a lens profile with frame_readout_time also has it)",
        )
    else:
        _tell(notes, f"readout unknown: fitted from the flow and the gyro, {readout_summary(res)}")
    clip = src.clip.with_meta(readout=float(res.readout))
    new = replace(src, clip=clip, readout=float(res.readout), readout_known=True)
    return new, (offset if offset_known else res.offset)


def auto_sync(
    src: Source,
    notes: list[str],
    min_confidence: float = MIN_SYNC_CONFIDENCE,
    progress=None,
    window_s: float | None = None,
    allow_eis: bool = False,
    offset_known: bool = False,
    max_pairs: int | None = None,
    prepared=None,
    measured=None,
) -> Source:
    """``src`` with the estimated offset (or unchanged, with a note, when it cannot be trusted); ``window_s``:
    estimate from the first this many seconds (None: the whole video). An unknown IMU orientation
    (``src.orientation_known`` False) is chosen by the same search over the 24 orientations; an in-camera
    stabilized video is refused (:func:`fwstab.stabilize.sync_checks.eis_check`) unless ``allow_eis``.
    ``offset_known``: the offset is given (only the orientation search and the EIS check run). ``max_pairs``:
    at most about this many frame pairs measured, spread evenly over the window (every ``s``-th pair,
    :func:`fwstab.motion.prepare.flow_rotations`); None: every pair. The per-band path of a readout fit measures
    every pair.
    ``prepared``: a callable giving the method's own sync (:meth:`fwstab.methods.contract.Method.
    prepared_sync`, e.g. the model's preparation), used like the prepare cache (no EIS check then) when the
    orientation and the readout are known. ``measured``: the whole-flight sync's pair rotations from the method's
    preparation (:meth:`fwstab.methods.contract.Method.prepared_pairs`), or None."""
    declared = src.orientation_known  # an orientation the log, the camera or the user gave: verified below
    if not offset_known and src.orientation_known and src.readout_known:
        # first: a video long enough to split gets its clock (drift, steps) over the whole flight, which the
        # prepare cache's single offset would hide
        clock = whole_flight(src, window_s, max_pairs, progress, measured)
        if clock is not None:
            return _clocked(src, clock, notes, min_confidence, allow_eis)
    got = None if (offset_known or not src.orientation_known) else cached_offset(src)
    how = "from the prepare cache"
    if got is None and prepared is not None and not offset_known and src.orientation_known and src.readout_known:
        got, how = prepared(), "from the method's preparation"
    if got is None:
        cam = working_camera(src.camera, 320)
        stop = sync_frames(src, window_s)
        bands, bands_rv = None, []
        stride = pair_stride(stop, max_pairs)
        if src.readout_known:  # each pair's bands too: the offset rests on them (as the whole-flight sync's)
            frames = src.clip.gray_frames((cam.width, cam.height), stop)
            rv, rows, *bands_rv = flow_band_rotations(
                frames, DISFlow(), cam, sync_bands(src.readout), progress=progress, pair_stride=stride
            )
        else:  # per-band rotations, to fit the readout too; the frame's rotation is their mean
            bands = clip_band_rotations(
                src.clip.gray_frames((cam.width, cam.height), stop), DISFlow(), cam, progress=progress
            )
            with np.errstate(invalid="ignore"), warnings.catch_warnings():
                warnings.simplefilter("ignore", RuntimeWarning)  # a pair with no rotation in any band stays NaN
                rv, rows = np.nanmean(bands[0], axis=1), np.nanmean(bands[1], axis=1)
        s_a, s_b = frame_pair_times(src.clip, rows)
        try:
            if not src.orientation_known:
                src, r = _orientation(src, s_a, s_b, rv, notes)
            else:
                c = search_centre(src.imu, src.t_start)
                b_a, b_b, b_rv = _samples(src, s_a, s_b, rv, bands_rv)
                r = estimate_offset(src.imu, b_a, b_b, b_rv, search=(c - 0.5, c + 0.5), gain=bool(bands_rv))
        except InputError as err:  # e.g. an IMU log too short to sync: the coverage check reports it next
            if not src.orientation_known or "orientation" in err.problem:
                raise
            _warn(notes, f"sync skipped ({err.problem}); kept time_offset {src.time_offset} s")
            return src
        offset = src.time_offset if offset_known else r.offset
        if bands is not None:
            src, offset = _fit_readout(src, bands, offset, offset_known, notes)
            r = replace(r, offset=offset)
        src = _checked(src, s_a, s_b, rv, offset, notes, declared)
        ratio = eis_check(src.imu, s_a, s_b, rv, offset, src.video, allow_eis, notes)
        turn = "" if ratio is None else f"; the video turns {ratio:.2f}x the gyro's rotation"
        if offset_known:
            _tell(notes, f"sync: time_offset {src.time_offset:g} s given{turn}")
            return src
        span = "" if stop >= src.n_frames else f", first {stop} of {src.n_frames} frames"
        span += "" if stride == 1 or not src.readout_known else f", 1 frame pair in {stride}"
        got, how = (r.offset, r.confidence), f"estimated from optical flow{span}{turn}"
    offset, conf = got
    if conf < min_confidence:
        _warn(
            notes,
            f"sync: offset {offset * 1e3:+.1f} ms {how} has low confidence {conf:.2f}; kept {src.time_offset} s"
            + ("" if "first" not in how else " (sync_window_s=null syncs on the whole video)"),
        )
        return replace(src, sync_confidence=float(conf))
    _tell(notes, f"sync: IMU offset {offset * 1e3:+.2f} ms {how} (confidence {conf:.2f})")
    return replace(src, time_offset=float(offset), sync_confidence=float(conf))


def _samples(src: Source, s_a, s_b, rv, bands_rv: list[np.ndarray]):
    """The single-window sync's samples: the pairs' band rotations (``bands_rv``: ``[band_rv, band_rows]``,
    :func:`fwstab.motion.clock_sync.band_samples`), else the pairs themselves (``(s_a, s_b, rv)``)."""
    if not bands_rv:
        return s_a, s_b, rv
    pair = np.arange(len(rv), dtype=np.int64)
    return band_samples(np.asarray(src.t_start, dtype=np.float64), float(src.readout), pair, *bands_rv)


def _fps(src: Source) -> float:
    return float(src.fps) if src.fps else float(1.0 / np.median(np.diff(src.t_start)))


def splits(src: Source, window_s: float | None, max_pairs: int | None) -> bool:
    """Whether ``sync=auto`` estimates the clock over the whole video (:func:`whole_flight`): the video is long
    enough to split into windows (:func:`fwstab.motion.clock_sync.plan_windows`)."""
    check_sync_pairs(max_pairs)
    return plan_windows(src.n_frames, _fps(src), sync_frames(src, window_s), max_pairs) is not None


def whole_flight(
    src: Source, window_s: float | None, max_pairs: int | None, progress=None, measured=None
) -> ClockSync | None:
    """The IMU clock over the whole video (:mod:`fwstab.motion.clock_sync`) within the budget of one sync window
    (:func:`sync_frames` frames decoded, ``max_pairs`` measured); None when the video is too short to split.
    ``measured``: the windows' pair rotations from a pass decoding the video anyway (``clock_sync``'s, the
    model's preparation: its gray frames are not deblocked); a clock they find drifting or stepped is fitted
    again on the windows decoded here, so that every clock but a constant one is the fit of the sync's own
    frames (the drift and step decisions are sensitive to the gray frames). ``measured`` may also decline (None:
    the model declines where its frames are not the sync's: undeblocked ones that differ from the sync's own
    decode, or a noisy video's, which the sync smooths), and then the windows are decoded here."""
    if not splits(src, window_s, max_pairs):
        return None
    used: list[bool] = []

    def from_pass(pairs, step, cam, bands):
        got = measured(pairs, step, cam, bands)
        used.append(got is not None)
        return got

    res = _whole_flight(src, window_s, max_pairs, progress, from_pass if measured is not None else None)
    if any(used) and (res is None or not res.model.is_constant):  # a failed fit also: on its own frames
        res = _whole_flight(src, window_s, max_pairs, None, None)
    return res


def _whole_flight(src: Source, window_s, max_pairs, progress, measured) -> ClockSync | None:
    cam = working_camera(src.camera, 320)
    budget = sync_frames(src, window_s)
    try:
        return clock_sync(
            src.video,
            src.t_start,
            src.readout,
            src.imu,
            cam,
            DISFlow(),
            budget,
            max_pairs,
            _fps(src),
            progress,
            measured=measured,
        )
    except InputError as err:
        log.warning(f"whole-flight sync skipped ({err.problem}); syncing on the first window")
        return None


def clock_note(res: ClockSync, t_video0: float) -> str:
    """``IMU offset +21.20 ms (drift +520 ppm, 2 steps: +120.3 ms at 14.02 s, -41.0 ms at 33.50 s; 8 windows,
    confidence 0.93)``: the offset where the video starts, the steps' sizes and video times."""
    off, parts = res.model.describe(t_video0)
    used = int(sum(w.weight > 0 for w in res.windows))
    n = f"{len(res.windows)} windows" + (
        "" if used == len(res.windows) else f", {len(res.windows) - used} outlier" + "s" * (len(res.windows) - used > 1)
    )
    said = "; ".join(p for p in (", ".join(parts), n) if p)
    return f"IMU offset {off * 1e3:+.2f} ms ({said}, confidence {res.confidence:.2f})"


def _clocked(src: Source, res: ClockSync, notes: list[str], min_confidence: float, allow_eis: bool) -> Source:
    """``src`` synced by a whole-flight result: a constant one sets ``time_offset`` (as a single-window sync);
    a drifting or stepped one maps the IMU to the video clock (``time_offset`` 0, the clip's ``meta.clock``)."""
    model = res.model
    s_a, s_b, rv = res.pairs
    imu = src.imu if model.is_constant else to_video_clock(src.imu, model)
    offset = model.offsets[0] if model.is_constant else 0.0
    checked = _checked(replace(src, imu=imu), s_a, s_b, rv, offset, notes, True)
    src = replace(src, flow_pairs=checked.flow_pairs)
    ratio = eis_check(imu, s_a, s_b, rv, offset, src.video, allow_eis, notes)
    turn = "" if ratio is None else f"; the video turns {ratio:.2f}x the gyro's rotation"
    t0 = float(src.t_start[0])
    if res.confidence < min_confidence:
        _warn(notes, f"sync: {clock_note(res, t0)} has low confidence; kept {src.time_offset} s")
        return replace(src, sync_confidence=float(res.confidence))
    if model.is_constant:
        L = res.windows[0].stop - res.windows[0].start
        how = f"estimated from optical flow, {len(res.windows)} windows of {L} frames over the video"
        how += "" if res.stride == 1 else f", 1 frame pair in {res.stride}"
        _tell(notes, f"sync: IMU offset {model.offsets[0] * 1e3:+.2f} ms {how}{turn} (confidence {res.confidence:.2f})")
        return replace(src, time_offset=float(model.offsets[0]), sync_confidence=float(res.confidence))
    _tell(notes, f"sync: {clock_note(res, t0)}{turn}")
    meta = replace(src.clip.meta, time_offset=0.0, clock=model)
    clip = src.clip.with_imu(imu, meta)
    return replace(src, clip=clip, imu=imu, time_offset=0.0, sync_confidence=float(res.confidence))
