"""Many flights in one command (``input=<folder | glob> out=<folder>``): which inputs a batch takes and how each
video finds its log, the summary rows (a broken flight is a failed row with its one-line error, the others go
on, the exit status says so), the same over ``hydra/launcher=joblib``, a glob, a folder of clip folders, and
Ctrl-C leaving no partial output."""

from __future__ import annotations

import hashlib
import json
import shutil
import subprocess
import sys
from pathlib import Path

import av
import pytest
import yaml

from fwstab.apps.hydra_app import compose_config
from fwstab.apps.stabilize import launch_plan, stabilize
from fwstab.data.clip import read_imu_csv
from fwstab.errors import InputError
from fwstab.io.gcsv import write_gcsv
from fwstab.methods import build_method
from fwstab.stabilize.batch import (
    STATE_DIR,
    Batch,
    batch_kind,
    discover,
    glob_root,
    logs_beside,
    output_names,
    plan_batch,
    stabilize_flight,
)
from fwstab.stabilize.options import StabilizeOptions
from fwstab.stabilize.summary import FlightRow, read_summary
from fwstab.synth.generate import ClipSpec, VideoConfig

W, H, FPS, N = 320, 180, 30.0, 30


@pytest.fixture(scope="module")
def clip(synthetic_clip) -> Path:
    return synthetic_clip(ClipSpec("open_space", 5, VideoConfig(width=W, height=H, fps=FPS, duration_s=N / FPS)))


@pytest.fixture(scope="module")
def true_offset_ms(clip) -> float:
    return 1e3 * float(yaml.safe_load((clip / "gt" / "info.yaml").read_text())["time_offset_s"])


@pytest.fixture
def lens(clip, tmp_path) -> Path:
    """The clip's camera as a Gyroflow lens profile, outside the flights' folder (``lens=`` for every video)."""
    m = yaml.safe_load((clip / "meta.yaml").read_text())["camera"]
    k = [[m["fx"], 0, m["cx"]], [0, m["fy"], m["cy"]], [0, 0, 1]]
    p = tmp_path / "lens.json"
    p.write_text(
        json.dumps(
            {
                "calib_dimension": {"w": m["width"], "h": m["height"]},
                "fisheye_params": {"camera_matrix": k, "distortion_coeffs": list(m["dist"])},
                "distortion_model": "opencv_fisheye",
                "frame_readout_time": float(m.get("readout", 0.0) or 0.0) * 1e3,
            }
        )
    )
    return p


def _flight(clip: Path, folder: Path, stem: str, log: bool = True, broken: bool = False) -> Path:
    """``<folder>/<stem>.mp4`` (the clip's video; ``broken``: its first half only) with ``<stem>.gcsv`` (the
    clip's IMU, camera axes) beside it unless ``log`` is False."""
    folder.mkdir(parents=True, exist_ok=True)
    video = folder / f"{stem}.mp4"
    data = (clip / "video.mp4").read_bytes()
    video.write_bytes(data[: len(data) // 2] if broken else data)
    if log:
        write_gcsv(folder / f"{stem}.gcsv", read_imu_csv(clip / "imu.csv"), "XYZ", gscale=1e-4, ascale=1e-3)
    return video


def _digest(folder: Path) -> dict[str, str]:
    return {
        str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest() for p in folder.rglob("*") if p.is_file()
    }


def _frames(path: Path) -> int:
    with av.open(str(path)) as c:
        return sum(1 for _ in c.decode(video=0))


def _cli(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "fwstab", "stabilize", *args], capture_output=True, text=True, cwd=cwd, timeout=300
    )


def _rows(out: Path) -> dict[str, dict]:
    return {Path(r["input"]).name: r for r in read_summary(out / "summary.csv")}


# -- which inputs, which logs, which outputs (no stabilizing) ------------------------------------------------


def test_what_is_a_batch(clip, tmp_path):
    folder = tmp_path / "flights"
    video = _flight(clip, folder, "a")
    assert batch_kind(clip) is None  # a clip folder (meta.yaml): one input, as ever
    assert batch_kind(video) is None  # one video
    assert batch_kind(folder) == "folder"
    assert batch_kind(f"{folder}/*.mp4") == "glob"
    assert batch_kind(tmp_path / "absent") is None  # reported by the single-input rules ("input not found")


def test_discovery_and_log_pairing(clip, tmp_path):
    f = tmp_path / "flights"
    _flight(clip, f, "a")
    _flight(clip, f, "B", log=False)
    (f / "b.BBL").write_bytes(b"x")  # any case: B.mp4's log
    _flight(clip, f, "two")
    (f / "two.csv").write_text("t,gx,gy,gz\n")  # a second log
    (f / "._a.mp4").write_bytes(b"\0")  # macOS metadata: hidden, left out
    (f / "notes.txt").write_text("x")
    (f / "done.mp4").write_bytes(b"x")
    (f / "done.path.npz").write_bytes(b"x")  # an fwstab output: left out, and so is its side by side
    (f / "done.sbs.mp4").write_bytes(b"x")
    (f / "other").mkdir()  # a folder without meta.yaml: left out
    shutil.copytree(clip, f / "c1")  # a clip folder: in
    out = f / "stab"
    _flight(clip, out, "old")  # inside out=: left out
    found = discover(str(f), out)
    assert [(k, p.name) for k, p in found] == [
        ("video", "B.mp4"),
        ("video", "a.mp4"),
        ("clip", "c1"),
        ("video", "two.mp4"),
    ]
    assert [p.name for p in logs_beside(f / "B.mp4")] == ["b.BBL"]
    assert [p.name for p in logs_beside(f / "two.mp4")] == ["two.csv", "two.gcsv"]
    assert logs_beside(f / "c1") == []
    # a glob takes what it matches, videos and clip folders only
    assert [p.name for _, p in discover(f"{f}/*", out)] == ["B.mp4", "a.mp4", "c1", "two.mp4"]
    assert [p.name for _, p in discover(f"{f}/[ab].mp4", out)] == ["a.mp4"]
    # recursive: not what lies inside out=, a clip folder's video as its clip folder
    assert [(k, p.name) for k, p in discover(f"{f}/**/*.mp4", out)] == [
        ("video", "B.mp4"),
        ("video", "a.mp4"),
        ("clip", "c1"),
        ("video", "two.mp4"),
    ]
    # a dataset root: its clips, as listed
    ds = tmp_path / "ds"
    for cid in ("z", "y"):
        shutil.copytree(clip, ds / "clips" / cid)
    (ds / "dataset.yaml").write_text(yaml.safe_dump({"name": "ds", "clips": [{"id": "z"}, {"id": "y"}]}))
    assert [(k, p.name) for k, p in discover(str(ds), out)] == [("clip", "z"), ("clip", "y")]


def test_output_names_are_unique():
    paths = ["card1/GX01.MP4", "card2/GX01.MP4", "card3/gx01.mp4", "x/solo.mov", "y/solo"]
    found = [("clip" if p == "y/solo" else "video", Path(p)) for p in paths]
    assert output_names(found) == ["card1-GX01", "card2-GX01", "card3-gx01", "x-solo", "y-solo"]
    found = [("video", Path(p)) for p in ("a/f.mp4", "a/f.mov", "b/g.mp4")]
    assert output_names(found) == ["a-f", "a-f-2", "g"]
    assert glob_root("flights/*/x.mp4") == Path("flights") and glob_root("*.mp4") == Path(".")


def test_options_that_cannot_apply_to_every_flight_are_refused(clip, tmp_path, lens):
    f = tmp_path / "flights"
    _flight(clip, f, "a")
    with pytest.raises(InputError, match=r"imu= names one log.*drop imu="):
        plan_batch(str(f), tmp_path / "o", StabilizeOptions(imu=str(f / "a.gcsv")))
    with pytest.raises(InputError, match="out= is a folder"):
        plan_batch(str(f), tmp_path / "o.mp4", StabilizeOptions())
    for out in (f, tmp_path):  # outputs beside the inputs, or above them: refused
        with pytest.raises(InputError, match="output folder holds the batch's input"):
            plan_batch(str(f), out, StabilizeOptions())
        with pytest.raises(InputError, match="output folder holds the batch's input"):
            plan_batch(f"{f}/*.mp4", out, StabilizeOptions())
    with pytest.raises(InputError, match="out= is a folder"):
        plan_batch(str(f), lens, StabilizeOptions())  # out= an existing file
    with pytest.raises(InputError, match="no videos"):
        plan_batch(f"{f}/*.mkv", tmp_path / "o", StabilizeOptions())
    shutil.copytree(clip, f / "c1")
    with pytest.raises(InputError, match=r"lens= applies to bare videos.*clip folders"):
        plan_batch(str(f), tmp_path / "o", StabilizeOptions(lens=str(lens)))
    assert not (tmp_path / "o").exists()  # nothing written by a refused batch
    # a sweep on top of a batch is refused on the command line (one job per flight already)
    with pytest.raises(InputError, match=r"method: a batch .* cannot be swept"):
        launch_plan(["-m", f"input={f}", f"out={tmp_path / 'o'}", "method=plain3d,none"])
    assert launch_plan([f"input={clip}", f"out={tmp_path / 'o.mp4'}"]) is None  # one clip folder: as ever


def test_planned_failures_and_rows_without_a_result(clip, tmp_path):
    f, out = tmp_path / "flights", tmp_path / "o"
    _flight(clip, f, "a")
    _flight(clip, f, "b", broken=True)
    _flight(clip, f, "c")
    (f / "c.csv").write_text("t,gx,gy,gz\n")
    out.mkdir()
    (out / "a.mp4").write_bytes(b"earlier")
    batch = plan_batch(str(f), out, StabilizeOptions(), method="plain3d")
    a, b, c = batch.flights
    assert "output exists (pass overwrite=true" in a.error and "not a readable video" in b.error and c.error is None
    assert [x.name for x in batch.pending] == ["c"]
    # two logs beside a video: its row says which, without running it
    row = stabilize_flight(c, build_method({"_target_": "fwstab.smoothing.plain3d.Plain3D"}), StabilizeOptions())
    assert row.status == "failed" and "several logs beside it (c.csv, c.gcsv)" in row.error
    # c's job never recorded a row: failed (or interrupted), a and b as planned
    rows = Batch.load(out, batch.id).collect()
    assert [r.status for r in rows] == ["failed"] * 3 and rows[0].method == "plain3d"
    assert "ended without a result" in rows[2].error
    assert batch.collect(interrupted=True)[2].status == "interrupted"
    batch.record(2, FlightRow(c.input, status="ok", frames=7))
    assert batch.collect()[2].frames == 7
    # the launching process died: the same command with batch.id=<id> collects what finished
    again = [f"input={f}", f"out={out}", f"batch.id={batch.id}"]
    planned = launch_plan(again)
    assert planned is not None and planned[1] is False and planned[0].id == batch.id
    summary = stabilize(compose_config("stabilize", again))
    assert [r.status for r in summary.rows] == ["failed", "failed", "ok"] and summary.rows[2].frames == 7
    assert [r["status"] for r in read_summary(out / "summary.csv")] == ["failed", "failed", "ok"]
    assert not (out / STATE_DIR).exists() and (out / "a.mp4").read_bytes() == b"earlier"
    with pytest.raises(InputError, match="manifest cannot be read"):
        Batch.load(out, batch.id)
    assert plan_batch(str(f), out, StabilizeOptions(overwrite=True)).flights[0].error is None


# -- end to end -------------------------------------------------------------------------------------------


def test_a_folder_of_flights_with_a_broken_one(clip, tmp_path, lens, true_offset_ms):
    """Sequentially (Hydra's basic launcher): the good flight's output and row, the broken one's error row,
    exit status 1, the inputs untouched."""
    f = tmp_path / "flights"
    _flight(clip, f, "good")
    _flight(clip, f, "bad", broken=True)  # truncated: the container cannot be read
    (f / "._good.mp4").write_bytes(b"\0")
    before = _digest(f)
    r = _cli(f"input={f}", "out=stab", f"lens={lens}", "path_plot=false", cwd=tmp_path)
    assert r.returncode == 1, r.stderr[-2000:]
    out = tmp_path / "stab"
    rows = _rows(out)
    assert set(rows) == {"good.mp4", "bad.mp4"}
    good, bad = rows["good.mp4"], rows["bad.mp4"]
    assert good["status"] == "ok" and good["frames"] == str(N) and good["method"] == "gyroflow_default"
    assert good["output"] == "stab/good.mp4" and good["log"] == f"{f}/good.gcsv" and good["error"] == ""
    assert 1.0 <= float(good["zoom_mean"]) <= float(good["zoom_max"]) < 1.2
    assert float(good["sync_offset_ms"]) == pytest.approx(true_offset_ms, abs=3.0)  # estimated by the sync
    assert float(good["sync_confidence"]) > 0.5 and int(good["notes"]) >= 1 and float(good["seconds"]) > 0
    assert bad["status"] == "failed" and "bad.mp4: not a readable video" in bad["error"] and "\n" not in bad["error"]
    assert _frames(out / "good.mp4") == N
    assert sorted(p.name for p in out.iterdir()) == ["good.mp4", "good.path.npz", "summary.csv", "summary.md"]
    md = (out / "summary.md").read_text()
    assert md.startswith("2 flights: 1 ok, 1 failed") and "| flights" not in md.splitlines()[0]
    assert "2 flights: 1 ok, 1 failed" in r.stdout and "failed: " in r.stdout and "Traceback" not in r.stderr
    assert _digest(f) == before


def _good_and_nolog(clip, tmp_path, lens, *launcher: str):
    """``fwstab stabilize`` over a folder of two flights, one without a log, through ``launcher``'s overrides
    (sweep folder ``sweep``, outputs in ``stab``)."""
    f = tmp_path / "flights"
    _flight(clip, f, "good")
    _flight(clip, f, "nolog", log=False)
    args = [f"input={f}", "out=stab", f"lens={lens}", "path_plot=false", "time_offset=0.1269"]
    return _cli(*args, *launcher, "hydra.sweep.dir=sweep", cwd=tmp_path)


def test_flights_over_the_joblib_launcher(clip, tmp_path, lens):
    """``hydra/launcher=joblib hydra.launcher.n_jobs=2``: one job per flight in two worker processes; a video
    without a log (nor motion data of its own) fails alone."""
    r = _good_and_nolog(clip, tmp_path, lens, "hydra/launcher=joblib", "hydra.launcher.n_jobs=2")
    assert r.returncode == 1, r.stderr[-2000:]
    assert "Joblib.Parallel(n_jobs=2" in r.stdout + r.stderr
    assert sorted(p.name for p in (tmp_path / "sweep").iterdir()) == ["0", "1", "multirun.yaml"]
    rows = _rows(tmp_path / "stab")
    good, nolog = rows["good.mp4"], rows["nolog.mp4"]
    assert good["status"] == "ok" and good["frames"] == str(N)
    assert good["sync_offset_ms"] == "+126.90" and good["sync_confidence"] == ""  # given, not estimated
    assert nolog["status"] == "failed" and "nolog.mp4: no log beside it (nolog.gcsv / .csv" in nolog["error"]
    assert _frames(tmp_path / "stab" / "good.mp4") == N
    assert not (tmp_path / "stab" / "nolog.mp4").exists()


@pytest.mark.slow
def test_flights_over_submitit(clip, tmp_path, lens):
    """Slurm's launcher code (submitit), here through its local executor (``hydra/launcher=submitit_local``): the
    jobs run in processes of their own, their output in submitit's logs, the rows collected after them."""
    pytest.importorskip("hydra_plugins.hydra_submitit_launcher")
    r = _good_and_nolog(clip, tmp_path, lens, "hydra/launcher=submitit_local")
    assert r.returncode == 1, r.stderr[-2000:]
    rows = _rows(tmp_path / "stab")
    assert rows["good.mp4"]["status"] == "ok" and rows["good.mp4"]["frames"] == str(N)
    assert "no log beside it" in rows["nolog.mp4"]["error"]
    assert list((tmp_path / "sweep" / ".submitit").glob("*/*_result.pkl"))
    assert _frames(tmp_path / "stab" / "good.mp4") == N


def test_a_glob_and_a_folder_of_clip_folders(clip, tmp_path, lens, capsys):
    """In-process (``stabilize(cfg)``): a glob picks its videos; a folder of clip folders, one without its
    IMU log."""
    f = tmp_path / "flights"
    _flight(clip, f, "a")
    _flight(clip, f, "b", broken=True)
    common = ["path_plot=false", "method=plain3d", "sync=meta"]
    cfg = compose_config("stabilize", [f"input={f}/a*.mp4", f"out={tmp_path / 'g'}", f"lens={lens}", *common])
    summary = stabilize(cfg)
    assert [(Path(r.input).name, r.status) for r in summary.rows] == [("a.mp4", "ok")]
    assert summary.rows[0].sync_offset_ms == 0.0 and summary.rows[0].method == "Plain3D"
    assert summary.csv == tmp_path / "g" / "summary.csv" and _frames(tmp_path / "g" / "a.mp4") == N
    clips = tmp_path / "clips"
    shutil.copytree(clip, clips / "c1")
    shutil.copytree(clip, clips / "c2")
    (clips / "c2" / "imu.csv").unlink()
    summary = stabilize(compose_config("stabilize", [f"input={clips}", f"out={tmp_path / 'c'}", *common]))
    c1, c2 = summary.rows
    assert (c1.status, c1.frames, c1.log, c1.output) == ("ok", N, "(clip folder)", str(tmp_path / "c" / "c1.mp4"))
    assert c2.status == "failed" and "imu.csv" in c2.error and "IMU log not found" in c2.error
    assert [r["status"] for r in read_summary(summary.csv)] == ["ok", "failed"]
    assert "2 flights: 1 ok, 1 failed" in capsys.readouterr().out


def test_ctrl_c_leaves_no_partial_flight(clip, tmp_path, lens, monkeypatch):
    """Ctrl-C (a KeyboardInterrupt in the main thread, as the terminal's) while the second flight draws its path
    plot, its video and side by side already encoded (staged, not yet in place): the first flight complete,
    nothing of the second, the third not started, the summary written with both interrupted."""
    import fwstab.smoothing.plots as plots

    real = plots.path_plot

    def plot(png, *args, **kw):
        if Path(png).name.startswith(".b.path.tmp-"):  # the run's staged plot
            staged = [p.name for p in Path(png).parent.iterdir() if p.name.startswith(".b.") and p.suffix == ".mp4"]
            assert len(staged) == 2 and not (Path(png).parent / "b.mp4").exists()  # the video and side by side
            raise KeyboardInterrupt
        return real(png, *args, **kw)

    monkeypatch.setattr(plots, "path_plot", plot)
    f, out = tmp_path / "flights", tmp_path / "stab"
    for stem in ("a", "b", "c"):
        _flight(clip, f, stem)
    args = [f"input={f}", f"out={out}", f"lens={lens}", "time_offset=0.1", "side_by_side=true"]
    with pytest.raises(KeyboardInterrupt):
        stabilize(compose_config("stabilize", args))
    rows = _rows(out)
    assert [rows[n]["status"] for n in ("a.mp4", "b.mp4", "c.mp4")] == ["ok", "interrupted", "interrupted"]
    assert _frames(out / "a.mp4") == N and (out / "a.sbs.mp4").is_file() and (out / "a.path.png").is_file()
    assert sorted(p.name for p in out.iterdir() if not p.name.startswith("a.")) == ["summary.csv", "summary.md"]
    assert (out / "summary.md").read_text().startswith("3 flights: 1 ok, 0 failed, 2 interrupted")


def test_batch_ids_stay_strings_on_the_command_line(monkeypatch):
    from hydra.core.override_parser.overrides_parser import OverridesParser

    from fwstab.stabilize import batch as batch_mod

    parse = OverridesParser.create().parse_overrides
    for digits in ("01234567", "1234e567", "12345678", "deadbeef"):  # numbers, an overflowing float, plain hex
        monkeypatch.setattr(batch_mod.secrets, "token_hex", lambda n, d=digits: d)
        made = batch_mod.new_batch_id()
        (ov,) = parse([f"batch.id={made}"])
        assert ov.value() == made and isinstance(ov.value(), str)
    (ov,) = parse(["batch.id=1234e567"])
    assert ov.value() == float("inf")  # what a bare hex id could become
