"""The optical flow a pure camera rotation produces, rolling shutter included.

For pixel ``p`` of frame ``a`` (read out with orientation ``q_a[row(p)]``) the scene point seen there is the
world direction ``d = R(q_a[y_p]) unproject(p)``. In frame ``b`` it appears at the pixel ``p'`` satisfying
``p' = project(R(q_b[y_p'])^T d)``; because the orientation depends on the row where ``p'`` lands, ``p'`` is
found by fixed-point iteration starting from the mid-frame orientation (3 iterations reach ~1e-4 px for
rolling-shutter skews of a few pixels). Orientations of fractional rows are interpolated linearly between
neighbouring rows and renormalised (rows are ~0.03 ms apart; the error is far below 1e-6 rad).

Flow is ``(2, H, W)`` float32 ``(u, v)`` in pixels from frame ``a`` to frame ``b`` (SPEC 2), at the camera's
resolution; ``step > 1`` evaluates every ``step``-th pixel (a coarse grid, ``(2, Hs, Ws)``).
"""

from __future__ import annotations

import functools

import numpy as np

from fwstab.geometry.camera import CameraModel
from fwstab.geometry.quaternion import quat_normalize, quat_to_matrix


def _row_matrices(q_rows: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Rotation matrices at fractional rows ``y`` ``(B, ...)`` from per-row quaternions ``(B, R, 4)``."""
    B, n = q_rows.shape[:2]
    y = np.clip(y, 0, n - 1)
    if n == 1:
        q = np.broadcast_to(q_rows[:, 0].reshape(B, *([1] * (y.ndim - 1)), 4), (*y.shape, 4))
    else:
        i0 = np.minimum(np.floor(y).astype(np.int64), n - 2)
        a = (y - i0)[..., None]
        b = np.arange(B).reshape(B, *([1] * (y.ndim - 1)))
        q0, q1 = q_rows[b, i0], q_rows[b, i0 + 1]
        q1 = np.where(np.sum(q0 * q1, axis=-1, keepdims=True) < 0, -q1, q1)
        q = quat_normalize(q0 * (1 - a) + q1 * a)
    return quat_to_matrix(q)


def _apply(R: np.ndarray, v: np.ndarray, transpose: bool = False) -> np.ndarray:
    """``R v`` (or ``R^T v``) of matrices ``(..., 3, 3)`` and vectors ``(..., 3)``, element by element (the sum
    of each row's three products in order, as a 3x3 matrix product)."""
    M = np.swapaxes(R, -1, -2) if transpose else R
    return np.stack(
        [M[..., i, 0] * v[..., 0] + M[..., i, 1] * v[..., 1] + M[..., i, 2] * v[..., 2] for i in range(3)], -1
    )


@functools.lru_cache(maxsize=8)
def _grid_rays(camera: CameraModel, step: int) -> tuple[np.ndarray, np.ndarray]:
    """The pixel grid ``(Hs, Ws, 2)`` and its unprojected rays (float64), once per (camera, step): the
    fisheye unprojection is iterative and was most of a call's cost. Read-only."""
    grid = camera.pixel_grid(step, np.float64)
    rays = camera.unproject(grid)
    grid.flags.writeable = rays.flags.writeable = False
    return grid, rays


def rotational_flow(
    camera: CameraModel,
    q_rows_a: np.ndarray,
    q_rows_b: np.ndarray,
    step: int = 1,
    iterations: int = 3,
) -> np.ndarray:
    """Flow ``(..., 2, Hs, Ws)`` from frame ``a`` to frame ``b`` for per-row orientations ``(..., R, 4)`` of
    each (a single row ``(..., 1, 4)`` means a global shutter); leading dims (one per frame pair, the same for
    ``a`` and ``b``) are computed in one batch, each pair exactly as alone. numpy (float64, the flow float32)."""
    qa = np.asarray(q_rows_a, dtype=np.float64)
    qb = np.asarray(q_rows_b, dtype=np.float64)
    lead = qa.shape[:-2]
    if qb.shape[:-2] != lead:
        raise ValueError(
            f"rotational_flow: leading dims of q_rows_a {tuple(qa.shape)} and q_rows_b {tuple(qb.shape)} differ"
        )
    qa, qb = qa.reshape(-1, *qa.shape[-2:]), qb.reshape(-1, *qb.shape[-2:])
    B, H = qa.shape[0], camera.height
    scale_a = (qa.shape[1] - 1) / max(H - 1, 1)
    scale_b = (qb.shape[1] - 1) / max(H - 1, 1)
    grid, rays = _grid_rays(camera, int(step))  # (Hs, Ws, 2), (Hs, Ws, 3)
    # a grid row shares one orientation in frame a, and the first guess in frame b is the middle row: those
    # matrices are made once per row / once and broadcast (the same values as per point)
    gy = np.broadcast_to(grid[None, :, :1, 1], (B, grid.shape[0], 1))  # (B, Hs, 1)
    Ra = _row_matrices(qa, gy * scale_a)  # (B, Hs, 1, 3, 3)
    d = _apply(Ra, rays)  # (B, Hs, Ws, 3)
    y = np.full((B, 1, 1), (H - 1) / 2.0)
    for _ in range(iterations):
        Rb = _row_matrices(qb, y * scale_b)
        p = camera.project(_apply(Rb, d, transpose=True))
        y = p[..., 1]
    flow = np.moveaxis(p - grid, -1, 1)
    return flow.astype(np.float32).reshape(*lead, *flow.shape[1:])
