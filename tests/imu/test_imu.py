"""IMU: orientation strings, ImuData validation, imu.csv reading (integration: test_integrate.py).

Conventions under test (SPEC 2): ``dq/dt = 0.5 q ⊗ (0, ω)`` with body-frame ``ω``; so for a rate about a fixed
axis ``n`` the orientation is ``exp(n ∫ω)``; row ``y`` of frame ``i`` is read at ``t_i + y / H * readout``.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from fwstab.data.clip import read_imu_csv, write_imu_csv
from fwstab.errors import InputError
from fwstab.geometry.quaternion import quat_angle_between, quat_exp
from fwstab.imu.axes import all_orientations, apply_orientation, orientation_matrix, parse_orientation
from fwstab.imu.data import ImuData


def angle_err(q_a: np.ndarray, q_b: np.ndarray) -> float:
    """Largest rotation angle (rad) between two stacks of quaternions."""
    return float(quat_angle_between(torch.as_tensor(q_a), torch.as_tensor(q_b)).max())


def qexp(r: np.ndarray) -> np.ndarray:
    return quat_exp(torch.as_tensor(np.asarray(r, dtype=np.float64))).numpy()


# ======================================================================= orientation strings
def test_orientation_strings_follow_gyroflow():
    """Gyroflow's own mapping, ``IMUTransforms::orient`` in gyroflow/gyroflow
    ``src/core/gyro_source/imu_transforms.rs`` (earlier inline in ``gyro_source.rs``)::

        let map = |o: u8| match o as char { 'X' => inp[0], 'x' => -inp[0], 'Y' => inp[1], 'y' => -inp[1],
                                            'Z' => inp[2], 'z' => -inp[2], err => panic!(...) };
        [map(io[0]), map(io[1]), map(io[2])]

    i.e. output (camera) axis ``i`` takes the input (IMU) axis named by the ``i``-th letter, negated when the
    letter is lowercase; Gyroflow applies it to the gyro and the accelerometer alike (before its optional
    extra rotation), and skips it for "XYZ". Gyroflow panics on a letter outside XYZxyz and does not check for
    repeated axes; fwstab raises ``ValueError`` for both.
    """
    v = np.array([1.0, 2.0, 3.0])
    assert apply_orientation(v, "XYZ").tolist() == [1.0, 2.0, 3.0]
    assert apply_orientation(v, "yXZ").tolist() == [-2.0, 1.0, 3.0]  # the paper's rig: (-y, x, z)
    assert apply_orientation(v, "xyz").tolist() == [-1.0, -2.0, -3.0]
    assert apply_orientation(v, "xYZ").tolist() == [-1.0, 2.0, 3.0]  # Gyroflow docs: "xYZ" inverts X
    assert apply_orientation(v, "ZXY").tolist() == [3.0, 1.0, 2.0]
    assert apply_orientation(v, "zYx").tolist() == [-3.0, 2.0, -1.0]
    assert parse_orientation("yXZ") == ((1, 0, 2), (-1.0, 1.0, 1.0))
    assert np.array_equal(orientation_matrix("XYZ"), np.eye(3))
    assert np.array_equal(orientation_matrix("yXZ"), np.array([[0, -1, 0], [1, 0, 0], [0, 0, 1]]))


def gyroflow_orient(inp: np.ndarray, s: str) -> np.ndarray:
    """A line-by-line port of Gyroflow's ``orient`` (see above), as the reference."""
    m = {"X": inp[0], "x": -inp[0], "Y": inp[1], "y": -inp[1], "Z": inp[2], "z": -inp[2]}
    return np.array([m[s[0]], m[s[1]], m[s[2]]])


def test_all_48_strings_match_gyroflow_and_matrix():
    strings = all_orientations()
    assert len(strings) == 48 and len(set(strings)) == 48
    proper = all_orientations(proper_only=True)
    assert len(proper) == 24 and set(proper) <= set(strings)
    rng = np.random.default_rng(0)
    v = rng.normal(size=(10, 3))
    for s in strings:
        M = orientation_matrix(s)
        out = apply_orientation(v, s)
        assert np.array_equal(out, v @ M.T), s
        assert np.array_equal(out, np.stack([gyroflow_orient(x, s) for x in v])), s
        assert np.array_equal(M @ M.T, np.eye(3))
        assert round(np.linalg.det(M)) == (1 if s in proper else -1)
    # the proper ones are exactly the 24 rotations of the cube
    assert len({orientation_matrix(s).tobytes() for s in proper}) == 24


@pytest.mark.parametrize("bad", ["XXY", "ABC", "XY", "", "XYZW", "xYx", "X Y", "XYz "])
def test_invalid_orientation_strings(bad):
    with pytest.raises(ValueError, match=f"unknown IMU orientation string {bad!r}"):
        parse_orientation(bad)
    with pytest.raises(ValueError, match=repr(bad)):
        apply_orientation(np.zeros(3), bad)


def test_orientation_not_a_string():
    with pytest.raises(ValueError, match="123"):
        parse_orientation(123)  # type: ignore[arg-type]


def test_apply_orientation_batches_and_int_input():
    v = np.arange(12).reshape(2, 2, 3)
    out = apply_orientation(v, "yXZ")
    assert out.shape == (2, 2, 3) and out.dtype == np.float64
    assert out[1, 1].tolist() == [-10.0, 9.0, 11.0]
    f32 = apply_orientation(v.astype(np.float32), "xyz")
    assert f32.dtype == np.float32


def test_imudata_oriented_maps_gyro_and_accel():
    t = np.array([0.0, 0.01])
    imu = ImuData(t, np.array([[1.0, 2, 3], [4, 5, 6]]), np.array([[7.0, 8, 9], [1, 2, 3]]))
    o = imu.oriented("yXZ")
    assert o.gyro.tolist() == [[-2.0, 1.0, 3.0], [-5.0, 4.0, 6.0]]
    assert o.accel.tolist() == [[-8.0, 7.0, 9.0], [-2.0, 1.0, 3.0]]
    assert np.array_equal(o.t, imu.t)
    assert imu.oriented("XYZ").gyro.tolist() == imu.gyro.tolist()
    assert ImuData(imu.t, imu.gyro).oriented("zyx").accel is None


# ============================================================================== ImuData
def make_imu(n=11, rate=100.0, accel=True) -> ImuData:
    t = np.arange(n) / rate
    g = np.tile([0.1, -0.2, 0.3], (n, 1))
    return ImuData(t, g, np.tile([0.0, 9.80665, 0.0], (n, 1)) if accel else None)


def test_imudata_properties():
    imu = make_imu(11, 200.0)
    assert len(imu) == 11
    assert imu.t.dtype == np.float64 and imu.gyro.dtype == np.float64
    assert imu.rate_hz == pytest.approx(200.0)
    assert imu.duration == pytest.approx(0.05)
    s = imu.shifted(1.5)
    assert s.t[0] == 1.5 and s.t[-1] == pytest.approx(1.55) and np.array_equal(s.gyro, imu.gyro)
    sl = imu.slice(0.01, 0.03)
    assert len(sl) == 5 and sl.t[0] == pytest.approx(0.01) and sl.accel.shape == (5, 3)
    assert ImuData(np.array([0.0, 0.1]), np.zeros((2, 3), dtype=np.float32)).gyro.dtype == np.float64
    assert math.isnan(ImuData(np.zeros(1), np.zeros((1, 3))).rate_hz)
    assert imu.validate("x.csv") is imu


def bad_imus() -> dict[str, tuple[ImuData, str]]:
    t = np.arange(6) / 100.0
    g = np.zeros((6, 3))
    nan_g = g.copy()
    nan_g[3, 1] = np.nan
    inf_a = np.zeros((6, 3))
    inf_a[4, 2] = np.inf
    dup = t.copy()
    dup[3] = dup[2]
    back = t.copy()
    back[4] = 0.005
    nan_t = t.copy()
    nan_t[2] = np.nan
    return {
        "empty": (ImuData(np.zeros(0), np.zeros((0, 3))), "empty"),
        "one sample": (ImuData(np.zeros(1), np.zeros((1, 3))), "1 sample"),
        "NaN gyro": (ImuData(t, nan_g), "NaN/inf values, first at sample 3"),
        "inf accel": (ImuData(t, g, inf_a), "NaN/inf values, first at sample 4"),
        "NaN time": (ImuData(nan_t, g), "NaN/inf values, first at sample 2"),
        "duplicate": (ImuData(dup, g), "duplicate IMU timestamp 0.02 at samples 2 and 3"),
        "non-monotonic": (ImuData(back, g), "not increasing: sample 4"),
        "gyro shape": (ImuData(t, np.zeros((6, 2))), "gyro must be N x 3"),
        "accel shape": (ImuData(t, g, np.zeros((5, 3))), "accelerometer must be N x 3"),
    }


@pytest.mark.parametrize("case", list(bad_imus()))
def test_validate_errors_name_the_file(case, tmp_path):
    imu, problem = bad_imus()[case]
    path = tmp_path / "logs" / "flight.csv"
    with pytest.raises(InputError) as ei:
        imu.validate(path)
    msg = str(ei.value)
    assert msg.startswith(f"{path}: "), msg
    assert problem in msg, msg
    assert "\n" not in msg
    assert ei.value.path == str(path)


def test_check_covers():
    imu = make_imu(101, 100.0)  # [0, 1] s
    imu.check_covers(0.0, 1.0)
    imu.check_covers(0.2, 0.7, "imu.csv")
    imu.check_covers(-0.015, 1.015)  # within two sample periods
    for t0, t1 in ((-0.03, 0.5), (0.5, 1.03), (-1.0, 2.0)):
        with pytest.raises(InputError, match=r"^imu\.csv: IMU log covers \[0\.000, 1\.000\] s but the video"):
            imu.check_covers(t0, t1, "imu.csv")
    with pytest.raises(InputError, match="covers"):
        imu.check_covers(-0.015, 1.0, "imu.csv", tolerance=0.0)
    with pytest.raises(InputError, match="covers nothing"):
        ImuData(np.zeros(0), np.zeros((0, 3))).check_covers(0.0, 1.0, "imu.csv")


# ============================================================================== imu.csv
BAD_CSV = {
    "empty file": ("", "IMU log is empty"),
    "header only": ("t,gx,gy,gz\n", "header only"),
    "header only, 7 columns": ("t,gx,gy,gz,ax,ay,az", "header only"),
    "NaN row": ("t,gx,gy,gz\n0.0,0,0,0\n0.01,nan,0,0\n0.02,0,0,0\n", "NaN/inf values, first at sample 1"),
    "non-monotonic": ("t,gx,gy,gz\n0.0,0,0,0\n0.02,0,0,0\n0.01,0,0,0\n", "not increasing: sample 2"),
    "duplicate timestamps": (
        "t,gx,gy,gz\n0.0,0,0,0\n0.01,0,0,0\n0.01,1,0,0\n",
        "duplicate IMU timestamp 0.01 at samples 1 and 2",
    ),
    "wrong header names": (
        "time,gx,gy,gz\n0.0,0,0,0\n0.01,0,0,0\n",
        "IMU header must be t,gx,gy,gz[,ax,ay,az], got 'time,gx,gy,gz'",
    ),
    "wrong header order": ("t,gy,gx,gz\n0.0,0,0,0\n0.01,0,0,0\n", "got 't,gy,gx,gz'"),
    "partial accel header": ("t,gx,gy,gz,ax\n0.0,0,0,0,0\n0.01,0,0,0,0\n", "IMU header must be"),
    "no header": ("0.0,0,0,0\n0.01,0,0,0\n", "IMU header must be"),
    "rows shorter than header": ("t,gx,gy,gz,ax,ay,az\n0.0,0,0,0\n0.01,0,0,0\n", "4 columns, header has 7"),
    "ragged rows": ("t,gx,gy,gz\n0.0,0,0,0\n0.01,0,0\n", "unparsable IMU row"),
    "text value": ("t,gx,gy,gz\n0.0,0,0,abc\n0.01,0,0,0\n", "unparsable IMU row"),
    "one sample": ("t,gx,gy,gz\n0.0,0,0,0\n", "1 sample"),
}


@pytest.mark.parametrize("case", list(BAD_CSV))
def test_read_imu_csv_errors_name_the_file(case, tmp_path):
    text, problem = BAD_CSV[case]
    path = tmp_path / "clip" / "imu.csv"
    path.parent.mkdir()
    path.write_text(text)
    with pytest.raises(InputError) as ei:
        read_imu_csv(path)
    msg = str(ei.value)
    assert msg.startswith(f"{path}: ") and problem in msg, msg
    assert "\n" not in msg


def test_read_imu_csv_missing_file_and_folder(tmp_path):
    for p in (tmp_path / "nope.csv", tmp_path):
        with pytest.raises(InputError, match=f"^{p}: IMU log not found"):
            read_imu_csv(p)


def test_read_imu_csv_header_only_gives_no_warning(tmp_path, recwarn):
    p = tmp_path / "imu.csv"
    p.write_text("t,gx,gy,gz\n")
    with pytest.raises(InputError):
        read_imu_csv(p)
    assert not [w for w in recwarn if issubclass(w.category, UserWarning)]


def test_imu_csv_round_trip(tmp_path):
    rng = np.random.default_rng(1)
    t = 1234.5 + np.cumsum(rng.uniform(0.001, 0.003, 500))
    g = rng.normal(0, 3, (500, 3))
    a = rng.normal(0, 10, (500, 3))
    for accel in (a, None):
        p = tmp_path / f"imu_{accel is None}.csv"
        write_imu_csv(p, ImuData(t, g, accel))
        header = p.read_text().splitlines()[0]
        assert header == ("t,gx,gy,gz" if accel is None else "t,gx,gy,gz,ax,ay,az")
        back = read_imu_csv(p)
        assert np.abs(back.t - t).max() <= 5e-10  # %.9f
        assert np.abs(back.gyro - g).max() <= 1e-8 * np.abs(g).max()  # %.9g: 9 significant digits
        if accel is None:
            assert back.accel is None
        else:
            assert np.abs(back.accel - a).max() <= 1e-8 * np.abs(a).max()


def test_read_imu_csv_tolerates_crlf_spaces_and_blank_lines(tmp_path):
    p = tmp_path / "imu.csv"
    p.write_text("t, gx, gy, gz\r\n0.0,1,2,3\r\n\r\n0.01,4,5,6\r\n")
    imu = read_imu_csv(p)
    assert imu.t.tolist() == [0.0, 0.01] and imu.gyro.tolist() == [[1, 2, 3], [4, 5, 6]]
