"""Hostile outputs and files: outputs that are inputs (paths, hard links, symlinks), output
folders holding the user's files, crafted checkpoints naming callables, corrupt checkpoints. Each case must
exit 2 with one ``error:`` line naming the file and change nothing on disk (``_harness.check_case``)."""

from __future__ import annotations

import os
import shutil
import stat
from pathlib import Path

import pytest
from _harness import Case, _bare, _ckpt_case, _set, _stab, _victim, check_case, registrar, run_app

from fwstab.weights import shipped_checkpoint

CASES: dict[str, Case] = {}
case = registrar(CASES)


# -------------------------------------------------------------------------------------------- outputs
@case("out_is_the_gcsv")
def _(ws):
    return "stabilize", [*_bare(ws)[:3], f"out={ws.gcsv}", "time_offset=0", "overwrite=true"], "gyro.gcsv"


@case("out_is_meta_yaml")
def _(ws):
    return "stabilize", [*_stab(ws)[:1], f"out={ws.clip / 'meta.yaml'}", "overwrite=true", "time_offset=0"], "meta.yaml"


@case("out_is_the_lens")
def _(ws):
    return "stabilize", [*_bare(ws)[:3], f"out={ws.lens}", "time_offset=0", "overwrite=true"], "lens.json"


# an out= that is an input under another name: a hard link or a symlink (to the video, to the IMU log)
for _name, _target, _link in [
    ("out_hard_link_to_video", "video.mp4", os.link),
    ("out_symlink_to_video", "video.mp4", lambda src, dst: Path(dst).symlink_to(src)),
    ("out_hard_link_to_imu_mp4_name", "imu.csv", os.link),
]:

    def _build(ws, name=_name, target=_target, link=_link):
        out = ws.root / "out" / f"{name}.mp4"
        link(ws.clip / target, out)
        return "stabilize", [*_stab(ws)[:1], f"out={out}", "overwrite=true", "time_offset=0"], out.name

    CASES[_name] = _build


@case("out_without_extension")
def _(ws):
    return "stabilize", [*_stab(ws)[:1], f"out={ws.root / 'out' / 'o'}", "time_offset=0"], "out/o"


@case("out_is_a_folder")
def _(ws):
    (ws.root / "out" / "d.mp4").mkdir()
    return "stabilize", [*_stab(ws)[:1], f"out={ws.root / 'out' / 'd.mp4'}", "overwrite=true"], "d.mp4"


@case("out_exists_no_overwrite")
def _(ws):
    ws.out.write_bytes(b"keep me")
    return "stabilize", _stab(ws), "o.mp4"


@case("out_in_read_only_folder")
def _(ws):
    ro = ws.root / "ro"
    ro.mkdir()
    ro.chmod(stat.S_IRUSR | stat.S_IXUSR)
    return "stabilize", [*_stab(ws)[:1], f"out={ro / 'o.mp4'}", "time_offset=0", "path_plot=false"], "ro"


@case("out_parent_is_a_file")
def _(ws):
    (ws.root / "out" / "afile").write_text("not a folder\n")
    return "stabilize", [*_stab(ws)[:1], f"out={ws.root / 'out' / 'afile' / 'o.mp4'}", "time_offset=0"], "afile"


# config values refused before anything slow (the sync; time_offset=0 skips it where a value is checked only when
# the path is planned): a kernel typo, an odd size, a key typo, a method typo, a method option that is not a number,
# out-of-range warp / sync / lock values
for _name, _extra, _mention in [
    ("warp_kernel_typo", "warp.kernel=nativ", "kernel"),
    ("output_size_odd", "output_size=[321,181]", "output_size"),
    ("config_typo", "methd=plain3d", "methd"),
    ("method_unknown", "method=gyrflow", "gyrflow"),
    ("lens_correction_out_of_range", "warp.lens_correction=2", "lens_correction"),
    ("lens_correction_not_a_number", "warp.lens_correction=abc", "lens_correction"),
    ("sync_pairs_too_few", "sync_pairs=5", "sync_pairs"),
    ("horizon_lock_out_of_range", "horizon_lock=1.5", "horizon_lock"),
    ("zoom_limit_not_an_integer", "warp.zoom.limit_iterations=2.5", "limit_iterations"),
    ("zoom_limit_out_of_range", "warp.zoom.limit_iterations=31", "limit_iterations"),
    ("max_zoom_not_a_number", "warp.zoom.max_zoom=abc", "max_zoom"),
    ("method_option_not_a_number", "method=plain3d method.time_constant=abc", "time_constant"),
    ("method_flag_not_a_bool", "method=gyroflow_default method.second_pass=abc", "second_pass"),
    ("lowpass_cutoff_not_positive", "method=lowpass method.cutoff_hz=0", "cutoff_hz"),
    ("lowpass_cutoff_above_nyquist", "method=lowpass method.cutoff_hz=40 time_offset=0", "cutoff_hz"),
]:

    def _build(ws, extra=_extra, mention=_mention):
        return "stabilize", [f"input={ws.clip}", f"out={ws.out}", *extra.split()], mention

    CASES[_name] = _build


# ---------------------------------------------------------------------------------------------- import
@case("import_into_the_folder_holding_the_video")
def _(ws):
    args = ["import_format=gcsv", f"imu={ws.gcsv}", f"video={ws.video}", f"lens={ws.lens}"]
    return "import", [*args, f"out={ws.video.parent}", "overwrite=true"], "bare"


@case("import_over_a_foreign_folder")
def _(ws):
    d = ws.root / "mine"
    d.mkdir()
    (d / "thesis.tex").write_text("years of work\n")
    args = ["import_format=gcsv", f"imu={ws.gcsv}", f"video={ws.video}", f"lens={ws.lens}"]
    return "import", [*args, f"out={d}", "overwrite=true"], "mine"


@case("import_over_the_dataset_root")
def _(ws):
    args = ["import_format=gcsv", f"imu={ws.gcsv}", f"video={ws.video}", f"lens={ws.lens}"]
    return "import", [*args, f"out={ws.ds}", "overwrite=true"], "ds"


@case("import_csv_random_bytes")
def _(ws):
    ws.csv.write_bytes(os.urandom(1000))
    args = ["import_format=csv", f"imu={ws.csv}", f"video={ws.video}", f"lens={ws.lens}"]
    return "import", [*args, f"out={ws.root / 'out' / 'clip'}"], "imu.csv"


@case("import_csv_wrong_column_count")
def _(ws):
    ws.csv.write_text("0,1,2\n0.01,1,2\n")
    args = ["import_format=csv", f"imu={ws.csv}", f"video={ws.video}", f"lens={ws.lens}"]
    return "import", [*args, f"out={ws.root / 'out' / 'clip'}"], "imu.csv"


# --------------------------------------------------------------------------------------- checkpoints
CASES["ckpt_builtins_open"] = _ckpt_case(
    lambda ws: _set("model.head", {"_target_": "builtins.open", "file": _victim(ws), "mode": "w"})
)
CASES["ckpt_numpy_savetxt"] = _ckpt_case(
    lambda ws: _set("model.flow_encoder", {"_target_": "numpy.savetxt", "fname": str(ws.root / "evil.txt"), "X": [1]})
)
CASES["ckpt_os_system"] = _ckpt_case(
    lambda ws: _set("model.imu_encoder", {"_target_": "os.system", "command": f"touch {ws.root / 'pwned'}"})
)
CASES["ckpt_subprocess_popen"] = _ckpt_case(
    lambda ws: _set("model.fusion", {"_target_": "subprocess.Popen", "args": ["touch", str(ws.root / "pwned")]})
)
CASES["ckpt_importlib"] = _ckpt_case(
    lambda ws: _set("motion.flow", {"_target_": "importlib.import_module", "name": "antigravity"})
)
CASES["ckpt_project_function_not_class"] = _ckpt_case(
    lambda ws: _set("model.head", {"_target_": "fwstab.models.heads.torch.save", "_partial_": True})
)
CASES["ckpt_nested_target"] = _ckpt_case(
    lambda ws: _set("model.flow_encoder.dim", {"_target_": "builtins.open", "file": _victim(ws), "mode": "w"})
)
CASES["ckpt_args_trick"] = _ckpt_case(lambda ws: _set("model.flow_encoder._args_", [_victim(ws), "w"]))
CASES["ckpt_partial_trick"] = _ckpt_case(lambda ws: _set("model.imu_encoder._partial_", True))
CASES["ckpt_recursive_convert"] = _ckpt_case(lambda ws: _set("motion.foreground._convert_", "all"))
CASES["ckpt_interpolation"] = _ckpt_case(lambda ws: _set("model.head.hidden", "${oc.env:HOME}"))
CASES["ckpt_unknown_argument"] = _ckpt_case(lambda ws: _set("model.head.hiden", 3))
CASES["ckpt_model_not_a_mapping"] = _ckpt_case(lambda ws: _set("model", "fwstab.models.network.StabNet"))


@case("ckpt_random_bytes")
def _(ws):
    p = ws.root / "bare" / "junk.ckpt"
    p.write_bytes(os.urandom(5000))
    return "stabilize", _stab(ws, "method=model", f"method.checkpoint={p}"), "junk.ckpt"


@case("train_resume_from_truncated_checkpoint")
def _(ws):
    p = ws.root / "bare" / "last.ckpt"
    p.write_bytes(shipped_checkpoint().read_bytes()[:50000])
    return "train", [f"data={ws.ds}", f"ckpt_path={p}", f"+out_dir={ws.root / 'run'}"], "last.ckpt"


@case("export_weights_onto_its_checkpoint")
def _(ws):
    p = ws.root / "bare" / "w.ckpt"
    shutil.copy2(shipped_checkpoint(), p)
    return "export_weights", [f"ckpt={p}", f"out={p}"], "w.ckpt"


# -------------------------------------------------------------------------------------------- evaluate
@case("evaluate_json_onto_the_input")
def _(ws):
    v = ws.root / "out" / "stab.mp4"
    shutil.copy2(ws.clip / "video.mp4", v)
    return "evaluate", [f"input={ws.clip}", f"output={v}", f"json={ws.clip / 'meta.yaml'}"], "meta.yaml"


@case("evaluate_output_corrupt")
def _(ws):
    v = ws.root / "out" / "stab.mp4"
    v.write_bytes(os.urandom(4000))
    return "evaluate", [f"input={ws.clip}", f"output={v}"], "stab.mp4"


@case("sync_meta_random_bytes")
def _(ws):
    (ws.clip / "meta.yaml").write_bytes(os.urandom(300))
    return "sync", [f"clip={ws.clip}", f"plot={ws.root / 'out' / 's.png'}"], "meta.yaml"


@pytest.mark.parametrize("name", sorted(CASES))
def test_hostile_output_is_refused_and_changes_nothing(name, ws, capsys, monkeypatch):
    check_case(CASES[name], name, ws, capsys, monkeypatch)


def test_the_suite_is_large_enough():
    from test_hostile_inputs import CASES as INPUT_CASES

    assert len(CASES) + len(INPUT_CASES) >= 40, (len(CASES), len(INPUT_CASES))


def test_good_inputs_still_run(ws, capsys):
    """The baseline the cases damage works: each app exits 0 on the undamaged workspace."""
    code, err = run_app("stabilize", _stab(ws, "method=plain3d"), capsys)
    assert code == 0, err
    bare = [*_bare(ws)[:3], f"out={ws.root / 'out' / 'b.mp4'}", "time_offset=0", "method=plain3d"]
    code, err = run_app("stabilize", bare, capsys)
    assert code == 0, err
    assert (ws.out.stat().st_size > 1000) and (ws.root / "out" / "b.mp4").stat().st_size > 1000
