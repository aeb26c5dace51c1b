"""Lens inputs no real lens has, wherever a lens enters: a Gyroflow lens-profile JSON, an inline ``lens={...}``,
``meta.yaml``, and ``fwstab lens``'s own arguments. Each case must exit 2 with one ``error:`` line
naming the file or key (and the value) and change nothing on disk (``_harness.check_case``)."""

from __future__ import annotations

import json

import pytest
import yaml
from _harness import Case, H, W, _bare, _lens_json, _stab, check_case, registrar

CASES: dict[str, Case] = {}
case = registrar(CASES)


def _profile_case(change):
    """A stabilize run of the bare video with its lens profile changed by ``change(dict)``."""

    def build(ws):
        d = _lens_json(ws.clip)
        change(d)
        ws.lens.write_text(json.dumps(d))
        return "stabilize", _bare(ws), "lens.json"

    return build


def _k(i, j, v):
    def change(d):
        d["fisheye_params"]["camera_matrix"][i][j] = v

    return change


def _dist(v):
    def change(d):
        d["fisheye_params"]["distortion_coeffs"] = [v] * 4

    return change


CASES["lens_fx_1e12"] = _profile_case(_k(0, 0, 1e12))
CASES["lens_fx_1e-9"] = _profile_case(_k(0, 0, 1e-9))
CASES["lens_cx_1e6"] = _profile_case(_k(0, 2, 1e6))
CASES["lens_distortion_plus_1e6"] = _profile_case(_dist(1e6))
CASES["lens_distortion_minus_1e6"] = _profile_case(_dist(-1e6))
CASES["lens_readout_1e9_ms"] = _profile_case(lambda d: d.update(frame_readout_time=1e9))
CASES["lens_readout_negative"] = _profile_case(lambda d: d.update(frame_readout_time=-5.0))
CASES["lens_readout_longer_than_its_frame"] = _profile_case(lambda d: d.update(frame_readout_time=50.0, fps=30.0))


@case("lens_json_nested_200000_deep")
def _(ws):
    ws.lens.write_text("[" * 200_000 + "]" * 200_000)
    return "stabilize", _bare(ws), "lens.json"


def _inline(ws, **change) -> list[str]:
    m = yaml.safe_load((ws.clip / "meta.yaml").read_text())["camera"]
    m.update(change)
    d = ", ".join(f"{k}: {v}" for k, v in m.items() if k in ("model", "fx", "fy", "cx", "cy", "dist", "readout"))
    return [a if not a.startswith("lens=") else "lens={" + d + "}" for a in _bare(ws)]


@case("inline_lens_principal_point_outside_the_frame")
def _(ws):
    return "stabilize", _inline(ws, cx=-0.5 * W), "principal point cx=-320"


@case("inline_lens_fx_1e12")
def _(ws):
    return "stabilize", _inline(ws, fx=1e12), "fx=1e+12"


@case("inline_lens_distortion_1e6")
def _(ws):
    return "stabilize", _inline(ws, dist=[1e6, 1e6, 1e6, 1e6]), "k1=1e+06"


@case("inline_lens_readout_1e9_s")
def _(ws):
    return "stabilize", _inline(ws, readout=1e9), "lens: lens.readout 1e+09 s is longer than"


@case("meta_readout_negative")
def _(ws):
    m = yaml.safe_load((ws.clip / "meta.yaml").read_text())
    m["readout"] = -1
    (ws.clip / "meta.yaml").write_text(yaml.safe_dump(m))
    return "stabilize", _stab(ws), "meta.yaml: readout -1 s is negative"


@case("meta_readout_1e6_s")
def _(ws):
    m = yaml.safe_load((ws.clip / "meta.yaml").read_text())
    m["readout"] = 1e6
    (ws.clip / "meta.yaml").write_text(yaml.safe_dump(m))
    return "stabilize", _stab(ws), "meta.yaml: readout 1e+06 s is longer than a frame"


@case("meta_camera_cy_outside_the_frame")
def _(ws):
    m = yaml.safe_load((ws.clip / "meta.yaml").read_text())
    m["camera"]["cy"] = 3.0 * H
    (ws.clip / "meta.yaml").write_text(yaml.safe_dump(m))
    return "stabilize", _stab(ws), "meta.yaml"


@case("readout_argument_1e9")
def _(ws):
    return "stabilize", _stab(ws, "readout=1e9"), "readout: readout 1e+09 s is longer than a frame"


@case("lens_app_build_not_a_tarball")
def _(ws):
    return "lens", [f"build={ws.video}"], "video.mp4: not a tar archive of lens profiles"


@case("lens_app_build_missing")
def _(ws):
    return "lens", [f"build={ws.root / 'nope.tar.xz'}"], "nope.tar.xz"


@case("lens_app_width_negative")
def _(ws):
    return "lens", ["search=gopro", "width=-5", "height=480"], "width must be a positive whole number"


@case("lens_app_width_only")
def _(ws):
    return "lens", ["search=gopro", "width=640"], "both width= and height="


@case("lens_app_fps_nan")
def _(ws):
    return "lens", ["search=gopro", "fps=nan"], "fps must be a positive number"


@case("lens_app_limit_negative")
def _(ws):
    return "lens", ["search=gopro", "limit=-1"], "limit must be a whole number >= 0"


@case("lens_app_nothing_asked")
def _(ws):
    return "lens", [], "search="


@pytest.mark.parametrize("name", sorted(CASES))
def test_hostile_lens_input_is_refused_and_changes_nothing(name, ws, capsys, monkeypatch):
    check_case(CASES[name], name, ws, capsys, monkeypatch)
