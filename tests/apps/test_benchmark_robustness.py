"""``fwstab benchmark robustness`` on tiny faulted data: two families (``none``, ``dropouts``), one 160x90 clip
each (1.5 s), synthesized by the command itself; the tables carry real numbers and the report's files are written."""

from __future__ import annotations

import csv
import json
import math

import numpy as np
import pytest
from hydra import compose, initialize_config_module
from omegaconf import open_dict

from fwstab.benchmark.pathlevel import clip_source, true_clock
from fwstab.benchmark.robustness import build_rows, fault_split
from fwstab.data.clip import Clip
from fwstab.errors import InputError
from fwstab.synth.faults import read_fault_truth

TINY = [
    "splits={train: 0, val: 0, test: 1}",
    "categories=[sky]",
    "seed=5",
    "synth.video.width=160",
    "synth.video.height=90",
    "synth.video.duration_s=1.5",  # room for the dropouts family's 4 dropouts
]
ROWS = {
    "none": {"method": "none"},
    "trusted": {"method": "gyroflow_default", "repair": "off"},
    "repaired": {"method": "gyroflow_default"},
    "flow_only": {"method": "flow_only"},
    "prior": {"checkpoint": "src/fwstab/weights/full.ckpt", "prior": True},
}


def _cfg(
    tmp,
    *extra: str,
    rows: dict | None = None,
    truth_rows: tuple[str, ...] = ("repaired",),
    oracles: tuple[str, ...] = ("repaired",),
):
    """The command's config on the tiny set (``extra``: more overrides)."""
    with initialize_config_module("fwstab.conf", version_base="1.3"):
        cfg = compose(
            "benchmark_robustness",
            overrides=["families=[none,dropouts]", f"work_dir={tmp}/work", f"report_dir={tmp}/report", *extra],
        )
    with open_dict(cfg):
        cfg.datasets.synth = {"root": f"{tmp}/data/tiny-{{family}}", "name": "tiny-{family}", "overrides": TINY}
        cfg.rows = ROWS if rows is None else rows
        cfg.truth_rows = list(truth_rows)
        cfg.oracles = list(oracles)
        cfg.comparisons = [["repaired", "trusted"], ["prior", "repaired"]]
    return cfg


@pytest.fixture(scope="module")
def ran(tmp_path_factory):
    from fwstab.benchmark.robustness import benchmark_robustness

    tmp = tmp_path_factory.mktemp("robust")
    cfg = _cfg(tmp)
    return tmp, cfg, benchmark_robustness(cfg)


def _att(results, family: str, row: str) -> float:
    (clip,) = results["sets"]["synth"][family]["rows"][row]["clips"]
    assert "error" not in clip, clip
    return clip["attenuation_db"]


def test_the_grid_scores_every_family_and_row(ran):
    tmp, _, res = ran
    fams = res["sets"]["synth"]
    assert list(fams) == ["none", "dropouts"]
    assert res["rows"] == [
        "none",
        "trusted",
        "repaired",
        "flow_only",
        "prior",
        "repaired @ sync=truth",
        "repaired oracle",
    ]
    for fam in fams.values():
        assert fam["clips"] == ["test-000-sky"]
        assert _att(res, "none", "none") == pytest.approx(0.0, abs=1e-9)  # the real camera itself
    # the faulted split is the clean one's clip with the dropouts: rows are missing from its log
    truth = read_fault_truth(tmp / "data" / "tiny-dropouts" / "clips" / "test-000-sky")
    assert truth is not None and len(truth.events["imu"]["dropouts"]) > 0
    # the gyro trusted through its dropouts loses most of its attenuation; repaired from the video, far less
    trusted, repaired = _att(res, "dropouts", "trusted"), _att(res, "dropouts", "repaired")
    assert repaired > trusted + 3.0, (repaired, trusted)
    assert any("dropout" in n for n in fams["dropouts"]["rows"]["repaired"]["clips"][0]["notes"])
    assert not any("dropout" in n for n in fams["dropouts"]["rows"]["trusted"]["clips"][0]["notes"])
    assert fams["none"]["rows"]["repaired"]["clips"][0]["repaired_spans"] == 0
    # the sync is scored against the true clock: an estimate's error is small, the truth's nil
    for fam in fams.values():
        c = fam["rows"]["repaired"]["clips"][0]
        assert 0.0 <= c["sync_ms"] < 5.0
        assert fam["rows"]["repaired @ sync=truth"]["clips"][0]["sync_ms"] == pytest.approx(0.0, abs=1e-6)
        assert "sync_ms" not in fam["rows"]["flow_only"]["clips"][0]  # no IMU: no sync
        assert 0.5 < c["crop"] <= 1.0 and math.isfinite(c["deviation_deg"])


def test_the_report_has_the_tables(ran):
    tmp, _, res = ran
    readme = (tmp / "report" / "README.md").read_text()
    for head in ("(a) Scores per family", "(b) Change against clean", "(c) `repaired` minus `trusted`"):
        assert head in readme
    assert "(d) `prior` minus `repaired`" in readme and "Failed clips" in readme
    assert "(e) Sync error" in readme and "- failed: 0 of 14 row-clip plans" in readme
    assert "- the best row of a family within 1 dB of the best on `none`" in readme
    change = _att(res, "dropouts", "trusted") - _att(res, "none", "trusted")
    assert f"{change:+.2f}" in readme  # table (b): the faulted split's attenuation minus the clean one's
    assert (tmp / "report" / "attenuation.png").stat().st_size > 10_000
    rows = list(csv.DictReader((tmp / "report" / "table.csv").open()))
    assert len(rows) == 2 * 7 and {r["family"] for r in rows} == {"none", "dropouts"}
    assert "(f) What any path could still gain on `repaired`" in readme
    kept = json.loads((tmp / "report" / "results.json").read_text())
    assert kept["sets"]["synth"]["dropouts"]["rows"]["trusted"]["mean"]["attenuation_db"] == pytest.approx(
        _att(res, "dropouts", "trusted")
    )


def test_a_second_run_reuses_the_kept_families(ran, monkeypatch):
    from fwstab.benchmark import robustness

    _, cfg, res = ran
    monkeypatch.setattr(robustness, "run_family", lambda *a, **k: pytest.fail("a kept family was scored again"))
    again = robustness.benchmark_robustness(cfg)
    assert again["sets"]["synth"]["dropouts"]["rows"] == res["sets"]["synth"]["dropouts"]["rows"]


def test_the_oracle_bounds_its_row_and_is_never_the_best(ran):
    """The oracle on ``repaired``'s real camera, inside its largest zoom, scores at least the row itself (up to
    the crop constraints' linearisation) and no frame is left unheld; it knows the truth, so the best row of a
    family (table (b)) is never it."""
    from fwstab.benchmark.robustness_report import best_row

    _, _, res = ran
    for name, fam in res["sets"]["synth"].items():
        (o,) = fam["rows"]["repaired oracle"]["clips"]
        row = _att(res, name, "repaired")
        print(f"{name}: repaired {row:.2f} dB, its oracle {o['attenuation_db']:.2f} (max zoom {o['max_zoom']:.3f})")
        assert o["attenuation_db"] > row - 0.05 and o["unheld"] == 0 and o["max_zoom"] >= 1.0
        assert best_row(fam, res["rows"]) != "repaired oracle"


def test_an_oracle_added_to_kept_families_replans_only_its_row(ran, monkeypatch, tmp_path):
    import shutil

    from fwstab.benchmark import robustness

    tmp, _, res = ran
    work = tmp_path / "work"
    shutil.copytree(tmp / "work", work, symlinks=True, ignore=shutil.ignore_patterns("prepare-*"))
    cfg2 = _cfg(tmp, f"work_dir={work}", f"report_dir={tmp_path}/report", oracles=("repaired", "trusted"))
    seen: list[list[str]] = []
    real = robustness.run_family

    def spy(clips, rows, *a, **k):
        seen.append([r.name for r in rows])
        return real(clips, rows, *a, **k)

    monkeypatch.setattr(robustness, "run_family", spy)
    again = robustness.benchmark_robustness(cfg2)
    assert seen == [["trusted", "repaired"]] * 2  # per family: the two oracles' rows, no other
    for name, fam in again["sets"]["synth"].items():
        assert fam["rows"]["none"] == res["sets"]["synth"][name]["rows"]["none"]  # kept
        assert fam["rows"]["repaired oracle"]["clips"][0]["attenuation_db"] == pytest.approx(
            res["sets"]["synth"][name]["rows"]["repaired oracle"]["clips"][0]["attenuation_db"]
        )
        assert "trusted oracle" in fam["rows"]


def test_sync_truth_maps_a_drifting_stepped_log_by_the_time_map(tmp_path):
    cfg = _cfg(tmp_path, "families=[clock]")
    root = fault_split(cfg, "synth", "clock")
    d = root / "clips" / "test-000-sky"
    clip, tm = Clip.load(d), read_fault_truth(d).time_map
    assert tm.drift != 0 and len(tm.step_t_imu) == 1
    src = clip_source(clip, "truth")
    raw = clip_source(clip, "prepared").imu
    assert src.time_offset == 0.0 and src.clip.meta.clock == true_clock(clip)
    tv = tm(raw.t)
    keep = np.r_[True, tv[1:] > np.maximum.accumulate(tv)[:-1]]  # a negative step: the first reading kept
    np.testing.assert_allclose(src.imu.t, tv[keep], atol=1e-12)
    np.testing.assert_array_equal(src.imu.gyro, raw.gyro[keep])
    assert src.clip.imu() is src.imu  # the clip-based methods (the model's windows) read the same log


def test_bad_rows_are_one_clear_error(tmp_path):
    with pytest.raises(InputError, match="truth_rows: 'flow_only' uses no IMU"):
        build_rows(_cfg(tmp_path, truth_rows=("flow_only",)))
    with pytest.raises(InputError, match=r"rows\.bad: give method"):
        build_rows(_cfg(tmp_path, rows={"bad": {"repair": "auto"}}, truth_rows=()))
    with pytest.raises(InputError, match="repair must be auto or off"):
        build_rows(_cfg(tmp_path, rows={"x": {"method": "none", "repair": "maybe"}}, truth_rows=()))


def test_the_sync_error_is_what_the_chosen_sample_measures(monkeypatch):
    """A negative step makes the log cover a stretch of video twice: a sync that switches to the later stretch a
    little early picks samples measuring the same instants, so its error is ~0 there, not the step's size."""
    from types import SimpleNamespace

    import fwstab.benchmark.robustness as R
    from fwstab.imu.clock import ClockModel

    t = np.arange(0.0, 4.0, 1 / 60)
    truth = ClockModel((0.1, -0.1), 0.0, (2.0,), 0.0)  # -200 ms at IMU time 2.0 s: video 1.9..2.1 s twice
    early = ClockModel((0.1, -0.1), 0.0, (1.95,), 0.0)  # switched 50 ms early, inside the twice-covered stretch
    monkeypatch.setattr(R, "mid_row_times", lambda clip: t)
    monkeypatch.setattr(R, "true_clock", lambda clip: truth)

    def src(clock, offset=0.0):
        return SimpleNamespace(clip=SimpleNamespace(meta=SimpleNamespace(clock=clock)), time_offset=offset)

    assert R.sync_error_ms(src(truth), None) == pytest.approx(0.0, abs=1e-9)
    assert R.sync_error_ms(src(early), None) == pytest.approx(0.0, abs=1e-9)
    # a single offset right for the first half is 200 ms off on the second: RMS over the frames
    one = R.sync_error_ms(src(None, 0.1), None)
    assert one == pytest.approx(200.0 * np.sqrt(np.mean(truth.to_imu(t) > 2.0 - 1e-12)), rel=0.02)
