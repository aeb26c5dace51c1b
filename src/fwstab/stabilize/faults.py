"""The stabilize run's gyro repair step (after the sync, before the coverage check): the log's faults found and
repaired from the video (:mod:`fwstab.motion.repair_source`), the run's notes told."""

from __future__ import annotations

from dataclasses import replace

from fwstab.data.source import Source
from fwstab.errors import InputError
from fwstab.utils.progress import progress_bar


def repaired(src: Source, notes: list[str]) -> Source:
    """``src`` with its gyro's faults (saturation, dropouts, vibration bursts) repaired from the video's frame
    rotations (:func:`fwstab.motion.repair_source.repair_source`; the same object when the log has none inside
    the video), the repaired spans kept for the path plot (and the unrepaired ones, for the model's input), the
    report's lines in ``notes`` (already logged)."""
    from fwstab.motion.repair_source import repair_source

    try:
        with progress_bar("gyro repair", None) as adv:
            fixed, report = repair_source(src, progress=adv)
    except InputError as err:
        if err.path is not None or src.imu_path is None:
            raise
        raise InputError(src.imu_path, err.problem) from None
    if fixed is src:
        return src
    if report.changed:
        notes.append(report.summary())
    warning = report.warning(str(src.imu_path))
    if warning:
        notes.append(warning)
    notes.extend(report.skipped)
    spans = tuple((float(s.t0), float(s.t1)) for s in report.spans if s.repaired)
    bad = tuple((float(s.t0), float(s.t1)) for s in report.spans if not s.repaired)
    return replace(fixed, repaired_spans=spans, unrepaired_spans=bad)
