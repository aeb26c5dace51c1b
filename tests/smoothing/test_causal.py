"""The online classical baseline: the fixed-lag slerp low-pass (``method=causal``)."""

from __future__ import annotations

import numpy as np
import pytest

from fwstab.geometry.rotations import qangle_between, qexp
from fwstab.smoothing.causal import Causal, peek_many, push_many
from fwstab.smoothing.plain3d import Plain3D


def _path(n=240, seed=0):
    rng = np.random.default_rng(seed)
    t = np.arange(n) / 60.0
    slow = np.stack([0.3 * np.sin(2 * np.pi * 0.3 * t), 0.2 * t, 0 * t], axis=1)
    shake = np.deg2rad(3.0) * np.sin(2 * np.pi * 9.0 * t)[:, None] * np.array([1.0, 0.3, 0.5])
    return t, qexp(slow + shake + rng.normal(0, 1e-3, (n, 3)))


@pytest.mark.parametrize("L", [0, 1, 3, 8])
def test_output_at_t_never_depends_on_frames_after_t_plus_L(L):
    t, q = _path()
    out = Causal(0.2, L).smooth(t, q)
    q2 = q.copy()
    k = 100
    q2[k + L + 1 :] = qexp(np.random.default_rng(1).normal(0, 0.3, (len(q) - k - L - 1, 3)))
    out2 = Causal(0.2, L).smooth(t, q2)
    assert qangle_between(out[: k + 1], out2[: k + 1]).max() < 1e-12
    q3 = q.copy()
    q3[k + L] = qexp(np.array([0.2, 0.0, 0.0]))  # the last frame frame k may wait for does change it
    assert qangle_between(Causal(0.2, L).smooth(t, q3)[k], out[k]) > 1e-4


def test_zero_lookahead_is_the_forward_pass_and_a_long_one_is_plain3d():
    t, q = _path()
    assert qangle_between(Causal(0.2, 0).smooth(t, q), Plain3D(0.2).forward(t, q)).max() < 1e-12
    # with L >> tau * fps, the truncated backward pass equals Plain 3D's away from the clip's end
    full = Plain3D(0.1).smooth(t, q)
    assert qangle_between(Causal(0.1, 120).smooth(t, q)[:100], full[:100]).max() < 1e-6


def test_lookahead_attenuates_the_shake_more_than_the_forward_pass_with_less_lag():
    t, q = _path()
    from fwstab.geometry.rotations import angular_speed

    def shake(x):  # residual 9 Hz content: rate of the path minus its heavily smoothed version
        return angular_speed(t, x)[30:-30].std()

    f0, f3 = Causal(0.1, 0).smooth(t, q), Causal(0.1, 3).smooth(t, q)
    assert shake(f3) < shake(f0)
    assert qangle_between(Causal(0.0, 3).smooth(t, q), q).max() < 1e-12
    with pytest.raises(ValueError, match="lookahead"):
        Causal(0.1, -1)


def test_causal_method_config():
    from hydra import compose, initialize_config_module

    from fwstab.methods import build_method

    with initialize_config_module("fwstab.conf", version_base="1.3"):
        cfg = compose("stabilize", overrides=["method=causal"])
    m = build_method(cfg.method)
    assert m.uses_imu and m.smoother.lookahead == 3 and m.smoother.time_constant == 0.25


@pytest.mark.parametrize(("tau", "L"), [(0.2, 0), (0.2, 1), (0.2, 5), (0.1, 30), (0.0, 3)])
def test_the_stream_fed_any_chunks_is_the_whole_path_smoothing_bit_for_bit(tau, L):
    t, q = _path(n=200, seed=3)
    q[3::5] *= -1.0  # sign flips in the input (the same rotations)
    ref = Causal(tau, L).smooth(t, q)
    rng = np.random.default_rng(L)
    for sizes in ([200], [1] * 200, list(rng.integers(1, 40, 30))):
        st = Causal(tau, L).stream()
        outs, i = [], 0
        for k in sizes:
            if i >= 200:
                break
            got = st.push(t[i : i + k], q[i : i + k])
            i += k
            # a frame is returned once L more have arrived, never before
            assert sum(len(o) for o in outs) + len(got) == (max(0, min(i, 200) - L) if tau > 0 else min(i, 200))
            outs.append(got)
        outs.append(st.finish())
        assert np.array_equal(np.concatenate(outs), ref)


def test_the_stream_refuses_time_going_back_and_returns_a_one_frame_path():
    t, q = _path(n=10)
    st = Causal(0.2, 3).stream()
    st.push(t[:5], q[:5])
    with pytest.raises(ValueError, match="strictly increasing"):
        st.push(t[4:6], q[4:6])
    one = Causal(0.2, 3).stream()
    assert len(one.push(t[:1], q[:1])) == 0 and np.array_equal(one.finish(), Causal(0.2, 3).smooth(t[:1], q[:1]))


def test_peek_is_the_path_ended_now_and_leaves_the_stream_as_it_was():
    """A live consumer's provisional values: the pending frames smoothed as if the path ended at the newest frame
    (the whole-path smoothing of the frames so far), the stream going on unchanged."""
    t, q = _path(n=40, seed=5)
    st = Causal(0.2, 3).stream()
    st.push(t[:20], q[:20])
    peek = st.peek()
    assert len(peek) == 3 and np.array_equal(peek, Causal(0.2, 3).smooth(t[:20], q[:20])[17:])
    assert np.array_equal(np.concatenate([st.push(t[20:], q[20:]), st.finish()]), Causal(0.2, 3).smooth(t, q)[17:])
    assert not np.allclose(peek, Causal(0.2, 3).smooth(t, q)[17:20])  # the later frames do move them


def test_streams_stepped_together_return_each_streams_own_values_bit_for_bit():
    """A live consumer's prior and bank: five time constants fed frame by frame (then a chunk of 7) through
    ``push_many`` / ``peek_many`` give exactly each stream's own ``push`` / ``peek`` / ``finish``."""
    t, q = _path(n=120, seed=2)
    taus = [0.25, 0.1, 0.25, 0.5, 1.0]
    own, many = [Causal(x, 3).stream() for x in taus], [Causal(x, 3).stream() for x in taus]
    got_own, got_many = [[] for _ in taus], [[] for _ in taus]
    steps = [(i, i + 1) for i in range(100)] + [(100, 107), (107, 120)]
    for a, b in steps:
        for out, st in zip(got_own, own, strict=True):
            out.append(st.push(t[a:b], q[a:b]))
        for out, v in zip(got_many, push_many(many, t[a:b], q[a:b]), strict=True):
            out.append(v)
        peeks = peek_many(many)
        assert all(np.array_equal(p, st.peek()) for p, st in zip(peeks, own, strict=True))
        assert sum(len(p) for p in peeks) == 5 * min(b, 3)  # the pending frames
    for x, y, s1, s2 in zip(got_own, got_many, own, many, strict=True):
        assert np.array_equal(np.concatenate([*x, s1.finish()]), np.concatenate([*y, s2.finish()]))
    assert not np.array_equal(np.concatenate(got_many[1]), np.concatenate(got_many[4]))  # the streams differ
