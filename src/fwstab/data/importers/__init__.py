"""Importers: recordings in other formats -> a clip folder in the SPEC 3 layout.

One core and one loader per format:

- ``load_<fmt>(imu, **format options) -> FormatLog`` parses the file (IMU in SI units and raw IMU axes, the
  format's orientation, camera, readout, frame times) and writes nothing;
- the user's common options are one :class:`RecordingOptions` (``video, lens, orientation, readout,
  time_offset``); :func:`load_recording` ``(load, imu, options, **format options) -> Recording`` runs a
  loader and resolves them, :func:`import_recording` ``(load, out, options, *, imu, overwrite, category,
  licence, coverage_tolerance, **format options)`` also writes the clip (:func:`write_recording`).

Formats (:data:`LOADERS`; ``conf/import_format/<fmt>.yaml`` names the loader and binds its options):
``gcsv`` (Gyroflow), ``telemetry`` (anything telemetry-parser reads, e.g. GoPro GPMF in the MP4),
``deepfvs`` (the DeepFVS dataset layout), ``fwstab_log`` (the paper's raw counts log), ``csv`` (a plain table
``t,gx,gy,gz[,ax,ay,az]`` with configurable units).

Modules: :mod:`~fwstab.data.importers.core` (the types, the resolution rules, writing),
:mod:`~fwstab.data.importers.loaders` (the formats with a known layout),
:mod:`~fwstab.data.importers.plain_csv` (the ``csv`` format). The command line is
:mod:`fwstab.apps.import_recording`.
"""

from fwstab.data.importers.core import (
    FormatLog,
    Loader,
    Recording,
    RecordingOptions,
    check_coverage,
    import_recording,
    load_recording,
    resolve_recording,
    video_frame_span,
    write_recording,
)
from fwstab.data.importers.lens import CameraHint, LensSpec, resolve_lens
from fwstab.data.importers.loaders import load_deepfvs, load_fwstab_log, load_gcsv, load_telemetry
from fwstab.data.importers.plain_csv import load_csv, read_frame_times_csv, read_plain_csv

#: format name (``import_format=<name>``) -> its loader
LOADERS: dict[str, Loader] = {
    "gcsv": load_gcsv,
    "telemetry": load_telemetry,
    "deepfvs": load_deepfvs,
    "fwstab_log": load_fwstab_log,
    "csv": load_csv,
}

__all__ = [
    "LOADERS",
    "CameraHint",
    "FormatLog",
    "LensSpec",
    "Loader",
    "Recording",
    "RecordingOptions",
    "check_coverage",
    "import_recording",
    "load_csv",
    "load_deepfvs",
    "load_fwstab_log",
    "load_gcsv",
    "load_recording",
    "load_telemetry",
    "read_frame_times_csv",
    "read_plain_csv",
    "resolve_lens",
    "resolve_recording",
    "video_frame_span",
    "write_recording",
]
