"""The shipped lens database (fwstab.io.lens_db): the index, the free-text ranking, lens=auto's choice (exact
model, the file's lens setting and stabilization, a centred principal point, deterministic ties; a warning or
a refusal where no profile fits), building an index from a Gyroflow-style tarball, and ``fwstab lens``."""

from __future__ import annotations

import io
import json
import math
import tarfile

import pytest

from fwstab.data.importers import CameraHint, resolve_lens
from fwstab.data.importers.lens import lens_note
from fwstab.errors import InputError
from fwstab.io import lens_auto, lens_db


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
    "text, state",
    [
        ("NO-EIS", "off"),
        ("EIS-Y", "on"),
        ("eis off", "off"),
        ("OFF EIS", "off"),
        ("EIS-NO", "off"),
        ("noEIS", "off"),
        ("EIS-N", "off"),
        ("HyperSmooth", "on"),
        ("HS Boost", "on"),
        ("HS EIS", "on"),
        ("Stab ON", "on"),
        ("POCO_f3 stab off", "off"),
        ("wide mode no EIS", "off"),
        ("GoPro_HERO5 Black_Medium_EIS-Y_2.7k", "on"),
        ("no_eis", "off"),
        ("Wide 60 fps", None),
        ("", None),
    ],
)
def test_eis_state_of_a_profile(text, state):
    assert lens_db.eis_state(text) == state
    assert lens_db.says_stabilized(text) is (state == "on")


def test_file_eis_state():
    assert [lens_db.file_eis_state(v) for v in ("off", "N", "N/A", "Y", "HS Boost", None, "")] == [
        "off",
        "off",
        "off",
        "on",
        "on",
        None,
        None,
    ]


def _entry(model, lens=None, setting=None, note=None, w=1920, h=1080, fps=30.0, fx=900.0, dx=0.0, dy=0.0, **kw):
    d = {
        "camera_brand": kw.pop("brand", "Acme"),
        "camera_model": model,
        "calib_dimension": {"w": w, "h": h},
        "fps": fps,
        "fisheye_params": {
            "camera_matrix": [[fx, 0, w / 2 - 0.5 + dx * w], [0, fx, h / 2 - 0.5 + dy * h], [0, 0, 1]],
            "distortion_coeffs": [0.05, 0.01, 0, 0],
        },
        **kw,
    }
    for k, v in (("lens_model", lens), ("camera_setting", setting), ("note", note)):
        if v is not None:
            d[k] = v
    return d


@pytest.fixture(scope="module")
def small_index(tmp_path_factory):
    """An index of constructed profiles: Acme Cam 1 in several settings (Acme: wide-angle, 123 deg), Acme Cam 1
    Plus (a model whose name contains Cam 1's), and Phono P1 (a 73 deg phone)."""
    tmp = tmp_path_factory.mktemp("lensdb")
    profiles = {
        "Acme/cam1_wide_noeis.json": _entry("Cam 1", "Wide", note="NO-EIS"),
        "Acme/cam1_wide_eis.json": _entry("Cam 1", "Wide", note="EIS-Y", fx=1100.0),
        "Acme/cam1_medium.json": _entry("Cam 1", "Medium", fx=1200.0),
        "Acme/cam1_linear_a_offcentre.json": _entry("Cam 1", "Linear", note="NO-EIS", dy=0.08),
        "Acme/cam1_linear_b_4k.json": _entry("Cam 1", "Linear", note="NO-EIS", w=3840, h=2160, fx=1800.0),
        "Acme/cam1_narrow_2.json": _entry("Cam 1", setting="Narrow"),
        "Acme/cam1_narrow_1.json": _entry("Cam 1", setting="Narrow"),
        "Acme/cam1_wide_60.json": _entry("Cam 1", "Wide", note="NO-EIS", fps=60.0, frame_readout_time=8.0),
        "Acme/cam1_wide_30_4by3.json": _entry("Cam 1", "Wide", note="NO-EIS", w=1920, h=1440),
        "Acme/cam1plus_wide.json": _entry("Cam 1 Plus", "Wide", note="NO-EIS"),
        "Phono/p1.json": _entry("P1", brand="Phono", fx=1450.0),
    }
    _tarball(tmp / "db.tar.xz", profiles)
    out = tmp / "idx.json.xz"
    lens_db.build_index(tmp / "db.tar.xz", out, source="test")
    return out


def _files(ranking):
    return [c.file.split("/")[-1] for c in ranking.candidates]


def test_rank_matches_the_model_exactly(small_index):
    cam1 = _files(lens_auto.rank("Acme", "Cam 1", 1920, 1080, 30.0, index=small_index))
    assert "cam1plus_wide.json" not in cam1 and "cam1_wide_noeis.json" in cam1
    assert _files(lens_auto.rank("Acme", "Cam 1 Plus", 1920, 1080, index=small_index)) == ["cam1plus_wide.json"]
    assert _files(lens_auto.rank("ACME", "acme cam-1", 1920, 1080, 30.0, index=small_index)) == cam1  # case, brand
    none = lens_auto.rank("Acme", "Plus", 1920, 1080, index=small_index)  # a word of another model's name
    assert none.candidates == [] and none.reason == "no profile for Acme Plus in the lens database"
    assert "cam1_wide_30_4by3.json" not in cam1  # another aspect ratio
    assert _files(lens_auto.rank("Acme", "Cam 1", 1920, 1440, index=small_index)) == ["cam1_wide_30_4by3.json"]


def test_rank_follows_the_files_stabilization(small_index):
    off = _files(lens_auto.rank("Acme", "Cam 1", 1920, 1080, 30.0, "Wide", "off", index=small_index))
    assert off[0] == "cam1_wide_noeis.json" and "cam1_wide_eis.json" not in off  # never EIS-on for a raw file
    on = _files(lens_auto.rank("Acme", "Cam 1", 1920, 1080, 30.0, "Wide", "HS Boost", index=small_index))
    assert on[0] == "cam1_wide_eis.json"
    unknown = _files(lens_auto.rank("Acme", "Cam 1", 1920, 1080, 30.0, "Wide", None, index=small_index))
    assert unknown[0] == "cam1_wide_noeis.json"
    assert unknown.index("cam1_wide_eis.json") > unknown.index("cam1_wide_60.json")  # EIS-on last of the Wide


def test_rank_prefers_the_files_lens_setting_then_the_recording_mode(small_index):
    medium = lens_auto.choose_lens("Acme", "Cam 1", 1920, 1080, 30.0, "Medium", "off", index=small_index)
    assert medium.profile.camera.fx == 1200.0 and not medium.warning and medium.readout is None
    assert "lens setting Medium" in medium.message and "EIS not stated" in medium.message
    wide60 = lens_auto.choose_lens("Acme", "Cam 1", 1920, 1080, 59.94, "Wide", "off", index=small_index)
    assert wide60.desc.endswith("(Acme/cam1_wide_60.json)") and wide60.readout == pytest.approx(0.008)
    wide30 = lens_auto.choose_lens("Acme", "Cam 1", 1920, 1080, 29.97, "Wide", "off", index=small_index)
    assert wide30.desc.endswith("(Acme/cam1_wide_noeis.json)") and "runner-up: " in wide30.message
    assert "(Acme/cam1_wide_60.json)" in wide30.message.split("runner-up: ")[1]
    # a readout calibrated at another frame rate is not used
    other = lens_auto.rank("Acme", "Cam 1", 1920, 1080, 30.0, "Wide", "off", index=small_index).candidates
    assert other[1].file.endswith("cam1_wide_60.json")


def test_rank_prefers_a_centred_principal_point_and_breaks_ties_by_name(small_index):
    lin = lens_auto.choose_lens("Acme", "Cam 1", 1920, 1080, 30.0, "Linear", "off", index=small_index)
    assert lin.desc.endswith("(Acme/cam1_linear_b_4k.json)")  # centred (scaled) over an exact size 8 % off-centre
    assert lin.profile.camera.fx == 1800.0 and "scaled to 1920x1080" in lin.message and not lin.warning
    ties = [lens_auto.choose_lens("Acme", "Cam 1", 1920, 1080, 30.0, "Narrow", index=small_index) for _ in range(2)]
    assert all(t.desc.endswith("(Acme/cam1_narrow_1.json)") for t in ties)
    assert ties[0].message.endswith("runner-up: Acme Cam 1 Narrow 1920x1080 @30fps (Acme/cam1_narrow_2.json)")


def test_a_setting_no_profile_has_is_a_warned_fallback(small_index):
    got = lens_auto.choose_lens("Acme", "Cam 1", 1920, 1080, 30.0, "SuperView", "off", index=small_index)
    assert got.warning and got.profile is not None
    assert got.message.startswith("no SuperView profile for Acme Cam 1 in the lens database; using ")
    assert lens_auto.lens_modes("Max Wide", "HERO9 Black") == {"Wide", lens_auto.LENS_MOD}  # an add-on lens
    assert lens_auto.lens_modes("Max", "Max") == set() and lens_auto.lens_modes("MSV", "Max") == {"SuperView"}


def test_an_unknown_model_warns_or_is_refused(small_index):
    phone = lens_auto.choose_lens("Phono", "P2", 1280, 720, 30.0, index=small_index)
    assert phone.warning and phone.profile is None
    assert phone.message.startswith("no profile for Phono P2 in the lens database; using the default 75 deg")
    with pytest.raises(InputError, match=r"cam\.mp4: lens=auto: no profile for Acme Cam 7 .* pass lens="):
        lens_auto.choose_lens("Acme", "Cam 7", 1920, 1080, 30.0, source="cam.mp4", index=small_index)
    with pytest.raises(InputError, match="no Acme Cam 1 profile at the aspect ratio of 1000x1000"):
        lens_auto.choose_lens("Acme", "Cam 1", 1000, 1000, 30.0, index=small_index)
    eis_only = _eis_only(small_index)
    with pytest.raises(InputError, match="no Acme Cam 1 profile without in-camera stabilization"):
        lens_auto.choose_lens("Acme", "Cam 1", 1920, 1080, 30.0, eis="off", index=eis_only)
    assert lens_auto.choose_lens("Acme", "Cam 1", 1920, 1080, 30.0, eis="Y", index=eis_only).profile.camera.fx == 1100


def _eis_only(index):
    """A copy of ``index`` with only Cam 1's EIS-on profile."""
    import lzma

    doc = lens_db.load_index(index)
    keep = [e for e in doc["profiles"] if e["file"].endswith("cam1_wide_eis.json")]
    out = index.with_name("eis_only.json.xz")
    out.write_bytes(lzma.compress(json.dumps({**doc, "profiles": keep}).encode()))
    return out


def test_the_real_database_matches_models_exactly():
    names = {c.entry["camera_model"] for c in lens_auto.rank("GoPro", "MAX", 1920, 1080, 29.97).candidates}
    assert names == {"Max"}  # never the HERO9 Black's "Max Wide" lens mod
    h5 = {c.entry["camera_model"] for c in lens_auto.rank("GoPro", "HERO5 Black", 2704, 1520, 29.97).candidates}
    assert h5 == {"HERO5 Black"}
    s5 = {c.entry["camera_model"] for c in lens_auto.rank("GoPro", "HERO5 Session", 2704, 1520, 29.97).candidates}
    assert s5 == {"HERO5 Session"}
    with pytest.raises(InputError, match=r"no profile for GoPro HERO99 Black .*wide-angle.*pass lens="):
        lens_auto.choose_lens("GoPro", "HERO99 Black", 1920, 1080, 29.97)


def test_lens_auto_for_a_gopro_hero5_black_medium_without_eis():
    """What karma.mp4's metadata says (HERO5 Black, VFOV M, EISA N, 854x480 at 29.97 fps): the Medium
    calibrations that are not EIS-on (the EIS-Y one has its principal point 13 % below the centre), the one
    of the closer frame rate first."""
    got = lens_auto.choose_lens("GoPro", "HERO5 Black", 854, 480, 29.97, "Medium", "off")
    assert got.desc == (
        "lens database: GoPro HERO5 Black Medium 2704x1520 @23.976fps "
        "(GoPro/GoPro_HERO5 Black__Medium_2.7k_16by9_2704x1520-23.98fps.json)"
    )
    assert not got.warning and got.readout is None
    assert "runner-up: GoPro HERO5 Black Medium 2704x1520 @59.94fps" in got.message
    unknown = lens_auto.choose_lens("GoPro", "HERO5 Black", 854, 480, 29.97, "Medium", None)
    assert unknown.desc == got.desc  # an unstated state still ranks above the EIS-on calibration
    cam, ro, desc = resolve_lens("auto", (854, 480), CameraHint("GoPro", "HERO5 Black", 29.97, "Medium", "off"))
    assert (cam.width, cam.height) == (854, 480) and desc == got.desc and ro is None
    assert cam.fx == pytest.approx(got.profile.camera.fx * 854 / 2704) and lens_note(desc) is None
    official = lens_auto.choose_lens("GoPro", "HERO5 Black", 3840, 2160, 29.97, "Wide", "off")
    assert official.desc.endswith("(GoPro/GoPro_HERO5 Black_Wide_NO-EIS_16by9.json)")
    assert official.readout == pytest.approx(0.01668333)  # calibrated at this frame rate: its readout is used


def test_an_unknown_camera_gets_the_default_lens_with_one_warning():
    cam, ro, desc = resolve_lens("auto", (1280, 720), CameraHint("Acme", "X1"))
    assert desc.startswith("no profile for Acme X1 in the lens database; using the default 75 deg")
    assert lens_note(desc) == desc and ro is None
    assert math.degrees(2 * math.atan(0.5 * 1280 / cam.fx)) == pytest.approx(75.0)
    _, _, desc = resolve_lens("auto", (1280, 720), None)
    assert desc.startswith("no lens profile: the input names no camera; using the default 75 deg")


def test_every_profile_of_the_shipped_index_is_plausible():
    for e in lens_db.load_index()["profiles"]:
        lens_db.Match(0.0, e).profile()  # raises on intrinsics, distortion or a readout no lens has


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


def test_lens_app_ranks_a_camera_as_lens_auto_does(capsys):
    from fwstab.apps.hydra_app import compose_config
    from fwstab.apps.lens import lens

    over = ["brand=GoPro", "camera=HERO5 Black", "width=854", "height=480", "fps=29.97", "setting=Medium", "eis=off"]
    found = lens(compose_config("lens", [*over, "limit=2"]))
    out = capsys.readouterr().out
    assert [c.file for c in found] == [
        "GoPro/GoPro_HERO5 Black__Medium_2.7k_16by9_2704x1520-23.98fps.json",
        "GoPro/GoPro_HERO5 Black__Medium_2.7k_16by9_2704x1520-59.94fps.json",
    ]
    assert "48 profile(s) of GoPro HERO5 Black at 854x480 (setting Medium, eis off, fps 29.97)" in out
    assert "[setting Medium; EIS ?; centre off 0.6%]" in out


def test_lens_app_on_a_camera_file(capsys):
    from _shared import shared_dir
    from fwstab.apps.hydra_app import compose_config
    from fwstab.apps.lens import lens

    karma = shared_dir("data", "real", "gopro-karma", "karma.mp4")
    found = lens(compose_config("lens", [f"input={karma}", "limit=1"]))
    out = capsys.readouterr().out
    assert found[0].file == "GoPro/GoPro_HERO5 Black__Medium_2.7k_16by9_2704x1520-23.98fps.json"
    assert "lens=auto: GoPro HERO5 Black Medium 2704x1520 @23.976fps" in out and "runner-up" in out
