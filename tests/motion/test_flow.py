"""Optical flow backends: conventions, accuracy against the true rotational flow, config, RAFT checkpoints."""

from __future__ import annotations

import json
import pickle

import cv2
import numpy as np
import pytest
import torch
from hydra.utils import instantiate
from omegaconf import OmegaConf

from _shared import REPO
from fwstab.data import Clip
from fwstab.errors import InputError
from fwstab.motion.flow import DISFlow, FarnebackFlow, FlowBackend, make_backend
from fwstab.motion.flow.raft import ARCHS, RAFT, RaftArch, RaftFlow, save_checkpoint
from fwstab.motion.rotational_flow import rotational_flow
from fwstab.synth.generate import ClipSpec, VideoConfig

CONF = REPO / "conf" / "motion" / "flow"

# A tiny RAFT for fast CPU tests (same structure as raft_small, fewer channels).
TINY = RaftArch(
    feature_layers=(8, 8, 8, 16, 16),
    feature_block="bottleneck",
    context_layers=(8, 8, 8, 16, 24),
    context_block="bottleneck",
    context_norm="batch",
    corr_levels=2,
    corr_radius=2,
    motion_corr_layers=(16,),
    motion_flow_layers=(8, 8),
    motion_out=18,
    hidden=16,
    gru_kernels=((3, 3),),
    flow_head_hidden=16,
    mask_predictor=True,
    mask_hidden=16,
)


@pytest.fixture(scope="module")
def clip(synthetic_clip) -> Clip:
    """320x180 60 fps, 0.5 s, no moving objects: the true flow is the rotational flow of gt/rows.npy.
    (Median inter-frame motion ~7 px: enough for the backends to be told apart from zero flow.)"""
    return Clip.load(synthetic_clip(ClipSpec("open_space", 202, VideoConfig(320, 180, 60.0, 0.5))))


@pytest.fixture(scope="module")
def pairs(clip: Clip) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """Every other frame pair with its true flow: (frame i, frame i+1, rotational flow i -> i+1)."""
    frames = list(clip.frames(fmt="gray"))
    rows = np.load(clip.dir / "gt" / "rows.npy")
    threads = torch.get_num_threads()
    torch.set_num_threads(1)  # rotational_flow's small torch ops thrash with 2 threads on a busy 2-core box
    try:
        return [
            (frames[i], frames[i + 1], rotational_flow(clip.camera, rows[i], rows[i + 1]))
            for i in range(0, len(frames) - 1, 2)
        ]
    finally:
        torch.set_num_threads(threads)


def _median_epe(backend: FlowBackend, pairs) -> float:
    """Median over pairs of the per-pair median end-point error against the true flow."""
    return float(np.median([np.median(np.linalg.norm(backend.compute(a, b) - g, axis=0)) for a, b, g in pairs]))


def _texture(h: int = 120, w: int = 160, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    img = cv2.GaussianBlur(rng.random((h, w)).astype(np.float32), (0, 0), 1.5)
    img = (img - img.min()) / (img.max() - img.min())
    return (img * 255).astype(np.uint8)


def _shift(img: np.ndarray, dx: float, dy: float) -> np.ndarray:
    """``img`` moved by (+dx, +dy): content at (x, y) appears at (x + dx, y + dy)."""
    M = np.float32([[1, 0, dx], [0, 1, dy]])
    return cv2.warpAffine(img, M, img.shape[::-1], flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REFLECT)


# ------------------------------------------------------------------------------------------- conventions
@pytest.mark.parametrize("backend", [DISFlow("medium"), DISFlow("ultrafast"), FarnebackFlow()], ids=repr)
def test_sign_convention_prev_to_next(backend: FlowBackend):
    a = _texture()
    b = _shift(a, 3.0, -2.0)  # content moves right and up
    f = backend.compute(a, b)
    assert f.shape == (2, *a.shape) and f.dtype == np.float32
    inner = (slice(20, -20), slice(20, -20))
    assert np.median(f[0][inner]) == pytest.approx(3.0, abs=0.15)
    assert np.median(f[1][inner]) == pytest.approx(-2.0, abs=0.15)
    back = backend.backward(a, b)  # from b to a
    assert np.median(back[0][inner]) == pytest.approx(-3.0, abs=0.15)


def test_inputs_are_validated_and_converted():
    a = _texture()
    d = DISFlow("ultrafast")
    with pytest.raises(ValueError, match="uint8"):
        d.compute(a.astype(np.float32), a.astype(np.float32))
    with pytest.raises(ValueError, match="differ in size"):
        d.compute(a, a[:-1])
    bgr = cv2.cvtColor(a, cv2.COLOR_GRAY2BGR)
    wide = np.zeros((a.shape[0], a.shape[1] + 7), np.uint8)
    wide[:, : a.shape[1]] = a
    view = wide[:, : a.shape[1]]  # not C-contiguous (as PyAV's row-padded frames)
    assert not view.flags.c_contiguous
    assert np.allclose(d.compute(bgr, bgr), d.compute(view, view))


def test_unknown_preset_names_the_known_ones():
    with pytest.raises(ValueError, match=r"'turbo'.*ultrafast, fast, medium"):
        DISFlow("turbo")
    with pytest.raises(ValueError, match="patch_size"):
        DISFlow(patch_size=0)
    with pytest.raises(ValueError, match="unknown flow backend"):
        make_backend("pwc")


def test_cache_key_holds_everything_that_changes_the_output():
    keys = {p: DISFlow(p).cache_key() for p in ("ultrafast", "fast", "medium")}
    assert len({json.dumps(k, sort_keys=True) for k in keys.values()}) == 3
    k = keys["medium"]
    assert k["backend"] == "dis" and k["version"] >= 1 and k["opencv"] == cv2.__version__
    # effective values: the preset spelled out gives the same key; an override changes it
    spelled = DISFlow("ultrafast", **{n: v for n, v in k["params"].items()})
    assert spelled.cache_key() == k
    assert DISFlow(finest_scale=0).cache_key() != k
    assert DISFlow(finest_scale=0).cache_key()["params"]["finest_scale"] == 0
    fb = FarnebackFlow().cache_key()
    assert fb["backend"] == "farneback" and FarnebackFlow(winsize=21).cache_key() != fb
    json.dumps(fb)


def test_dis_survives_pickling():  # joblib workers receive the backend pickled
    d = DISFlow("fast", patch_stride=3)
    d2 = pickle.loads(pickle.dumps(d))
    a = _texture()
    b = _shift(a, 1.0, 0.0)
    assert d2.cache_key() == d.cache_key()
    assert np.array_equal(d2.compute(a, b), d.compute(a, b))


# ------------------------------------------------------------------------------------------- accuracy
# Measured on this clip (median over 15 pairs of the per-pair median EPE, px; true motion ~7 px median):
# DIS medium 0.20, fast 0.30, ultrafast 0.42, Farneback 0.32; zero flow would be ~7. The thresholds leave
# ~50 % headroom for encoder / OpenCV build differences while still separating the presets.
@pytest.mark.parametrize(
    ("backend", "limit"),
    [(DISFlow("medium"), 0.35), (DISFlow("fast"), 0.5), (DISFlow("ultrafast"), 0.6), (FarnebackFlow(), 0.6)],
    ids=repr,
)
def test_flow_matches_true_rotational_flow(backend: FlowBackend, limit: float, pairs):
    epe = _median_epe(backend, pairs)
    zero = float(np.median([np.median(np.linalg.norm(g, axis=0)) for _, _, g in pairs]))
    assert zero > 3.0  # the test has motion to measure
    assert epe < limit, f"{backend!r}: median EPE {epe:.3f} px"


def test_presets_order_by_accuracy(pairs):
    e = {p: _median_epe(DISFlow(p), pairs) for p in ("ultrafast", "medium")}
    assert e["medium"] < e["ultrafast"]


# ------------------------------------------------------------------------------------------- configs
@pytest.mark.parametrize("name", ["dis", "farneback"])
def test_configs_instantiate(name):
    backend = instantiate(OmegaConf.load(CONF / f"{name}.yaml"))
    assert isinstance(backend, FlowBackend) and backend.name == name
    assert backend.cache_key() == make_backend(name).cache_key()  # the yaml holds the defaults


def test_dis_fast_config_is_the_fast_preset():
    """``dis_fast`` (the network's preparation) is DIS with every parameter at the fast preset's value."""
    backend = instantiate(OmegaConf.load(CONF / "dis_fast.yaml"))
    assert backend.cache_key() == DISFlow("fast").cache_key() != DISFlow("medium").cache_key()


def test_raft_config_requires_a_checkpoint(tmp_path):
    cfg = OmegaConf.load(CONF / "raft.yaml")
    assert OmegaConf.is_missing(cfg, "checkpoint")
    p = save_checkpoint(RAFT(TINY), tmp_path / "tiny.pth")
    backend = instantiate(cfg, checkpoint=str(p))
    assert isinstance(backend, RaftFlow) and backend.variant == "custom"


# ------------------------------------------------------------------------------------------- RAFT
def _rand_pair(h: int, w: int) -> tuple[np.ndarray, np.ndarray]:
    a = _texture(h, w, seed=1)
    return a, _shift(a, 1.5, 0.5)


def test_raft_checkpoint_round_trip_on_odd_sizes(tmp_path):
    torch.manual_seed(0)
    model = RAFT(TINY).eval()
    p = save_checkpoint(model, tmp_path / "tiny.pth")
    backend = RaftFlow(p, iterations=3)
    assert backend.variant == "custom" and backend.model.arch == TINY
    for k, v in model.state_dict().items():
        assert torch.equal(backend.model.state_dict()[k], v), k
    a, b = _rand_pair(45, 61)  # not multiples of 8: padded and cropped back
    f = backend.compute(a, b)
    assert f.shape == (2, 45, 61) and f.dtype == np.float32 and np.isfinite(f).all()
    # the same model run by hand on the padded input gives the same flow (padding/normalisation as documented)
    with torch.inference_mode():
        t = [_pad(torch.from_numpy(x).float()[None, None] * (2 / 255) - 1) for x in (a, b)]
        ref = model(t[0].expand(1, 3, 48, 64), t[1].expand(1, 3, 48, 64), 3)[0, :, 1:46, 1:62].numpy()
    assert np.allclose(f, ref, atol=1e-5)
    key = backend.cache_key()
    assert key["backend"] == "raft" and len(key["params"]["checkpoint_sha256"]) == 64
    assert RaftFlow(p, iterations=4).cache_key() != key


def _pad(t: torch.Tensor) -> torch.Tensor:
    """45x61 -> 48x64 as the backend pads: split evenly (top 1, bottom 2; left 1, right 2), replicated."""
    return torch.nn.functional.pad(t, (1, 2, 1, 2), mode="replicate")


# Parameter names of torchvision.models.optical_flow.raft_large / raft_small (torchvision 0.28), and their
# published parameter counts (Raft_Large_Weights / Raft_Small_Weights meta "num_params").
TORCHVISION_KEYS = {
    "large": [
        "feature_encoder.convnormrelu.0.weight",
        "feature_encoder.layer1.0.convnormrelu1.0.weight",
        "feature_encoder.layer2.0.downsample.0.weight",
        "feature_encoder.conv.bias",
        "context_encoder.convnormrelu.1.running_mean",
        "context_encoder.layer3.1.convnormrelu2.1.num_batches_tracked",
        "update_block.motion_encoder.convcorr1.0.weight",
        "update_block.motion_encoder.convcorr2.0.weight",
        "update_block.motion_encoder.convflow1.0.weight",
        "update_block.motion_encoder.conv.0.bias",
        "update_block.recurrent_block.convgru1.convz.weight",
        "update_block.recurrent_block.convgru2.convq.bias",
        "update_block.flow_head.conv2.weight",
        "mask_predictor.convrelu.0.weight",
        "mask_predictor.conv.bias",
    ],
    "small": [
        "feature_encoder.layer1.0.convnormrelu3.0.weight",
        "context_encoder.layer2.0.downsample.0.bias",
        "update_block.motion_encoder.convcorr1.0.weight",
        "update_block.recurrent_block.convgru1.convr.weight",
        "update_block.flow_head.conv1.weight",
    ],
}
TORCHVISION_NUM_PARAMS = {"large": 5257536, "small": 990162}


@pytest.mark.parametrize("variant", ["large", "small"])
def test_raft_matches_torchvision_layout(variant):
    model = RAFT(ARCHS[variant])
    sd = model.state_dict()
    missing = [k for k in TORCHVISION_KEYS[variant] if k not in sd]
    assert not missing
    assert sum(p.numel() for p in model.parameters()) == TORCHVISION_NUM_PARAMS[variant]
    assert (variant == "large") == any(k.startswith("mask_predictor.") for k in sd)
    assert sd["update_block.motion_encoder.convcorr1.0.weight"].shape[1] == (324 if variant == "large" else 196)


def test_raft_loads_a_plain_torchvision_style_state_dict(tmp_path):
    torch.manual_seed(1)
    model = RAFT(ARCHS["small"]).eval()
    p = tmp_path / "raft_small.pth"
    torch.save(model.state_dict(), p)  # what `torch.save(torchvision_model.state_dict())` writes
    backend = RaftFlow(p, iterations=2)
    assert backend.variant == "small"
    q = tmp_path / "dp.pth"  # DataParallel prefixes are stripped
    torch.save({"module." + k: v for k, v in model.state_dict().items()}, q)
    assert RaftFlow(q, variant="small").variant == "small"
    a, b = _rand_pair(128, 136)
    assert backend.compute(a, b).shape == (2, 128, 136)


def test_raft_missing_checkpoint_names_the_path(tmp_path):
    p = tmp_path / "nowhere" / "raft_large.pth"
    with pytest.raises(InputError, match="no RAFT checkpoint bundled") as err:
        RaftFlow(p)
    assert str(p) in str(err.value) and err.value.path == str(p)
    with pytest.raises(InputError, match="no RAFT checkpoint bundled"):
        RaftFlow(None)
    with pytest.raises(InputError, match="no RAFT checkpoint bundled"):
        make_backend("raft", checkpoint=None)


def test_raft_wrong_keys_are_listed(tmp_path):
    sd = RAFT(ARCHS["small"]).state_dict()
    sd["update_block.flow_head.conv9.weight"] = sd.pop("update_block.flow_head.conv2.weight")
    p = tmp_path / "bad.pth"
    torch.save(sd, p)
    with pytest.raises(InputError) as err:
        RaftFlow(p)
    msg = str(err.value)
    assert str(p) in msg and "update_block.flow_head.conv2.weight" in msg and "conv9" in msg
    assert "missing keys" in msg and "unexpected keys" in msg
    # a small checkpoint forced into the large architecture: many keys listed, counted
    with pytest.raises(InputError, match=r"RAFT-large.*in all"):
        RaftFlow(p, variant="large")
    # shapes that do not match
    sd = RAFT(ARCHS["small"]).state_dict()
    sd["update_block.flow_head.conv2.weight"] = torch.zeros(2, 7, 3, 3)
    torch.save(sd, p)
    with pytest.raises(InputError, match="wrong shapes"):
        RaftFlow(p)


def test_raft_refuses_non_checkpoints(tmp_path):
    p = tmp_path / "junk.pth"
    p.write_bytes(b"not a checkpoint")
    with pytest.raises(InputError, match="weights-only"):
        RaftFlow(p)
    with pytest.raises(ValueError, match="variant"):
        RaftFlow(save_checkpoint(RAFT(TINY), tmp_path / "t.pth"), variant="huge")
