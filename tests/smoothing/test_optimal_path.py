"""fwstab.smoothing.optimal_path: the constrained smoothest path on constructed cases (no video)."""

from __future__ import annotations

import numpy as np
import pytest

from fwstab.geometry.rotations import qconj, qexp, qlog, qmul
from fwstab.smoothing.optimal_path import OptimalPathOptions, optimal_path, velocity_operator


def _free(a: int, b: int, q: np.ndarray):
    n = b - a
    return np.ones((n, 1)), np.zeros((n, 1, 3))


def _box(q_real: np.ndarray, bound: float):
    """Constraints |log(real^-1 v)|_k <= bound per component, Jacobian by forward differences."""

    def fn(a: int, b: int, q: np.ndarray):
        def vals(qq):
            e = qlog(qmul(qconj(q_real[a:b]), qq))
            return np.concatenate([bound - e, bound + e], axis=1)

        v0 = vals(q)
        J = np.stack([(vals(qmul(q, qexp(np.eye(3)[k] * 1e-7))) - v0) / 1e-7 for k in range(3)], -1)
        return v0, J

    return fn


def _rates(q: np.ndarray) -> np.ndarray:
    return qlog(qmul(qconj(q[:-1]), q[1:]))


def _jitter_path(n: int, amp_deg: float = 3.0) -> np.ndarray:
    i = np.arange(n)
    r = np.stack(
        [np.deg2rad(amp_deg) * np.sin(2 * np.pi * 9 * i / 60), 0.004 * i, np.deg2rad(1.0) * np.sin(0.3 * i)], 1
    )
    return qexp(r)


def test_the_velocity_operator_is_first_order_exact():
    q = _jitter_path(20)
    A, r = velocity_operator(q)
    x = np.random.default_rng(0).normal(scale=1e-4, size=(20, 3))
    w = _rates(qmul(q, qexp(x))).reshape(-1)
    assert np.abs((r + A @ x.reshape(-1)) - w).max() < 1e-7  # second order: |x|^2 = 1e-8


def test_a_constant_velocity_path_inside_a_wide_budget_keeps_zero_acceleration():
    n = 120
    q = qexp(np.outer(np.arange(n), [0.0, 0.01, 0.002]))  # constant body rate
    res = optimal_path(q, _free, OptimalPathOptions(velocity=0.0, acceleration=10.0, jerk=100.0))
    w = _rates(res.q_virtual)
    assert np.abs(np.diff(w, axis=0)).max() < 1e-8
    assert np.abs(res.violation).max() == 0.0


def test_a_jitter_path_at_a_tight_budget_stays_inside_and_is_smoother():
    q = _jitter_path(180)
    bound = np.deg2rad(2.0)
    res = optimal_path(q, _box(q, bound), OptimalPathOptions(velocity=0.0))
    e = qlog(qmul(qconj(q), res.q_virtual))
    assert np.abs(e).max() <= bound + 1e-6
    assert res.violation.max() < 1e-6
    acc_real, acc_v = np.diff(_rates(q), axis=0), np.diff(_rates(res.q_virtual), axis=0)
    assert np.sqrt((acc_v**2).mean()) < 0.5 * np.sqrt((acc_real**2).mean())


def test_windows_match_one_window_and_keep_the_seams_smooth():
    q = _jitter_path(400)
    fn = _box(q, np.deg2rad(4.0))
    one = optimal_path(q, fn, OptimalPathOptions(velocity=0.0, window=400, overlap=0))
    win = optimal_path(q, fn, OptimalPathOptions(velocity=0.0, window=120, overlap=40))
    assert win.windows == 5 and one.windows == 1
    ang = np.degrees(2 * np.arccos(np.clip(np.abs(np.sum(one.q_virtual * win.q_virtual, 1)), 0, 1)))
    assert ang.max() < 0.1
    acc = np.linalg.norm(np.diff(_rates(win.q_virtual), axis=0), axis=1)
    acc1 = np.linalg.norm(np.diff(_rates(one.q_virtual), axis=0), axis=1)
    assert acc.max() < 1.5 * acc1.max() + 1e-6


def test_frames_the_budget_cannot_hold_are_reported_and_followed_closer():
    q = _jitter_path(90)
    box = _box(q, np.deg2rad(1.0))

    def fn(a, b, qq):
        c0, J = box(a, b, qq)
        idx = np.arange(a, b)
        bad = (idx >= 10) & (idx < 15)
        c0 = c0.copy()
        c0[bad, 0] = -1.0  # an impossible row: no x changes it
        J = J.copy()
        J[bad, 0] = 0.0
        return c0, J

    res = optimal_path(q, fn, OptimalPathOptions(velocity=0.0))
    assert np.flatnonzero(res.violation > 0.5).tolist() == [10, 11, 12, 13, 14]
    e = qlog(qmul(qconj(q), res.q_virtual))
    ok = np.ones(e.shape, bool)
    ok[10:15, 0] = False  # the upper bound of x was the impossible row there
    assert np.abs(e[ok]).max() <= np.deg2rad(1.0) + 1e-6  # every other row still holds (one slack per row)
    assert e[10:15, 0].min() >= -np.deg2rad(1.0) - 1e-6


@pytest.mark.parametrize("kw", [{"norm": "l3"}, {"jerk": -1.0}, {"window": 10, "overlap": 9}])
def test_bad_options_are_refused(kw):
    with pytest.raises(ValueError):
        OptimalPathOptions(**kw)


def test_l1_also_holds_the_budget():
    q = _jitter_path(120)
    res = optimal_path(q, _box(q, np.deg2rad(1.0)), OptimalPathOptions(velocity=0.0, norm="l1"))
    assert np.abs(qlog(qmul(qconj(q), res.q_virtual))).max() <= np.deg2rad(1.0) + 1e-6


def test_relative_mode_returns_a_feasible_follow_path():
    """relative=true smooths the deviation from the follow path: where that path is inside the budget it is
    the answer (zero deviation, zero cost)."""
    q = _jitter_path(120)
    i = np.arange(120)
    f = qexp(np.stack([0 * i, 0.004 * i, np.deg2rad(1.0) * np.sin(0.3 * i)], 1))  # the trend, no wing-beat
    o = OptimalPathOptions(velocity=1.0, acceleration=10.0, jerk=100.0, follow=0.001, relative=True)
    res = optimal_path(q, _box(q, np.deg2rad(4.0)), o, q_follow=f)
    assert np.abs(qlog(qmul(qconj(f), res.q_virtual))).max() < 1e-5
