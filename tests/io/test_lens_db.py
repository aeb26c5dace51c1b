"""The shipped lens database (fwstab.io.lens_db, issue 13): the index, the ranking, lens=auto's choice, the
default field of view, building an index from a Gyroflow-style tarball, and ``python -m fwstab.lens``."""

from __future__ import annotations

import io
import json
import math
import tarfile

import pytest

from fwstab.data.importers import CameraHint, resolve_lens
from fwstab.errors import InputError
from fwstab.io import lens_db


def test_index_is_the_whole_supported_database():
    doc = lens_db.load_index()
    assert len(doc["profiles"]) > 9000 and doc["licence"] == "CC0-1.0" and "886fc616" in doc["source"]
    assert lens_db.INDEX.stat().st_size < 1_000_000  # one compact file, not 9,810 JSONs
    e = doc["profiles"][0]
    assert {"file", "calib_dimension", "fisheye_params"} <= set(e)


def test_search_ranks_exact_size_first_and_keeps_the_aspect_ratio():
    found = lens_db.search("gopro hero 5 black", width=1920, height=1080, fps=59.94, limit=20)
    assert found and all("HERO5 Black" in m.label for m in found)
    assert (found[0].entry["calib_dimension"]["w"], found[0].entry["calib_dimension"]["h"]) == (1920, 1080)
    assert all(abs(m.entry["calib_dimension"]["w"] / m.entry["calib_dimension"]["h"] - 16 / 9) < 0.02 for m in found)
    assert not lens_db.says_stabilized(found[0].entry["file"])  # an EIS-off calibration wins the tie
    assert lens_db.search("hero5", brand="DJI") == []  # brand is the profile's brand
    assert lens_db.search("zzqx nonexistent") == []


@pytest.mark.parametrize(
    "text, on",
    [("NO-EIS", False), ("EIS-Y", True), ("eis off", False), ("HyperSmooth", True), ("no_eis", False), ("", False)],
)
def test_says_stabilized(text, on):
    assert lens_db.says_stabilized(text) is on


def test_auto_lens_uses_the_metadata_setting_and_refuses_unknown_cameras():
    prof, why = lens_db.auto_lens("GoPro", "HERO5 Black", 852, 480, 29.97, "Medium")
    assert prof is not None and "Medium" in why and "HERO5 Black" in why
    cam, ro, desc = resolve_lens("auto", (852, 480), CameraHint("GoPro", "HERO5 Black", 29.97, "Medium"))
    assert (cam.width, cam.height) == (852, 480) and desc.startswith("lens database") and ro == prof.readout
    assert cam.fx == pytest.approx(prof.camera.fx * 852 / prof.camera.width)
    assert lens_db.auto_lens("Acme", "X1", 1920, 1080)[0] is None
    cam, _, desc = resolve_lens("auto", (1280, 720), CameraHint("Acme", "X1"))
    assert desc.startswith("default 75 deg horizontal field of view")
    assert math.degrees(2 * math.atan(0.5 * 1280 / cam.fx)) == pytest.approx(75.0)


def test_a_database_profile_by_file_name():
    name = lens_db.search("gopro hero 5 black", width=1920, height=1080, limit=1)[0].entry["file"]
    cam, _, desc = resolve_lens(f"db:{name}", (1280, 720))
    assert cam.width == 1280 and name in desc
    with pytest.raises(InputError, match="no such profile"):
        resolve_lens("db:nope.json", (1280, 720))


def _tarball(path, profiles: dict[str, object]) -> None:
    with tarfile.open(path, "w:xz") as tar:
        for name, d in profiles.items():
            data = (d if isinstance(d, str) else json.dumps(d)).encode()
            info = tarfile.TarInfo(name)
            info.size = len(data)
            tar.addfile(info, io.BytesIO(data))


def test_build_index_keeps_supported_profiles_only(tmp_path):
    good = {
        "camera_brand": "Acme",
        "camera_model": "Cam 1",
        "calib_dimension": {"w": 1920, "h": 1080},
        "fisheye_params": {
            "camera_matrix": [[900, 0, 960], [0, 900, 540], [0, 0, 1]],
            "distortion_coeffs": [0.1, 0, 0, 0],
        },
        "frame_readout_time": 12.5,
        "unused_big_field": list(range(100)),
    }
    bad_model = {**good, "distortion_model": "poly5"}
    _tarball(tmp_path / "db.tar.xz", {"Acme/a.json": good, "Acme/b.json": bad_model, "Acme/c.json": "{not json"})
    out = tmp_path / "idx.json.xz"
    stats = lens_db.build_index(tmp_path / "db.tar.xz", out, source="test")
    assert stats["read"] == 3 and stats["kept"] == 1 and sum(stats["skipped"].values()) == 2
    doc = lens_db.load_index(out)
    assert [e["file"] for e in doc["profiles"]] == ["Acme/a.json"] and "unused_big_field" not in doc["profiles"][0]
    m = lens_db.search("acme cam 1", index=out)[0]
    assert m.profile().readout == pytest.approx(0.0125) and m.profile().camera.fx == 900


def test_lens_app_lists_candidates(capsys):
    from fwstab.apps.hydra_app import compose_config
    from fwstab.apps.lens import lens

    found = lens(
        compose_config("lens", ["search=walksnail avatar", "width=1920", "height=1080", "limit=3", "show=true"])
    )
    out = capsys.readouterr().out
    assert len(found) == 3 and "lens=db:Walksnail/" in out and "best: " in out
