"""The paper's metrics (SPEC 7) on constructed homography series (exact numbers, cross-checked against an
independent computation), end to end on real frames (SIFT recovers a known warp; features cached once;
failed pairs counted), the ground-truth metrics, and ``python -m fwstab.evaluate``'s config path."""

from __future__ import annotations

import json
import math
import shutil
from pathlib import Path

import cv2
import numpy as np
import pytest
import torch
from hydra import compose, initialize_config_module

from fwstab.data import Clip
from fwstab.errors import InputError
from fwstab.geometry.quaternion import quat_slerp
from fwstab.geometry.rolling_shutter import mid_row_time
from fwstab.io.video import VideoWriter, iter_frames
from fwstab.metrics.evaluate import (
    evaluate_videos,
    ground_truth_metrics,
    homography_series,
    load_virtual_path,
    paper_metrics,
    save_virtual_path,
)
from fwstab.metrics.features import FeatureConfig, VideoFeatures, cache_path, estimate_homography, video_features
from fwstab.metrics.scores import (
    cropping_score,
    distortion_score,
    low_frequency_ratio,
    stability_score,
)
from fwstab.synth.generate import ClipSpec, VideoConfig

torch.set_num_threads(1)
cv2.setNumThreads(1)

W, H, FPS, N = 320, 180, 30.0, 30


# ------------------------------------------------------------------------------------------- helpers
def about_centre(A: np.ndarray, w: float = W, h: float = H) -> np.ndarray:
    """The 2x2 linear map ``A`` applied about the image centre, as a 3x3 homography."""
    c = np.array([(w - 1) / 2, (h - 1) / 2])
    M = np.eye(3)
    M[:2, :2] = A
    M[:2, 2] = c - A @ c
    return M


def zoom(s: float) -> np.ndarray:
    return about_centre(np.eye(2) * s)


def rot(deg: float) -> np.ndarray:
    a = math.radians(deg)
    return np.array([[math.cos(a), -math.sin(a)], [math.sin(a), math.cos(a)]])


def pose(x: float, y: float, theta_deg: float) -> np.ndarray:
    P = np.eye(3)
    P[:2, :2] = rot(theta_deg)
    P[:2, 2] = (x, y)
    return P


def steps(P: list[np.ndarray]) -> list[np.ndarray]:
    """Consecutive homographies ``H_t = P_{t-1}^-1 P_t`` whose accumulation ``P_0 H_1 ... H_t`` is ``P_t``
    (``P_0 = I``)."""
    out, prev = [], np.eye(3)
    for p in P:
        out.append(np.linalg.inv(prev) @ p)
        prev = p
    return out


def smooth_path(n: int = 300, jitter_px: float = 0.0, jitter_deg: float = 0.0, f: float = 0.37) -> list[np.ndarray]:
    """A smooth manoeuvre that comes back (a Gaussian pan out and back to 25 px, a slow sin^2 climb of 8 px,
    a slow roll of 2 deg); optionally plus a sinusoidal jitter at ``f`` cycles per frame."""
    k = np.arange(1, n + 1)
    u = k / n
    x = 25.0 * np.exp(-(((u - 0.45) / 0.18) ** 2)) + jitter_px * np.sin(2 * np.pi * f * k)
    y = 8.0 * np.sin(np.pi * u) ** 2 + jitter_px * np.cos(2 * np.pi * f * k + 0.3)
    th = 2.0 * np.sin(np.pi * u) ** 2 + jitter_deg * np.sin(2 * np.pi * f * k + 1.0)
    return [pose(a, b, c) for a, b, c in zip(x, y, th, strict=True)]


# ----------------------------------------------------------------------------------- constructed cases
def test_unchanged_video_has_crop_and_distortion_one():
    Hs = [np.eye(3)] * 40
    crop, dist, stab = cropping_score(Hs), distortion_score(Hs), stability_score(Hs)
    assert crop.mean == 1.0 and crop.min == 1.0 and crop.mean_public == 1.0 and crop.failed == 0
    assert dist.min == 1.0 and dist.mean == 1.0
    assert stab.min == 1.0 and stab.mean == 1.0  # no motion at all: defined as perfectly stable


def test_constant_zoom_gives_crop_0_9():
    Hs = [zoom(1 / 0.9)] * 25  # output = input scaled up by 1/0.9 about the centre
    crop, dist = cropping_score(Hs), distortion_score(Hs)
    assert crop.mean == pytest.approx(0.9, abs=1e-12)
    assert crop.min == pytest.approx(0.9, abs=1e-12)
    assert crop.mean_public == pytest.approx(0.9, abs=1e-12)
    assert dist.min == pytest.approx(1.0, abs=1e-12)
    # a rotated zoom crops the same: s = sqrt(H00^2 + H01^2)
    assert cropping_score([about_centre(rot(7.0) / 0.9)]).mean == pytest.approx(0.9, abs=1e-12)
    # zooming out (s < 1) is clipped to 1 per frame; ModelScope clips the mean instead
    c = cropping_score([zoom(1 / 0.8), zoom(0.5)])
    assert c.mean == pytest.approx((0.8 + 1.0) / 2, abs=1e-12)
    assert c.mean_public == pytest.approx(1.0)  # min(mean(0.8, 2.0), 1)
    assert c.min == pytest.approx(0.8, abs=1e-12)


def test_anisotropic_scale_gives_distortion_0_8():
    assert distortion_score([about_centre(np.diag([1.0, 0.8]))]).min == pytest.approx(0.8, abs=1e-12)
    assert distortion_score([about_centre(np.diag([1.25, 1.0]))]).min == pytest.approx(0.8, abs=1e-12)
    # the same stretch along a rotated axis: eigenvalues 1 and 0.8 still
    A = rot(30) @ np.diag([1.0, 0.8]) @ rot(-30)
    assert distortion_score([about_centre(A)]).min == pytest.approx(0.8, abs=1e-12)
    # a similarity (rotation + scale: complex eigenvalues) has no distortion
    assert distortion_score([about_centre(1.3 * rot(12.0))]).min == pytest.approx(1.0, abs=1e-12)
    d = distortion_score([np.eye(3), about_centre(np.diag([1.0, 0.8])), about_centre(np.diag([1.0, 0.9]))])
    assert d.min == pytest.approx(0.8, abs=1e-12)
    assert d.mean == pytest.approx((1.0 + 0.8 + 0.9) / 3, abs=1e-12)


def test_failed_pairs_are_counted_and_handled():
    Hs = [zoom(1 / 0.9), None, zoom(1 / 0.8), np.full((3, 3), np.nan)]
    c, d = cropping_score(Hs), distortion_score(Hs)
    assert c.failed == 2 and d.failed == 2
    assert c.mean == pytest.approx(0.85, abs=1e-12)  # failed frames excluded, not replaced
    assert np.isnan(c.per_frame[[1, 3]]).all()
    assert math.isnan(cropping_score([None, None]).mean)  # nothing measured
    # stability: a failed consecutive pair is an identity step (no motion), counted
    steps_ok = [pose(1.0, 0.0, 0.0)] * 10
    with_fail = [*steps_ok[:4], None, *steps_ok[5:]]
    s = stability_score(with_fail)
    assert s.failed == 1
    np.testing.assert_allclose(s.trans_series, [1, 2, 3, 4, 4, 5, 6, 7, 8, 9])


def test_smooth_path_is_stable_and_jitter_is_not():
    smooth = stability_score(steps(smooth_path()))
    print(f"smooth: translation {smooth.translation:.4f} rotation {smooth.rotation:.4f}")
    assert smooth.min >= 0.95 and smooth.mean >= 0.95
    # the same path plus a pure sinusoidal jitter at a high frequency (0.37 cycles per frame = 11 Hz at 30 fps)
    shaky = stability_score(steps(smooth_path(jitter_px=3.0, jitter_deg=0.3)))
    print(f"shaky: translation {shaky.translation:.4f} rotation {shaky.rotation:.4f}")
    assert shaky.translation < smooth.translation - 0.02
    assert shaky.rotation < smooth.rotation - 0.05
    assert shaky.min < smooth.min - 0.05 and shaky.mean < smooth.mean - 0.03
    # more jitter, less stable
    worse = stability_score(steps(smooth_path(jitter_px=6.0, jitter_deg=0.8)))
    assert worse.translation < shaky.translation and worse.rotation < shaky.rotation


def test_paths_with_net_motion_score_as_documented():
    """The FFT's periodic extension jumps when a path does not come back: a constant-velocity pan scores
    ~0.88 on translation, an S-curve pan ~0.93 (the module docstring)."""
    s = stability_score([pose(2.0, 0.0, 0.0)] * 300)
    print(f"constant pan: translation {s.translation:.4f}")
    assert 0.85 < s.translation < 0.92
    assert s.rotation == 1.0
    u = np.arange(1, 301) / 300
    s = stability_score(steps([pose(20.0 * (1 - math.cos(math.pi * v)), 0.0, 0.0) for v in u]))
    print(f"S-curve pan: translation {s.translation:.4f}")
    assert 0.9 < s.translation < 0.95


# ---------------------------------------------------------------------------- independent computation
def _independent_stability(Hs: list[np.ndarray]) -> tuple[float, float]:
    """The public scripts' recipe, written out: explicit accumulation, an explicit DFT (no np.fft), DC
    removed, first half kept, bins 1..5 over all."""
    P = [[1.0 if i == j else 0.0 for j in range(3)] for i in range(3)]
    tr, ro = [], []
    for Hm in Hs:
        P = [[sum(P[i][k] * float(Hm[k][j]) for k in range(3)) for j in range(3)] for i in range(3)]
        tr.append(math.sqrt(P[0][2] ** 2 + P[1][2] ** 2))
        ro.append(math.atan2(P[1][0], P[0][0]) * 180 / math.pi)

    def ratio(x):
        n = len(x)
        e = []
        for k in range(1, 1 + (n - 1) // 2):
            re = sum(x[m] * math.cos(2 * math.pi * k * m / n) for m in range(n))
            im = -sum(x[m] * math.sin(2 * math.pi * k * m / n) for m in range(n))
            e.append(re * re + im * im)
        return sum(e[:5]) / sum(e)

    return ratio(tr), ratio(ro)


def _independent_distortion(Hm: np.ndarray) -> float:
    a, b, c, d = Hm[0, 0], Hm[0, 1], Hm[1, 0], Hm[1, 1]
    tr, det = a + d, a * d - b * c
    disc = ((a - d) / 2) ** 2 + b * c  # = tr^2/4 - det, without the cancellation near the identity
    if disc >= 0:  # real eigenvalues
        l1, l2 = abs(tr / 2 + math.sqrt(disc)), abs(tr / 2 - math.sqrt(disc))
    else:  # complex pair: equal moduli
        l1 = l2 = math.sqrt(det)
    return min(l1, l2) / max(l1, l2)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_scores_match_an_independent_computation(seed):
    rng = np.random.default_rng(seed)
    n = 97 + 20 * seed  # odd and even lengths
    P = smooth_path(n, jitter_px=rng.uniform(0, 3), jitter_deg=rng.uniform(0, 0.5), f=rng.uniform(0.1, 0.45))
    Hs = steps(P)
    for Hm in Hs:  # a little perspective and shear as SIFT homographies have
        Hm[2, :2] += rng.normal(0, 1e-5, 2)
        Hm[0, 1] += rng.normal(0, 1e-3)
    s = stability_score(Hs)
    t_ref, r_ref = _independent_stability(Hs)
    assert s.translation == pytest.approx(t_ref, rel=1e-9)
    assert s.rotation == pytest.approx(r_ref, rel=1e-9)
    assert s.min == pytest.approx(min(t_ref, r_ref), rel=1e-9)
    assert s.mean == pytest.approx((t_ref + r_ref) / 2, rel=1e-9)
    # the public slicing, literally: np.delete(E, 0)[: len // 2]
    e = np.abs(np.fft.fft(s.trans_series)) ** 2
    e = np.delete(e, 0)
    e = e[: len(e) // 2]
    assert s.translation == pytest.approx(e[:5].sum() / e.sum(), rel=1e-9)

    Hio = [about_centre(np.diag(rng.uniform(0.8, 1.25, 2)) @ rot(rng.uniform(-5, 5))) for _ in range(20)]
    Hio += [about_centre(rng.uniform(0.9, 1.3) * rot(rng.uniform(-5, 5))) for _ in range(5)]
    crop, dist = cropping_score(Hio), distortion_score(Hio)
    ref_crop = [min(1.0, 1.0 / math.hypot(Hm[0, 0], Hm[0, 1])) for Hm in Hio]
    ref_dist = [_independent_distortion(Hm) for Hm in Hio]
    assert crop.mean == pytest.approx(sum(ref_crop) / len(ref_crop), rel=1e-12)
    assert crop.mean_public == pytest.approx(
        min(1.0, float(np.mean([1 / math.hypot(h[0, 0], h[0, 1]) for h in Hio]))), rel=1e-12
    )
    assert dist.min == pytest.approx(min(ref_dist), rel=1e-9)
    assert dist.mean == pytest.approx(sum(ref_dist) / len(ref_dist), rel=1e-9)


def test_low_frequency_ratio_edge_cases():
    assert low_frequency_ratio(np.full(50, 3.0)) == 1.0
    assert math.isnan(low_frequency_ratio(np.array([0.0, 1.0])))  # no bins
    assert low_frequency_ratio(np.sin(2 * np.pi * 2 * np.arange(64) / 64)) == pytest.approx(1.0)
    assert low_frequency_ratio(np.sin(2 * np.pi * 20 * np.arange(64) / 64)) == pytest.approx(0.0, abs=1e-12)


# --------------------------------------------------------------------------------- end to end (SIFT)
@pytest.fixture(scope="module")
def clip_dir(synthetic_clip) -> Path:
    return synthetic_clip(ClipSpec("architecture", 7, VideoConfig(width=W, height=H, fps=FPS, duration_s=N / FPS)))


def _warped(clip_dir: Path, out: Path, M: np.ndarray, black: set[int] = frozenset()) -> Path:
    with VideoWriter(out, W, H, FPS, crf=12) as vw:
        for i, _, img in iter_frames(clip_dir / "video.mp4"):
            o = cv2.warpPerspective(img, M, (W, H), flags=cv2.INTER_LINEAR)
            vw.write(np.zeros_like(o) if i in black else o)
    return out


@pytest.fixture(scope="module")
def shared_cache(tmp_path_factory) -> str:
    """One feature cache for the end-to-end tests (the input's features are computed once, as in use)."""
    return str(tmp_path_factory.mktemp("feature-cache"))


@pytest.fixture(scope="module")
def zoomed(clip_dir, tmp_path_factory) -> Path:
    return _warped(clip_dir, tmp_path_factory.mktemp("out") / "zoom.mp4", zoom(1 / 0.9))


def test_sift_recovers_a_known_zoom_and_caches_the_input(clip_dir, zoomed, tmp_path):
    cfg = FeatureConfig(eval_width=W, cache_dir=str(tmp_path / "cache"))
    r1 = evaluate_videos(clip_dir, zoomed, cfg)
    print({k: r1[k] for k in ("stability", "distortion", "cropping", "failed_pairs", "seconds")})
    assert r1["frames"] == {"input": N, "output": N, "paired": N}
    assert r1["failed_pairs"]["total"] == 0
    assert r1["cropping"]["mean"] == pytest.approx(0.9, abs=0.02)
    assert r1["cropping"]["min"] == pytest.approx(0.9, abs=0.03)
    assert r1["distortion"]["min"] == pytest.approx(1.0, abs=0.02)
    assert r1["distortion"]["mean"] == pytest.approx(1.0, abs=0.01)
    assert not r1["input_features_cached"]
    cp = cache_path(clip_dir / "video.mp4", cfg)
    assert cp.exists()
    # a second evaluation (another "method") on the same input reuses the input's features
    r2 = evaluate_videos(clip_dir, zoomed, cfg)
    assert r2["input_features_cached"]
    for k in ("stability", "distortion", "cropping"):
        assert r2[k] == r1[k]
    # the cache holds exactly what a fresh computation gives; a changed setting is another key
    fresh, hit = video_features(clip_dir / "video.mp4", cfg, use_cache=False)
    cached = VideoFeatures.load(cp)
    assert not hit and len(cached) == N
    np.testing.assert_array_equal(cached.offsets, fresh.offsets)
    np.testing.assert_array_equal(cached.desc, fresh.desc)
    assert cache_path(clip_dir / "video.mp4", FeatureConfig(eval_width=240, cache_dir=cfg.cache_dir)) != cp


def test_clips_cross_checked_against_the_independent_computation(clip_dir, zoomed, shared_cache):
    """On real SIFT homographies of two clips (the input against itself and against the zoomed copy), the
    reported numbers are the independent formulas applied to the same homographies."""
    cfg = FeatureConfig(eval_width=W, cache_dir=shared_cache)
    for out in (clip_dir / "video.mp4", zoomed):
        series = homography_series(clip_dir / "video.mp4", out, cfg)
        m = paper_metrics(series)
        H_io = [r.H for r in series["in_out"]]
        H_oo = [r.H for r in series["consecutive"]]
        assert all(h is not None for h in H_io + H_oo)
        t_ref, r_ref = _independent_stability(H_oo)
        assert m["stability"]["translation"] == pytest.approx(t_ref, rel=1e-9)
        assert m["stability"]["rotation"] == pytest.approx(r_ref, rel=1e-9)
        assert m["stability"]["min"] == pytest.approx(min(t_ref, r_ref), rel=1e-9)
        crops = [min(1.0, 1.0 / math.hypot(h[0, 0], h[0, 1])) for h in H_io]
        assert m["cropping"]["mean"] == pytest.approx(sum(crops) / len(crops), rel=1e-12)
        assert m["distortion"]["min"] == pytest.approx(min(_independent_distortion(h) for h in H_io), rel=1e-9)
        if out == zoomed:
            assert m["cropping"]["mean"] == pytest.approx(0.9, abs=0.02)
        else:  # the video against itself: identical frames, identity homographies
            assert m["cropping"]["mean"] == pytest.approx(1.0, abs=1e-3)
            assert m["distortion"]["min"] == pytest.approx(1.0, abs=1e-3)


def test_black_output_frame_is_a_counted_failure(clip_dir, tmp_path, shared_cache):
    out = _warped(clip_dir, tmp_path / "black.mp4", zoom(1 / 0.9), black={10})
    r = evaluate_videos(clip_dir, out, FeatureConfig(eval_width=W, cache_dir=shared_cache))
    f = r["failed_pairs"]
    assert f["input_output"]["frames"] == [10]
    assert f["consecutive"]["pairs"] == [9, 10]  # 9 -> 10 and 10 -> 11
    assert f["total"] == 3
    assert r["cropping"]["mean"] == pytest.approx(0.9, abs=0.02)  # the failed frame is excluded


def test_estimate_homography_failure_reasons():
    cfg = FeatureConfig()
    empty = (np.zeros((0, 2), np.float32), np.zeros((0, 128), np.uint8))
    assert estimate_homography(empty, empty, cfg).H is None
    rng = np.random.default_rng(0)
    a = (rng.uniform(0, 100, (50, 2)).astype(np.float32), rng.integers(0, 255, (50, 128)).astype(np.uint8))
    b = (rng.uniform(0, 100, (50, 2)).astype(np.float32), rng.integers(0, 255, (50, 128)).astype(np.uint8))
    r = estimate_homography(a, b, cfg)  # unrelated descriptors: the ratio test leaves < 10
    assert r.H is None and "good matches" in r.reason
    with pytest.raises(InputError, match="ratio"):
        FeatureConfig(ratio=1.5)


# -------------------------------------------------------------------------------------- ground truth
def _truth_path(clip_dir: Path):
    clip = Clip.load(clip_dir)
    gt = clip.gt()
    t = mid_row_time(clip.frame_times().t_start, H, clip.meta.readout)
    return clip, t, torch.as_tensor(gt.true_track().at(t)), torch.as_tensor(gt.intended_track().at(t))


def test_ground_truth_metrics(clip_dir, tmp_path):
    clip, t, q_true, q_int = _truth_path(clip_dir)
    rows = np.load(clip_dir / "gt" / "rows.npy").astype(np.float64)
    r_idx = np.linspace(0, H - 1, 9)
    q_rows = rows[:, np.round(r_idx).astype(int)]
    # the camera itself (the output shows what the input showed): 0 dB, the input's deviation
    p = save_virtual_path(tmp_path / "real.npz", t, q_true.numpy(), q_real=q_true.numpy())
    g = ground_truth_metrics(clip, load_virtual_path(p))
    assert g["input_jitter_deg_s"] > 10.0
    assert g["jitter_deg_s"] == pytest.approx(g["input_jitter_deg_s"], rel=1e-9)
    assert g["attenuation_db"] == pytest.approx(0.0, abs=1e-9)
    assert g["deviation_deg"] == pytest.approx(g["input_deviation_deg"], rel=1e-9)
    assert g["wobble_deg"] is None and any("q_rows" in n for n in g["notes"])
    assert g["input_wobble_deg"] > 0.0
    # halfway to the intended path: half the jitter (6.02 dB) and half the deviation
    half = quat_slerp(q_int, q_true, 0.5).numpy()
    g = ground_truth_metrics(clip, {"t": t, "q_virtual": half, "q_real": q_true.numpy()})
    assert g["attenuation_db"] == pytest.approx(20 * math.log10(2), abs=1e-6)
    assert g["deviation_deg"] == pytest.approx(g["input_deviation_deg"] / 2, rel=1e-6)
    # a method in another world frame (e.g. gyro from identity) with a known real camera: exact
    A = torch.tensor([0.9, 0.1, -0.3, 0.2], dtype=torch.float64)
    A = A / A.norm()
    from fwstab.geometry.quaternion import quat_mul

    g2 = ground_truth_metrics(
        clip,
        {
            "t": t,
            "q_virtual": quat_mul(A.expand_as(q_int), torch.as_tensor(half)).numpy(),
            "q_real": quat_mul(A.expand_as(q_true), q_true).numpy(),
        },
    )
    assert g2["attenuation_db"] == pytest.approx(g["attenuation_db"], abs=1e-6)
    assert g2["deviation_deg"] == pytest.approx(g["deviation_deg"], abs=1e-6)
    # without q_real: aligned by a constant rotation (noted); the intended path itself then has ~0 deviation
    g3 = ground_truth_metrics(clip, {"t": t, "q_virtual": quat_mul(A.expand_as(q_int), q_int).numpy()})
    assert g3["deviation_deg"] < 1e-6 and g3["jitter_deg_s"] < 1e-6 and g3["notes"]
    # rolling shutter: the warp used the true rows -> no wobble; only the centre row -> the input's wobble
    exact = {"t": t, "q_virtual": q_int.numpy(), "q_real": q_true.numpy(), "rows": r_idx, "q_rows": q_rows}
    assert ground_truth_metrics(clip, exact)["wobble_deg"] < 1e-6
    g_c = ground_truth_metrics(clip, {**exact, "q_rows": np.repeat(q_rows[:, 4:5], 9, axis=1)})
    assert g_c["wobble_deg"] == pytest.approx(g_c["input_wobble_deg"], rel=0.05)
    with pytest.raises(InputError, match="q_virtual"):
        save_virtual_path(tmp_path / "bad.npz", t, q_true.numpy()[:-1])


def test_evaluate_app_writes_json_and_table(clip_dir, zoomed, tmp_path, shared_cache, capsys):
    from fwstab.apps.evaluate import evaluate

    _, t, q_true, _ = _truth_path(clip_dir)
    out = tmp_path / "zoom.mp4"
    shutil.copy(zoomed, out)
    save_virtual_path(tmp_path / "zoom.path.npz", t, q_true.numpy(), q_real=q_true.numpy())
    out_json = tmp_path / "m.json"
    with initialize_config_module("fwstab.conf", version_base="1.3"):
        cfg = compose(
            "evaluate",
            overrides=[
                f"input={clip_dir}",
                f"output={out}",
                f"json={out_json}",
                f"features.eval_width={W}",
                f"features.cache_dir={shared_cache}",
            ],
        )
    res = evaluate(cfg)
    text = capsys.readouterr().out
    assert "stability" in text and "attenuation" in text and "wrote" in text
    on_disk = json.loads(out_json.read_text())
    assert on_disk["cropping"]["mean"] == pytest.approx(0.9, abs=0.02)
    assert on_disk["ground_truth"]["attenuation_db"] == pytest.approx(0.0, abs=1e-6)  # the path: found beside
    assert on_disk["path"].endswith("zoom.path.npz") and res["json"] == str(out_json)
    with initialize_config_module("fwstab.conf", version_base="1.3"):
        bad = compose("evaluate", overrides=[f"input={tmp_path / 'nope'}", f"output={zoomed}"])
    with pytest.raises(InputError, match="input not found"):
        evaluate(bad)


def test_the_input_scored_as_its_own_output_matches_its_own_scores(clip_dir, shared_cache):
    """The input's own stability and motion (printed beside the output's so the gain shows) are the output
    metrics of the input itself: evaluated against itself, the two columns agree exactly."""
    from fwstab.data import Clip

    video = Clip.load(clip_dir).video_path
    res = evaluate_videos(clip_dir, video, FeatureConfig(cache_dir=str(shared_cache)))
    own = res["input_scores"]
    assert own["stability"]["min"] == pytest.approx(res["stability"]["min"], abs=1e-12)
    assert own["motion_px"] == pytest.approx(res["motion_px"], abs=1e-9) and own["motion_px"] > 0.5
