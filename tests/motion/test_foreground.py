"""Foreground-motion removal: masks against the synthetic truth, cleaned flow, the no-object case, the fill.

Which true mask: the flow of pair (i, i+1) is defined on the pixels of frame i and the removal's mask is
"the moving object in frame i", so it is compared with ``gt().mask(i)``. (Frame i+1's mask is the object one
frame later, ~0.5 px away here; the background the object covers in frame i+1 is not the object in frame i:
the removal fills its vectors, which are wrong, but keeps it out of the mask.)
"""

from __future__ import annotations

import numpy as np
import pytest
import torch
from hydra.utils import instantiate
from omegaconf import OmegaConf

from _shared import REPO
from fwstab.data import Clip
from fwstab.motion.flow import DISFlow
from fwstab.motion.foreground import (
    ForegroundResult,
    KMeansForeground,
    NoForeground,
    fill_masked,
    remove_foreground,
)
from fwstab.motion.rotational_flow import rotational_flow
from fwstab.synth.foreground import ForegroundConfig
from fwstab.synth.generate import ClipSpec, VideoConfig

CONF = REPO / "conf" / "motion" / "foreground"
VIDEO = VideoConfig(320, 180, 60.0, 0.5)
# (category, seed, moving objects): two objects covering 9-10 % of the frame together, and a clip without
# objects. Median inter-frame motion 3.5, 3.2, 2.4 and 7.2 px.
CLIPS = {
    "architecture": ("architecture", 100, 2),
    "roll": ("roll", 104, 2),
    "open_space": ("open_space", 102, 2),
    "empty": ("open_space", 202, 0),
}
MOVING = ["architecture", "roll", "open_space"]


def _iou(a: np.ndarray, b: np.ndarray) -> float:
    return float((a & b).sum() / max((a | b).sum(), 1))


@pytest.fixture(scope="module")
def data(synthetic_clip) -> dict[str, list[dict]]:
    """Per clip, every third frame pair (10): DIS medium flow, the true background flow (rotational flow of
    the true rows), the gyro-predicted flow (IMU integrated with the true time offset: a synced clip), frame i
    and its true mask."""
    dis = DISFlow("medium")
    out: dict[str, list[dict]] = {}
    threads = torch.get_num_threads()
    torch.set_num_threads(1)  # rotational_flow's small torch ops thrash with 2 threads on a busy 2-core box
    try:
        _fill(synthetic_clip, dis, out)
    finally:
        torch.set_num_threads(threads)
    return out


def _fill(make, dis: DISFlow, out: dict[str, list[dict]]) -> None:
    for name, (cat, seed, count) in CLIPS.items():
        d = make(ClipSpec(cat, seed, VIDEO, foreground=ForegroundConfig(count=count)))
        clip = Clip.load(d)
        gt = clip.gt()
        rows = np.load(d / "gt" / "rows.npy")
        imu_rows = clip.row_orientations(track=clip.orientation_track(time_offset=gt.time_offset))
        frames = list(clip.frames(fmt="gray"))
        pairs = []
        for i in range(0, len(frames) - 1, 3):
            m = gt.mask(i)
            pairs.append(
                dict(
                    flow=dis.compute(frames[i], frames[i + 1]),
                    true=None if count == 0 else rotational_flow(clip.camera, rows[i], rows[i + 1]),
                    pred=rotational_flow(clip.camera, imu_rows[i], imu_rows[i + 1]),
                    image=frames[i],
                    mask=np.zeros(frames[i].shape, bool) if m is None else m,
                )
            )
        out[name] = pairs


# Measured (median over 10 pairs of IoU with the true mask of frame i), gyro prediction + frame:
# architecture 0.85, roll 0.85, open_space 0.84; flow only (no prediction) 0.85, 0.85, 0.84. Over 10 such
# clips the median is 0.82 with the prediction and 0.80 without.
@pytest.mark.parametrize("clip", MOVING)
@pytest.mark.parametrize("with_prediction", [True, False], ids=["gyro", "flow-only"])
def test_mask_matches_the_moving_objects(data, clip, with_prediction):
    ious = []
    for p in data[clip]:
        assert p["mask"].mean() >= 0.05  # objects cover at least 5 % of the frame
        r = remove_foreground(p["flow"], p["pred"] if with_prediction else None, image=p["image"])
        assert isinstance(r, ForegroundResult) and r.mask.shape == p["mask"].shape and r.mask.dtype == bool
        ious.append(_iou(r.mask, p["mask"]))
    assert np.median(ious) >= 0.8, np.round(ious, 2)


@pytest.mark.parametrize("clip", MOVING)
def test_cleaned_flow_is_background_flow(data, clip):
    ratios = []
    for p in data[clip]:
        r = remove_foreground(p["flow"], p["pred"], image=p["image"])
        m = p["mask"]
        raw = np.linalg.norm(p["flow"] - p["true"], axis=0)
        clean = np.linalg.norm(r.flow_clean - p["true"], axis=0)
        # on the background: never worse than the raw flow (vectors outside `filled` are untouched)
        assert clean[~m].mean() <= raw[~m].mean() + 1e-6
        assert np.array_equal(r.flow_clean[:, ~r.filled], p["flow"][:, ~r.filled])
        assert (r.filled | ~r.mask).all()  # everything in the mask is filled
        ratios.append(clean[m].mean() / raw[m].mean())
    # on the objects the cleaned flow is close to the true background flow (measured ratio ~0.2-0.4)
    assert np.median(ratios) < 0.5, np.round(ratios, 2)


@pytest.mark.parametrize("with_prediction", [True, False], ids=["gyro", "flow-only"])
def test_no_moving_object_gives_an_empty_mask(data, with_prediction):
    for p in data["empty"]:
        r = remove_foreground(p["flow"], p["pred"] if with_prediction else None, image=p["image"])
        assert r.mask.mean() <= 0.01, r.stats
        if not r.mask.any():
            assert r.filled is not None and not r.filled.any()
            assert np.array_equal(r.flow_clean, p["flow"])


def test_pure_noise_is_not_split():
    rng = np.random.default_rng(0)
    flow = rng.normal(0, 0.3, (2, 90, 160)).astype(np.float32) + np.float32(2.0)
    r = remove_foreground(flow, np.full_like(flow, 2.0))
    assert not r.mask.any() and r.background_label == -1 and r.stats["reason"] == "clusters not distinct"
    assert np.array_equal(r.flow_clean, flow)


def _synthetic(obj_fraction_rows: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A smooth background flow (the prediction), an object region moving 4 px off it, a little noise."""
    rng = np.random.default_rng(1)
    H, W = 90, 160
    y, x = np.mgrid[0:H, 0:W].astype(np.float32)
    pred = np.stack([2.0 + 0.02 * (y - H / 2), -1.0 + 0.02 * (x - W / 2)]).astype(np.float32)
    obj = np.zeros((H, W), bool)
    obj[:obj_fraction_rows, 20:140] = True
    flow = pred + rng.normal(0, 0.1, pred.shape).astype(np.float32)
    flow[0][obj] += 4.0
    return flow, pred, obj


def test_background_is_the_cluster_agreeing_with_the_prediction():
    flow, pred, obj = _synthetic(70)  # the object covers 58 % of the frame
    assert obj.mean() > 0.5
    r = remove_foreground(flow, pred, occlusion=False, grow=0, poly_degree_predicted=None)
    assert _iou(r.mask, obj) > 0.95 and "agreeing" in r.stats["reason"]
    # without a prediction the larger cluster is the background (documented): the object is kept
    r = remove_foreground(flow, None, occlusion=False, grow=0, poly_degree=None)
    assert _iou(r.mask, ~obj) > 0.9 and r.stats["reason"] == "kept the larger cluster"
    # an agreeing cluster below min_background_fraction means the prediction is not trusted
    r = remove_foreground(flow, pred, occlusion=False, grow=0, poly_degree_predicted=None, min_background_fraction=0.5)
    assert _iou(r.mask, ~obj) > 0.9 and "too small" in r.stats["reason"]


def test_small_object_and_specks():
    flow, pred, obj = _synthetic(0)
    flow[0][30:50, 60:90] += 3.0  # an object (4 % of the frame)
    flow[0][80, 10] += 9.0  # and an isolated wild vector
    r = remove_foreground(flow, pred, occlusion=False, grow=0)
    truth = np.zeros_like(obj)
    truth[30:50, 60:90] = True
    assert _iou(r.mask, truth) > 0.9 and not r.mask[80, 10]


def test_inputs_are_validated():
    with pytest.raises(ValueError, match=r"\(2, H, W\)"):
        remove_foreground(np.zeros((90, 160, 2), np.float32))
    with pytest.raises(ValueError, match="predicted"):
        remove_foreground(np.zeros((2, 90, 160), np.float32), np.zeros((2, 90, 80), np.float32))
    with pytest.raises(TypeError):
        remove_foreground(np.zeros((2, 90, 160), np.float32), no_such_param=1)


# ------------------------------------------------------------------------------------------- fill
def test_fill_constant_field_stays_constant():
    flow = np.empty((2, 40, 50), np.float32)
    flow[0], flow[1] = 1.25, -3.5
    mask = np.zeros((40, 50), bool)
    mask[5:30, 10:45] = True  # a large hole
    mask[0:3, 0:4] = True  # one at the corner
    mask[39, 49] = True
    garbage = flow.copy()
    garbage[:, mask] = 1e6
    out = fill_masked(garbage, mask)
    assert np.array_equal(out, flow)  # exactly: means of equal values


def test_fill_is_the_mean_of_valid_neighbours():
    rng = np.random.default_rng(2)
    flow = rng.normal(0, 1, (2, 20, 30)).astype(np.float32)
    mask = np.zeros((20, 30), bool)
    mask[10, 12] = True  # one pixel: the mean of its 8 neighbours
    mask[0, 0] = True  # a corner: the mean of its 3 neighbours
    out = fill_masked(flow, mask)
    nb = np.ones((3, 3), bool)
    nb[1, 1] = False
    assert np.allclose(out[:, 10, 12], flow[:, 9:12, 11:14][:, nb].mean(1), atol=1e-6)
    assert np.allclose(out[:, 0, 0], (flow[:, 0, 1] + flow[:, 1, 0] + flow[:, 1, 1]) / 3, atol=1e-6)
    assert np.array_equal(out[:, ~mask], flow[:, ~mask])  # valid vectors are never changed
    # a 3x3 hole: its ring is filled first, the centre from the filled ring
    mask = np.zeros((20, 30), bool)
    mask[4:7, 4:7] = True
    out = fill_masked(flow, mask)
    assert np.isfinite(out).all() and np.array_equal(out[:, ~mask], flow[:, ~mask])
    ring = mask.copy()
    ring[5, 5] = False
    assert np.allclose(out[:, 5, 5], out[:, ring].mean(1), atol=1e-6)


def test_fill_edge_cases():
    flow = np.arange(2 * 6 * 7, dtype=np.float32).reshape(2, 6, 7)
    assert np.array_equal(fill_masked(flow, np.zeros((6, 7), bool)), flow)
    assert np.array_equal(fill_masked(flow, np.ones((6, 7), bool)), flow)  # nothing valid to fill from
    mask = np.zeros((6, 7), bool)
    mask[:, 2:] = True
    once = fill_masked(flow, mask, max_iterations=1)  # one ring: column 2 only
    assert np.array_equal(once[:, :, 3:], flow[:, :, 3:]) and not np.array_equal(once[:, :, 2], flow[:, :, 2])
    with pytest.raises(ValueError, match="fill_masked"):
        fill_masked(flow, np.zeros((6, 6), bool))


# ------------------------------------------------------------------------------------------- configs
def test_configs_instantiate(data):
    p = data["architecture"][0]
    fg = instantiate(OmegaConf.load(CONF / "kmeans.yaml"))
    assert isinstance(fg, KMeansForeground)
    r = fg(p["flow"], p["pred"], p["image"])
    ref = remove_foreground(p["flow"], p["pred"], image=p["image"])
    assert np.array_equal(r.mask, ref.mask) and np.array_equal(r.flow_clean, ref.flow_clean)
    assert fg.cache_key() == KMeansForeground().cache_key()  # the yaml holds the defaults
    off = instantiate(OmegaConf.load(CONF / "none.yaml"))
    assert isinstance(off, NoForeground) and not off.enabled
    r = off(p["flow"], p["pred"], p["image"])
    assert not r.mask.any() and np.array_equal(r.flow_clean, p["flow"])
    assert off.cache_key() != fg.cache_key()


def test_poly_model_on_a_grid_is_every_pixels_model_indexed():
    """``poly_model`` on a grid (what the removal evaluates before any split) has exactly the values of the
    every-pixel model at those pixels, and ``robust_poly_fit`` recovers a planted quadratic under outliers."""
    from fwstab.motion.foreground_ops import poly_fit, poly_model, robust_poly_fit

    H, W = 90, 160
    y, x = np.mgrid[0:H, 0:W].astype(np.float64)
    xn, yn = (x - (W - 1) / 2) / 80.0, (y - (H - 1) / 2) / 80.0
    field = np.stack([1.0 + 2.0 * xn - 0.5 * yn**2, -1.0 + xn * yn]).astype(np.float32)
    field[:, 10:30, 20:60] += 9.0  # an object the trimmed fit must ignore
    model, inl = robust_poly_fit(field, 2, max_samples=1024)
    assert np.abs(model - field)[:, 40:, 80:].max() < 1e-4 and 0.85 < inl < 0.98
    ys, xs = np.arange(1, H, 4), np.arange(2, W, 4)
    use = np.ones((len(ys), len(xs)), bool)
    coef, _ = poly_fit(field[:, ys[:, None], xs[None, :]], (ys, xs, use), (H, W), 2)
    full = poly_model(coef, 2, (H, W))
    np.testing.assert_array_equal(poly_model(coef, 2, (H, W), ys, xs), full[:, ys[:, None], xs[None, :]])


def test_rotational_flow_batches_leading_dims_exactly():
    """A batch of frame pairs gives each pair's flow exactly as alone (rolling shutter: 9 rows; global: 1)."""
    from fwstab.geometry.camera import camera_from_dict

    lens = {"model": "fisheye", "width": 160, "height": 90, "fx": 80, "fy": 80, "cx": 80, "cy": 45}
    cam = camera_from_dict({**lens, "dist": [0.02, -0.01, 0, 0]})
    rng = np.random.default_rng(5)
    for rows in (9, 1):
        q = rng.normal(size=(2, 4, rows, 4))
        q[..., 0] += 30
        q /= np.linalg.norm(q, axis=-1, keepdims=True)
        batch = rotational_flow(cam, q[0], q[1], step=8)
        assert batch.shape == (4, 2, 13, 21)  # every 8th pixel, the last row and column included
        for i in range(4):
            np.testing.assert_array_equal(batch[i], rotational_flow(cam, q[0, i], q[1, i], step=8))
        assert np.abs(batch).max() > 1.0  # the rotations move pixels
