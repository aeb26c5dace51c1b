"""``fwstab live method=model``: the online network frame by frame on a replay has the offline ``method=model``
path (every input final at L = 5; the provisional prior at L = 3 moves it a little), an offline network is
refused, the IMU's gaps are held as on the classical path, and the shipped online weights are causal."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from hydra import compose, initialize_config_module
from omegaconf import OmegaConf

from fwstab.apps.live import live
from fwstab.apps.stabilize import stabilize
from fwstab.errors import InputError
from fwstab.live.feed import replay_feed
from fwstab.live.model import ModelPath, network_lookahead, online_problem
from fwstab.live.run import LiveOptions, causal_stream, run_live
from fwstab.methods.model import Model
from fwstab.training.checkpoint import build_network, load_network

T = 12  # the test network's window: the clip's 90 frames hold several


def _angle_deg(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.degrees(2 * np.arccos(np.clip(np.abs(np.einsum("ij,ij->i", a, b)), 0.0, 1.0)))


@pytest.fixture(scope="module")
def online_ckpt(tmp_path_factory):
    """A small online-variant network with a non-zero head (a zeroed head would only reproduce its prior); its
    preparation without a sync and with deblocking (the live decoder's frames, the meta offset throughout)."""
    over = [
        "+variant=online",
        "model.dim=32",
        f"window.length={T}",
        "window.stride=6",
        "motion.prepare.working_width=160",
    ]
    over += ["motion.prepare.store_size=[32,56]", "motion.prepare.sync.enabled=false"]
    over += ["motion.prepare.skip_loop_filter=false"]
    with initialize_config_module("fwstab.conf", version_base="1.3"):
        cfg = OmegaConf.to_container(compose("train", overrides=over), resolve=True)
    torch.manual_seed(0)
    net = build_network(cfg["model"])
    with torch.no_grad():
        for p in net.head.out.lin.parameters():
            p.normal_(0.0, 0.3)
    path = tmp_path_factory.mktemp("online") / "online.ckpt"
    torch.save({"state_dict": {f"net.{k}": v for k, v in net.state_dict().items()}, "hyper_parameters": cfg}, path)
    return path


def _offline(clip, ckpt, out):
    over = [f"input={clip}", "method=model", f"method.checkpoint={ckpt}", "time_offset=0.0", "sync=meta"]
    over += ["repair=off", "path_plot=false", "warp/zoom=fixed", "warp.zoom.zoom=1.15", f"out={out}"]
    with initialize_config_module("fwstab.conf", version_base="1.3"):
        stabilize(compose("stabilize", overrides=over))
    return np.load(out.with_name(f"{out.stem}.path.npz"))


def test_a_replay_through_live_method_model_has_the_offline_model_path(live_clip, online_ckpt, tmp_path):
    """L = 5 (every input final): the offline ``fwstab stabilize method=model`` path to float rounding on every
    frame but the tail ``[n - 1 - T, n - 5)``, whose offline windows depend on where the clip ends (measured
    there: within a few degrees for this random head). The app's own run: ``fwstab live method=model``."""
    off = _offline(live_clip, online_ckpt, tmp_path / "offline.mp4")
    over = [f"source={live_clip}", "method=model", f"method.checkpoint={online_ckpt}", "path=plain"]
    over += ["model_lookahead=5", "time_offset=0.0", "zoom=1.15", f"out={tmp_path / 'live.mp4'}", "status=false"]
    with initialize_config_module("fwstab.conf", version_base="1.3"):
        res = live(compose("live", overrides=over))
    got = np.load(tmp_path / "live.path.npz")
    n = len(off["t"])
    assert res.stats.frames_out == n == 90 and res.stats.budget_s == pytest.approx(5 / 60 + 0.015)
    assert np.abs(got["t"] - off["t"]).max() < 1e-12 and _angle_deg(got["q_real"], off["q_real"]).max() < 1e-5
    err = _angle_deg(got["q_virtual"], off["q_virtual"])
    moved = _angle_deg(off["q_virtual"], off["q_real"])
    assert moved.mean() > 0.5  # the network's path is not the real camera's
    head, tail, last = err[: n - 1 - T], err[n - 1 - T : n - 5], err[n - 5 :]
    assert head.max() < 1e-4 and last.max() < 1e-4, (head.max(), last.max())
    assert 1e-3 < tail.max() < 5.0  # the windows that depend on the clip's end
    print(f"live L=5 vs offline: {head.max():.2e} deg before the tail, {tail.max():.3f} deg max in the tail")


def test_at_the_least_look_ahead_the_provisional_prior_moves_the_path_a_little(live_clip, online_ckpt, tmp_path):
    off = _offline(live_clip, online_ckpt, tmp_path / "offline.mp4")
    model = Model(str(online_ckpt))
    res = run_live(
        replay_feed(str(live_clip), None, time_offset=0.0),
        None,
        str(tmp_path / "l3.mp4"),
        LiveOptions(path="plain", zoom=1.15, status=False, model_lookahead=3),
        model=model,
    )
    assert res.stats.lookahead == 3 and res.stats.frames_out == 90
    err = _angle_deg(res.q_virtual, off["q_virtual"])[: 90 - 1 - T]
    assert 1e-4 < err.max() < 0.5, err.max()
    print(f"live L=3 vs offline: {err.mean():.4f} deg mean, {err.max():.4f} max (frames before the tail)")


def test_an_offline_network_or_an_impossible_look_ahead_is_refused_in_one_line(live_clip, online_ckpt, tmp_path):
    over = [f"source={live_clip}", "method=model", "method.checkpoint=src/fwstab/weights/full.ckpt"]
    with initialize_config_module("fwstab.conf", version_base="1.3"):
        with pytest.raises(InputError, match="an offline network") as e:
            live(compose("live", overrides=[*over, f"out={tmp_path / 'x.mp4'}"]))
        assert "\n" not in str(e.value) and "full.ckpt" in str(e.value)
        assert not (tmp_path / "x.mp4").exists()
    from fwstab.data.clip import Clip

    net, cfg = load_network(online_ckpt)
    assert online_problem(net) is None and network_lookahead(net) == 2
    camera = Clip.load(live_clip).camera
    for bad in (2, 6):
        with pytest.raises(InputError, match=r"model_lookahead must be in \[3, 5\]"):
            ModelPath(net, cfg, camera, 0.0, lookahead=bad)


def test_an_imu_gap_is_handled_on_the_model_path_as_on_the_classical_one(live_clip, online_ckpt, copy_clip, tmp_path):
    """The log loses 0.2 s in the middle of the clip: the model's live run crosses it as the classical one does
    (the gap counted once, the same frames held or bridged, the same real camera), every frame comes out, and the
    frames whose inputs all precede the gap are those of the run without it (bit for bit: causal), the others
    not."""
    from fwstab.data.clip import Clip, read_imu_csv

    imu = read_imu_csv(Clip.load(live_clip).imu_path)
    clips = {}
    for name, keep in (("gap", (imu.t < 0.6) | (imu.t > 0.8)), ("whole", imu.t < np.inf)):
        clips[name] = copy_clip(live_clip, name)
        rows = np.column_stack([imu.t[keep], imu.gyro[keep], imu.accel[keep]])
        np.savetxt(clips[name] / "imu.csv", rows, delimiter=",", header="t,gx,gy,gz,ax,ay,az", comments="")
    model = Model(str(online_ckpt))
    got = {}
    runs = (("classical", clips["gap"], None), ("model", clips["gap"], model), ("whole", clips["whole"], model))
    for name, src, m in runs:
        stream = causal_stream(0.25, 3) if m is None else None
        feed = replay_feed(str(src), None, time_offset=0.0)
        got[name] = run_live(feed, stream, str(tmp_path / f"{name}.mp4"), LiveOptions(status=False), model=m)
    c, g, w = got["classical"], got["model"], got["whole"]
    assert c.imu.gaps == g.imu.gaps == 1 and w.imu.gaps == 0 and c.held == g.held
    assert c.stats.frames_out == g.stats.frames_out == 90 and np.isfinite(g.q_virtual).all()
    assert np.abs(c.q_real - g.q_real).max() < 1e-12
    err = _angle_deg(g.q_virtual, w.q_virtual)
    before = int(np.searchsorted(g.t, 0.6)) - 5  # frames whose look-ahead (3 frames, one interval more) ends before
    assert before > 20 and np.abs(g.q_virtual - w.q_virtual)[:before].max() < 1e-12 and err[before + 6 :].max() > 1e-3


def test_the_shipped_online_weights_load_are_small_and_causal():
    """``online.ckpt`` is the online variant, weights only, by ``make train-online``; fed random inputs, an output
    at step ``t`` does not move when any input after step ``t + 2`` (its look-ahead) changes, and does when step
    ``t + 2``'s does."""
    from fwstab.weights import ONLINE_NAME, shipped_checkpoint

    path = shipped_checkpoint(ONLINE_NAME)
    assert path.stat().st_size < 8e6
    slim = torch.load(path, map_location="cpu", weights_only=True)
    assert set(slim) == {"state_dict", "hyper_parameters", "provenance"}
    assert slim["provenance"]["command"] == "make train-online" and slim["provenance"]["run"]["ablation"] == "online"
    side = OmegaConf.load(path.with_suffix(".yaml"))
    assert side.run.default_data.splits.train == 32 and side.run.steps_scale == 0.3 and side.commit
    net, cfg = load_network(path)
    assert online_problem(net) is None and network_lookahead(net) == 2 and net.prior == "causal" and net.bank == 4
    g = torch.Generator().manual_seed(1)
    n, (h, w) = 24, cfg["motion"]["prepare"]["store_size"]
    rv = lambda *s: torch.randn(*s, generator=g)  # noqa: E731
    flow, imu = rv(1, n, 2, h, w), rv(1, n, cfg["window"]["imu_samples"], 6)
    quats = lambda *s: torch.nn.functional.normalize(torch.tensor([1.0, 0, 0, 0]) + 0.05 * rv(*s, 4), dim=-1)  # noqa: E731
    r, prior, bank = quats(1, n), quats(1, n), quats(1, n, 4)
    with torch.no_grad():
        base = net(flow, imu, r, prior, bank)
        t = 10
        for k in (t + 3, n - 1):  # beyond the look-ahead: nothing at or before t moves
            for i, x in enumerate((flow, imu, r, prior, bank)):
                y = x.clone()
                y[:, k:] += 0.5 * rv(*y[:, k:].shape)
                args = [flow, imu, r, prior, bank]
                args[i] = y
                out = net(*args)
                assert torch.equal(out[:, : k - 2], base[:, : k - 2]), (k, i)
        moved = flow.clone()
        moved[:, t + 2] += 2.0
        assert (net(moved, imu, r, prior, bank)[:, t] - base[:, t]).abs().max() > 1e-6


def test_a_classical_live_run_imports_no_torch(live_clip, tmp_path):
    """``fwstab live`` with a classical path (its command line, Hydra and all) never loads torch: the model's live
    path (:mod:`fwstab.live.model`) is imported only for ``method=model``."""
    import subprocess
    import sys

    argv = ["fwstab", "live", f"source={live_clip}", f"out={tmp_path / 'o.mp4'}", "status=false"]
    argv += ["hydra.output_subdir=null", f"hydra.run.dir={tmp_path / 'hydra'}"]
    code = (
        "import atexit, runpy, sys\n"
        "atexit.register(lambda: print('TORCH', 'torch' in sys.modules))\n"
        f"sys.argv = {argv!r}\n"
        "runpy.run_module('fwstab', run_name='__main__')\n"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr[-2000:]
    assert (tmp_path / "o.mp4").exists() and "TORCH False" in r.stdout, r.stdout
