"""The dataset layout (SPEC 3): clips and datasets; where everything lives is :mod:`fwstab.data.cache`, the
importers are :mod:`fwstab.data.importers` (command line: :mod:`fwstab.apps.import_recording`)."""

from fwstab.data.clip import (
    Clip,
    ClipMeta,
    GroundTruth,
    read_frames_csv,
    read_imu_csv,
    read_meta,
    write_clip,
    write_frames_csv,
    write_imu_csv,
    write_meta,
)
from fwstab.data.dataset import ClipEntry, Dataset, write_dataset_yaml

__all__ = [
    "Clip",
    "ClipEntry",
    "ClipMeta",
    "Dataset",
    "GroundTruth",
    "read_frames_csv",
    "read_imu_csv",
    "read_meta",
    "write_clip",
    "write_dataset_yaml",
    "write_frames_csv",
    "write_imu_csv",
    "write_meta",
]
