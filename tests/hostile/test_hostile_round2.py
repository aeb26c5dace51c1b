"""Hostile inputs, second round: encoder and warp options, YAML bombs, weights-only resumes, files that are not
what they are named, symbolic links that lead writes out of a dataset, a clip's video outside its folder. Each
case must exit 2 with one ``error:`` line naming the file and change nothing on disk (``_harness.check_case``);
below them, the cases where going on is right (a warning), concurrent runs on one output, a failure while the
outputs are written, and signals."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml
from _harness import Case, _bare, _stab, check_case, registrar, run_app

from _shared import ctrl_c_default
from fwstab.weights import shipped_checkpoint

CASES: dict[str, Case] = {}
case = registrar(CASES)


# ------------------------------------------------------------------------------- options checked up front
for _opt, _mention in [
    ("encoder.crf=-5", "encoder.crf"),
    ("encoder.crf=99", "encoder.crf"),
    ("encoder.preset=foo", "encoder.preset"),
    ("encoder.codec=nonexist", "encoder.codec"),
    ("warp.map_step=3", "warp.map_step"),
    ("warp.rows=0", "warp.rows"),
    ("warp.batch=0", "warp.batch"),
    ("side_by_side_scale=0", "side_by_side_scale"),
    ("queue_size=0", "queue_size"),
]:

    def _build(ws, opt=_opt, mention=_mention):
        return "stabilize", _stab(ws, opt, "side_by_side=true"), mention

    CASES[f"option_{_opt.split('=')[0].replace('.', '_')}_{_opt.split('=')[1].replace('-', 'm')}"] = _build


# --------------------------------------------------------------------------------------------- YAML
BOMB = "".join(
    f"{n}: &{n} [{', '.join([f'*{p}'] * 9) if p else ', '.join(['x'] * 9)}]\n"
    for n, p in zip("abcdefg", [None, *"abcdef"], strict=True)
)


@case("dataset_yaml_alias_bomb")
def _(ws):
    (ws.ds / "dataset.yaml").write_text(BOMB + "clips: [*g]\n")
    return "prepare", [f"data={ws.ds}"], "dataset.yaml"


@case("meta_yaml_alias_bomb")
def _(ws):
    meta = (ws.clip / "meta.yaml").read_text()
    (ws.clip / "meta.yaml").write_text(BOMB + meta)
    return "stabilize", _stab(ws), "meta.yaml"


@case("meta_yaml_nested_deep")
def _(ws):
    meta = yaml.safe_load((ws.clip / "meta.yaml").read_text())
    (ws.clip / "meta.yaml").write_text(yaml.safe_dump(meta) + "deep: " + "[" * 200 + "]" * 200 + "\n")
    return "stabilize", _stab(ws), "meta.yaml"


# ------------------------------------------------------------------------------ files that are not that
@case("train_resume_from_weights_only")
def _(ws):
    ck = shipped_checkpoint()
    return "train", [f"data={ws.ds}", f"ckpt_path={ck}", f"+out_dir={ws.root / 'run'}"], ck.name


@case("checkpoint_is_a_folder")
def _(ws):
    d = ws.root / "bare" / "ckdir"
    d.mkdir()
    return "stabilize", _stab(ws, "method=model", f"method.checkpoint={d}"), "ckdir: is a folder"


for _kind, _data in [("random", os.urandom(5000)), ("text", b"hello\n" * 100), ("empty", b"")]:

    def _build(ws, kind=_kind, data=_data):
        p = ws.root / "bare" / f"{kind}.mp4"
        p.write_bytes(data)
        return "stabilize", [f"input={p}", f"out={ws.out}"], f"{kind}.mp4: not a"  # not "no motion data"

    CASES[f"bare_video_{_kind}_bytes_without_imu"] = _build


@case("gcsv_readout_direction_without_readout")
def _(ws):
    lines = ws.gcsv.read_text().splitlines()
    at = next(i for i, ln in enumerate(lines) if ln.startswith("gscale"))
    ws.gcsv.write_text("\n".join([*lines[:at], "frame_readout_direction,1", *lines[at:]]) + "\n")
    return "stabilize", _bare(ws), "gyro.gcsv"


# ------------------------------------------------------------------------------------- symbolic links
@case("dataset_cache_links_outside")
def _(ws):
    outside = ws.root / "elsewhere"
    outside.mkdir()
    (ws.ds / "cache").symlink_to(outside)
    return "prepare", [f"data={ws.ds}"], "cache"


@case("sync_write_meta_through_a_linked_clip_folder")
def _(ws):
    real = ws.root / "elsewhere"
    (ws.ds / "clips" / "c0").rename(real)
    (ws.ds / "clips" / "c0").symlink_to(real)
    return "sync", [f"clip={ws.ds / 'clips' / 'c0'}", "write_meta=true", f"plot={ws.root / 'out' / 's.png'}"], "meta"


for _video, _label in [("../bare/video.mp4", "parent"), ("/etc/hostname", "absolute"), ("..", "dotdot")]:

    def _build(ws, video=_video):
        meta = yaml.safe_load((ws.clip / "meta.yaml").read_text())
        meta["video"] = video
        (ws.clip / "meta.yaml").write_text(yaml.safe_dump(meta))
        return "stabilize", _stab(ws), "meta.yaml"

    CASES[f"meta_video_{_label}"] = _build


@case("meta_video_is_a_link_out_of_the_clip")
def _(ws):
    (ws.clip / "video.mp4").rename(ws.root / "bare" / "moved.mp4")
    (ws.clip / "video.mp4").symlink_to(ws.root / "bare" / "moved.mp4")
    return "stabilize", _stab(ws), "meta.yaml"


# ----------------------------------------------------------------------- the time and axis model, checked
def _gcsv_variant(ws, name: str, old: str, new: str) -> Path:
    p = ws.root / "bare" / name
    p.write_text(ws.gcsv.read_text().replace(old, new))
    return p


@case("gcsv_gscale_tiny")
def _(ws):
    p = _gcsv_variant(ws, "tiny.gcsv", "gscale,0.0001", "gscale,1e-12")  # the gyro reads ~0
    return "stabilize", [f"input={ws.video}", f"imu={p}", f"lens={ws.lens}", f"out={ws.out}"], "tiny.gcsv: the gyro"


@case("gcsv_declares_impossible_orientation")
def _(ws):
    p = _gcsv_variant(ws, "turned.gcsv", "orientation,XYZ", "orientation,yXZ")  # the board turned about the axis
    return "stabilize", [f"input={ws.video}", f"imu={p}", f"lens={ws.lens}", f"out={ws.out}"], "turned.gcsv"


@case("gcsv_readout_1e9_ms")
def _(ws):
    p = _gcsv_variant(ws, "ro.gcsv", "gscale,0.0001", "gscale,0.0001\nframe_readout_time,1e9")
    return "stabilize", [f"input={ws.video}", f"imu={p}", f"lens={ws.lens}", f"out={ws.out}"], "ro.gcsv"


@case("gopro_file_cut_in_half_without_imu")
def _(ws):
    from _shared import SHARED

    karma = SHARED / "data" / "real" / "gopro-karma" / "karma.mp4"
    if not karma.exists():
        pytest.skip(f"{karma} is absent (the ../shared folder)")
    cut = ws.root / "bare" / "cut.mp4"
    data = karma.read_bytes()
    cut.write_bytes(data[: len(data) // 2])
    return "stabilize", [f"input={cut}", f"out={ws.out}"], "cut.mp4: not a readable video"


@pytest.mark.parametrize("name", sorted(CASES))
def test_hostile_input_round2_is_refused_and_changes_nothing(name, ws, capsys, monkeypatch):
    check_case(CASES[name], name, ws, capsys, monkeypatch)


# --------------------------------------------------------------------------- warnings, not refusals
def test_stream_path_with_a_method_that_cannot_stream_says_so(ws, capsys):
    code, err = run_app("stabilize", _stab(ws, "stream_path=true", "method=gyroflow_default"), capsys)
    assert code == 0 and ws.out.is_file()
    assert "warning: stream_path: GyroflowDefault with this zoom cannot be streamed" in err


# ------------------------------------------------------------------------------------ outputs as a set
def test_a_full_disk_while_the_plot_is_written_leaves_no_output(ws, capsys, monkeypatch):
    import fwstab.smoothing.plots as plots

    def full(*a, **k):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(plots, "path_plot", full)
    args = [a for a in _stab(ws) if a != "path_plot=false"]
    code, err = run_app("stabilize", args, capsys)
    lines = [ln for ln in err.splitlines() if ln.startswith("error:")]
    assert code == 2 and lines == ["error: No space left on device"], err
    assert os.listdir(ws.root / "out") == []  # neither the video nor a temporary


def _app_process(args: list[str], cwd: Path) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-m", "fwstab", "stabilize", *args],
        cwd=cwd,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=ctrl_c_default,
    )


def _wait_for(path: Path, timeout: float = 60.0) -> None:
    t0 = time.monotonic()
    while not path.exists():
        assert time.monotonic() - t0 < timeout, f"{path} never appeared"
        time.sleep(0.05)


@pytest.fixture(scope="module")
def long_clip(synthetic_clip) -> Path:
    from fwstab.synth.generate import ClipSpec, VideoConfig

    return synthetic_clip(ClipSpec("open_space", 9, VideoConfig(width=640, height=360, fps=30.0, duration_s=8.0)))


def test_a_second_run_on_the_same_output_is_refused_while_the_first_writes(ws, capsys):
    """Another process holds the output set's claim (as a running stabilize does): refused, naming it; once that
    process is gone, the claim is taken over and the run writes."""
    holder = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
    try:
        (ws.root / "out" / ".o.mp4.lock").write_text(str(holder.pid))
        code, err = run_app("stabilize", _stab(ws), capsys)
        assert code == 2 and err.strip().splitlines() == [
            f"error: {ws.out}: another fwstab run (process {holder.pid}) is writing this output now"
        ]
        assert sorted(os.listdir(ws.root / "out")) == [".o.mp4.lock"]
    finally:
        holder.kill()
        holder.wait()
    code, err = run_app("stabilize", _stab(ws), capsys)
    assert code == 0 and sorted(os.listdir(ws.root / "out")) == ["o.mp4", "o.path.npz"], err


SIGNALS = [(signal.SIGTERM, 143, "stopped by SIGTERM"), (signal.SIGINT, 130, "interrupted (Ctrl-C): stopped")]


@pytest.mark.parametrize(("sig", "code", "line"), SIGNALS)
def test_a_signal_ends_the_run_with_one_line_and_nothing_left(long_clip, tmp_path, sig, code, line):
    out = tmp_path / "o.mp4"
    args = [
        f"input={long_clip}",
        f"out={out}",
        "time_offset=0",
        "hydra.output_subdir=null",
        f"hydra.run.dir={tmp_path}",
    ]
    p = _app_process(args, tmp_path)
    _wait_for(tmp_path / ".o.mp4.lock")
    time.sleep(0.5)  # into the run (sync, path or transcode)
    p.send_signal(sig)
    _, err = p.communicate(timeout=120)
    assert p.returncode == code, err
    assert [ln for ln in err.splitlines() if ln.startswith("error:")] == [
        f"error: {line}; the outputs of this run were not written"
    ]
    assert "Traceback" not in err
    assert sorted(os.listdir(tmp_path)) == [], os.listdir(tmp_path)


# ------------------------------------------------------------------------- readers that used to crash
BLACKBOX_CSV = """"Product","Blackbox flight data recorder by Nicholas Sherlock"
"firmwareType","Cleanflight"
"Firmware revision","Betaflight 4.3.0"
"looptime","125"
"gyro_scale","0x3f800000"
"loopIteration","time","gyroADC[0]","gyroADC[1]","gyroADC[2]"
0,100000,1,2,3
1,100125,2,3,4
"""


def _vfr_mkv(ws) -> Path:
    """The workspace video re-muxed with two frames on one timestamp (a variable-frame-rate file)."""
    from fractions import Fraction

    import av

    dst = ws.root / "bare" / "vfr.mkv"
    with av.open(str(ws.video)) as inp, av.open(str(dst), "w") as out:
        st = out.add_stream("libx264", rate=30)
        vin = inp.streams.video[0]
        st.width, st.height, st.pix_fmt, st.time_base = vin.width, vin.height, "yuv420p", Fraction(1, 1000)
        for i, fr in enumerate(inp.decode(vin)):
            f = fr.reformat(format="yuv420p")
            f.pts, f.time_base = int((i if i != 5 else 4) * 1000 / 30), Fraction(1, 1000)
            for p in st.encode(f):
                out.mux(p)
        for p in st.encode():
            out.mux(p)
    return dst


def test_readers_that_used_to_crash_are_one_line(ws, capsys, monkeypatch):
    """A Betaflight CSV export with its header lines (a panic inside telemetry-parser, whose Rust backtrace must
    not reach the terminal) and a video whose frames share a timestamp."""
    bf, short = ws.root / "bare" / "flight.csv", ws.root / "bare" / "short.csv"
    bf.write_text(BLACKBOX_CSV)
    short.write_text(BLACKBOX_CSV.replace('"gyro_scale","0x3f800000"\n', ""))  # two samples: a log far too short
    vfr = _vfr_mkv(ws)
    for args, mention in [
        ([f"input={ws.video}", f"imu={bf}", f"lens={ws.lens}", f"out={ws.out}", "time_offset=0"], "flight.csv"),
        ([f"input={vfr}", f"imu={ws.gcsv}", f"lens={ws.lens}", f"out={ws.out}", "time_offset=0"], "share a timestamp"),
        ([f"input={ws.video}", f"imu={short}", f"lens={ws.lens}", f"out={ws.out}"], "short.csv"),
    ]:
        r = subprocess.run([sys.executable, "-m", "fwstab", "stabilize", *args], capture_output=True, text=True)
        assert r.returncode == 2 and "Traceback" not in r.stderr and "panicked" not in r.stderr, r.stderr[-2000:]
        lines = r.stderr.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("error:") and mention in lines[0], r.stderr
    assert not ws.out.exists()


def test_the_model_runs_on_a_bare_video_and_its_log(ws, capsys):
    """``method=model`` on a video + a log of any importable format (its preparation beside the output, gone
    after the run), not only on a clip folder."""
    for log in (ws.csv, ws.gcsv):
        out = ws.root / "out" / f"m-{log.suffix[1:]}.mp4"
        args = [f"input={ws.video}", f"imu={log}", f"lens={ws.lens}", f"out={out}", "method=model", "path_plot=false"]
        code, err = run_app("stabilize", args, capsys)
        assert code == 0 and out.stat().st_size > 1000, err
    assert sorted(os.listdir(ws.root / "out")) == ["m-csv.mp4", "m-csv.path.npz", "m-gcsv.mp4", "m-gcsv.path.npz"]
