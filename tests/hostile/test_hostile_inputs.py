"""Hostile and malformed inputs: clip ids that are paths, damaged dataset / clip / log / lens /
video files, bad config values. Each case must exit 2 with one ``error:`` line naming the file and change
nothing on disk (``_harness.check_case``)."""

from __future__ import annotations

import os

import numpy as np
import pytest
import yaml
from _harness import Case, Ws, _bare, _imu_rows, _lens_json, _set_ids, _stab, check_case, registrar, run_app

CASES: dict[str, Case] = {}
case = registrar(CASES)


# ------------------------------------------------------------------------------------ dataset / clip ids
for _cid, _label in [
    ("/abs", "absolute"),
    ("../escape", "dotdot"),
    ("..", "parent"),
    (".", "dot"),
    ("a/b", "slash"),
    ("c0/../c0", "dotdot_inside"),
    ("", "empty"),
    ("c0\x00x", "nul"),
]:

    def _build(ws: Ws, cid=_cid, label=_label):
        if label == "absolute":
            cid = str(ws.ds / "clips" / "c0")  # the clip's own folder: prepare once replaced it with its cache
        _set_ids(ws, [cid])
        return "prepare", [f"data={ws.ds}"], "dataset.yaml"

    CASES[f"prepare_clip_id_{_label}"] = _build


@case("train_clip_id_absolute")
def _(ws):
    _set_ids(ws, [str(ws.ds / "clips" / "c0")])
    return "train", [f"data={ws.ds}", f"+out_dir={ws.root / 'run'}"], "dataset.yaml"


@case("clip_id_list")
def _(ws):
    _set_ids(ws, [["c0"]])
    return "prepare", [f"data={ws.ds}"], "dataset.yaml"


@case("clip_id_twice")
def _(ws):
    _set_ids(ws, ["c0", "c0"])
    return "prepare", [f"data={ws.ds}"], "dataset.yaml"


@case("dataset_yaml_random_bytes")
def _(ws):
    (ws.ds / "dataset.yaml").write_bytes(os.urandom(600))
    return "prepare", [f"data={ws.ds}"], "dataset.yaml"


@case("dataset_yaml_a_list")
def _(ws):
    (ws.ds / "dataset.yaml").write_text("- a\n- b\n")
    return "prepare", [f"data={ws.ds}"], "dataset.yaml"


@case("dataset_unknown_split")
def _(ws):
    (ws.ds / "dataset.yaml").write_text(yaml.safe_dump({"clips": [{"id": "c0", "split": "holdout"}]}))
    return "prepare", [f"data={ws.ds}"], "dataset.yaml"


@case("prepare_unknown_clip_selected")
def _(ws):
    return "prepare", [f"data={ws.ds}", "clips=[nope]"], "dataset.yaml"


# ------------------------------------------------------------------------------------------ clip files
@case("meta_yaml_random_bytes")
def _(ws):
    (ws.clip / "meta.yaml").write_bytes(os.urandom(500))
    return "stabilize", _stab(ws), "meta.yaml"


@case("meta_yaml_bad_yaml")
def _(ws):
    (ws.clip / "meta.yaml").write_text("camera: [unclosed\n")
    return "stabilize", _stab(ws), "meta.yaml"


@case("meta_unknown_orientation")
def _(ws):
    m = yaml.safe_load((ws.clip / "meta.yaml").read_text())
    m["imu_orientation"] = "QQQ"
    (ws.clip / "meta.yaml").write_text(yaml.safe_dump(m))
    return "stabilize", _stab(ws), "meta.yaml"


@case("meta_negative_fx")
def _(ws):
    m = yaml.safe_load((ws.clip / "meta.yaml").read_text())
    m["camera"]["fx"] = -5
    (ws.clip / "meta.yaml").write_text(yaml.safe_dump(m))
    return "stabilize", _stab(ws), "meta.yaml"


@case("imu_csv_random_bytes")
def _(ws):
    (ws.clip / "imu.csv").write_bytes(os.urandom(2000))
    return "stabilize", _stab(ws), "imu.csv"


@case("imu_csv_nan")
def _(ws):
    _imu_rows(ws, lambda d: (d.__setitem__((5, 2), np.nan), d)[1])
    return "stabilize", _stab(ws), "imu.csv"


@case("imu_csv_times_1e300")
def _(ws):
    _imu_rows(ws, lambda d: np.concatenate([d[:, :1], d[:, 1:] * 1e300], axis=1))
    return "stabilize", _stab(ws), "imu.csv"


@case("imu_csv_gyro_200_rad_s")
def _(ws):
    _imu_rows(ws, lambda d: (d.__setitem__((10, 1), 200.0), d)[1])
    return "stabilize", _stab(ws), "imu.csv"


@case("imu_csv_not_monotonic")
def _(ws):
    _imu_rows(ws, lambda d: d[[*range(10), 11, 10, *range(12, len(d))]])
    return "stabilize", _stab(ws), "imu.csv"


@case("imu_csv_time_in_ms")
def _(ws):
    _imu_rows(ws, lambda d: np.concatenate([d[:, :1] * 1e3, d[:, 1:]], axis=1))
    return "stabilize", _stab(ws), "imu.csv"


@case("imu_csv_wrong_columns")
def _(ws):
    (ws.clip / "imu.csv").write_text("t,gx,gy\n0,1,2\n0.01,1,2\n")
    return "stabilize", _stab(ws), "imu.csv"


@case("imu_csv_header_only")
def _(ws):
    (ws.clip / "imu.csv").write_text("t,gx,gy,gz\n")
    return "stabilize", _stab(ws), "imu.csv"


@case("imu_csv_shorter_than_video")
def _(ws):
    _imu_rows(ws, lambda d: d[d[:, 0] < 0.2])
    return "stabilize", _stab(ws), "imu.csv"


@case("video_truncated")
def _(ws):
    v = ws.clip / "video.mp4"
    v.write_bytes(v.read_bytes()[:3000])
    return "stabilize", _stab(ws), "video.mp4"


@case("video_random_bytes")
def _(ws):
    (ws.clip / "video.mp4").write_bytes(os.urandom(20000))
    return "stabilize", _stab(ws), "video.mp4"


@case("video_missing")
def _(ws):
    (ws.clip / "video.mp4").unlink()
    return "stabilize", _stab(ws), "video.mp4"


@case("input_missing")
def _(ws):
    return "stabilize", [f"input={ws.root / 'nothing.mp4'}", f"out={ws.out}"], "nothing.mp4"


# ----------------------------------------------------------------------------------- bare video inputs
@case("gcsv_without_tscale")
def _(ws):
    ws.gcsv.write_text("".join(ln for ln in ws.gcsv.read_text().splitlines(True) if not ln.startswith("tscale")))
    return "stabilize", _bare(ws), "gyro.gcsv"


@case("gcsv_random_bytes")
def _(ws):
    ws.gcsv.write_bytes(os.urandom(3000))
    return "stabilize", _bare(ws), "gyro.gcsv"


@case("gcsv_bad_scale")
def _(ws):
    ws.gcsv.write_text(ws.gcsv.read_text().replace("gscale,", "gscale,-"))
    return "stabilize", _bare(ws), "gyro.gcsv"


@case("imu_log_missing")
def _(ws):
    return "stabilize", [*_bare(ws)[:1], f"imu={ws.root / 'none.gcsv'}", *_bare(ws)[2:]], "none.gcsv"


@case("lens_random_bytes")
def _(ws):
    ws.lens.write_bytes(os.urandom(400))
    return "stabilize", _bare(ws), "lens.json"


@case("lens_no_dimension")
def _(ws):
    ws.lens.write_text('{"fisheye_params": {}}')
    return "stabilize", _bare(ws), "lens.json"


@case("lens_other_size")
def _(ws):
    import json

    d = _lens_json(ws.clip)
    d["calib_dimension"] = {"w": 1000, "h": 1000}
    ws.lens.write_text(json.dumps(d))
    return "stabilize", _bare(ws), "lens.json"


@case("orientation_unknown")
def _(ws):
    return "stabilize", _bare(ws, "orientation=XYQ"), "XYQ"


@case("csv_imu_random_bytes_bare")
def _(ws):
    ws.csv.write_bytes(os.urandom(1000))
    return "stabilize", [*_bare(ws)[:1], f"imu={ws.csv}", *_bare(ws)[2:]], "imu.csv"


@pytest.mark.parametrize("name", sorted(CASES))
def test_hostile_input_is_refused_and_changes_nothing(name, ws, capsys, monkeypatch):
    check_case(CASES[name], name, ws, capsys, monkeypatch)


def test_row_errors_do_not_leak_numpy_hints(ws, capsys):
    (ws.clip / "imu.csv").write_text("t,gx,gy,gz\n0,1,2,3\n0.01,1,2\n")
    code, err = run_app("stabilize", _stab(ws), capsys)
    assert code == 2 and "columns changed from 4 to 3 at row 2" in err and "usecols" not in err, err
