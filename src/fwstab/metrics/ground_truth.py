"""Ground-truth metrics on synthetic data (SPEC 7), as pure torch functions over ``(..., T, 4)`` paths.

- residual jitter: the deviation of a path from the intended one, ``e_t = log(q_int_t^-1 ⊗ q_t)`` (rad,
  body frame), differentiated in time (a high-pass: what is left is the shake the viewer sees), RMS over
  steps and axes, in deg/s;
- attenuation: ``20 log10(jitter(input) / jitter(output))`` dB (input = the real camera);
- deviation: RMS angle between a path and the intended path (deg).
- effective virtual camera: what a warp really shows, in the ground-truth world (see
  :func:`effective_virtual`);
- rolling-shutter wobble: per frame, the largest rotation of any row's effective camera relative to the
  centre row's (deg; :func:`rs_wobble_deg`).
"""

from __future__ import annotations

import torch

from fwstab.geometry.quaternion import quat_angle_between, quat_conj, quat_log, quat_mul


def jitter_deg_s(q: torch.Tensor, q_intended: torch.Tensor, fps: float | torch.Tensor) -> torch.Tensor:
    """RMS of the time derivative of the deviation from the intended path (deg/s), per leading index."""
    e = quat_log(quat_mul(quat_conj(q_intended), q))
    rate = (e[..., 1:, :] - e[..., :-1, :]) * torch.as_tensor(fps, dtype=e.dtype).reshape(*e.shape[:-2], 1, 1)
    return torch.rad2deg(rate.pow(2).sum(-1).mean(-1).sqrt())


def deviation_deg(q: torch.Tensor, q_intended: torch.Tensor) -> torch.Tensor:
    """RMS angle (deg) between ``q`` and the intended path, per leading index."""
    return torch.rad2deg(quat_angle_between(q, q_intended).pow(2).mean(-1).sqrt())


def attenuation_db(jitter_in: torch.Tensor, jitter_out: torch.Tensor) -> torch.Tensor:
    return 20.0 * torch.log10(jitter_in.clamp_min(1e-9) / jitter_out.clamp_min(1e-9))


def effective_virtual(q_true: torch.Tensor, q_real: torch.Tensor, q_virtual: torch.Tensor) -> torch.Tensor:
    """The virtual camera a warp really shows, in the ground-truth world: ``q_true ⊗ q_real^-1 ⊗ q_virtual``.

    A warp that believes the real camera is ``q_real`` (its own world frame, e.g. integrated gyro) and
    renders the virtual camera ``q_virtual`` (same frame) maps an output ray ``r`` to the source pixel whose
    true world direction is ``R(q_true) R(q_real)^T R(q_virtual) r``. So world-frame offsets, gyro bias
    drift and sync errors of the method are all accounted for, and no alignment is needed. Broadcasts.
    """
    return quat_mul(quat_mul(q_true, quat_conj(q_real)), q_virtual)


def rs_wobble_deg(q_true_rows: torch.Tensor, q_used_rows: torch.Tensor, center: int | None = None) -> torch.Tensor:
    """Residual rolling-shutter wobble per frame (deg): ``max_y angle(E_y, E_c)`` with
    ``E_y = q_true_y ⊗ q_used_y^-1`` over the rows ``y`` of a frame (``(..., R, 4)`` -> ``(...)``).

    ``q_used_rows`` are the real-camera row orientations the warp assumed (its world frame): row ``y``'s
    effective virtual camera is ``E_y ⊗ q_virtual`` (:func:`effective_virtual`), so the spread of ``E_y`` is
    the spread of what the rows of one output frame show relative to each other; 0 when the rows are
    corrected exactly. ``center``: the reference row (default the middle one). For an uncorrected frame
    pass the true centre row for every row (``q_used_rows = q_true_rows[..., c:c+1, :]``): the input's wobble.
    """
    c = q_true_rows.shape[-2] // 2 if center is None else int(center)
    E = quat_mul(q_true_rows, quat_conj(q_used_rows.expand_as(q_true_rows)))
    return torch.rad2deg(quat_angle_between(E, E[..., c : c + 1, :]).amax(-1))


__all__ = ["attenuation_db", "deviation_deg", "effective_virtual", "jitter_deg_s", "rs_wobble_deg"]


def horizon_roll_deg(q: torch.Tensor, down_world: tuple[float, float, float] = (0.0, 1.0, 0.0)) -> torch.Tensor:
    """Roll (deg) of cameras ``q (..., 4)`` about their optical axis relative to a level horizon: gravity
    ``down_world`` (the synthetic world's +y, SPEC 4) seen in the camera, ``atan2(g_x, g_y)``."""
    from fwstab.geometry.quaternion import quat_to_matrix

    g = torch.as_tensor(down_world, dtype=q.dtype)
    gc = (quat_to_matrix(q).transpose(-1, -2) @ g.unsqueeze(-1)).squeeze(-1)
    return torch.rad2deg(torch.atan2(gc[..., 0], gc[..., 1]))
