"""Geometry: rotations (numpy: :mod:`fwstab.geometry.rotations`; torch: :mod:`fwstab.geometry.quaternion`),
camera models, rolling-shutter row times, homographies.

The names below are loaded on first use, so ``import fwstab.geometry.rotations`` (numpy only) does not import
torch.
"""

from __future__ import annotations

import importlib
from typing import Any

_NAMES = {
    "camera": ["CameraModel", "FisheyeCamera", "PinholeCamera", "camera_from_dict"],
    "homography": ["rotation_homography"],
    "quaternion": [
        "matrix_to_quat",
        "quat_angle",
        "quat_angle_between",
        "quat_canonical",
        "quat_conj",
        "quat_distance",
        "quat_exp",
        "quat_from_axis_angle",
        "quat_from_euler",
        "quat_identity",
        "quat_inv",
        "quat_log",
        "quat_mul",
        "quat_normalize",
        "quat_rotate",
        "quat_slerp",
        "quat_to_euler",
        "quat_to_matrix",
    ],
    "rolling_shutter": ["row_times"],
}
_WHERE = {name: module for module, names in _NAMES.items() for name in names}

__all__ = sorted(_WHERE)


def __getattr__(name: str) -> Any:
    if name in _WHERE:
        return getattr(importlib.import_module(f"fwstab.geometry.{_WHERE[name]}"), name)
    raise AttributeError(f"module 'fwstab.geometry' has no attribute {name!r}")
