"""``fwstab benchmark oracle``: the ground-truth bound inside a crop budget, on a tiny synthetic dataset."""

from __future__ import annotations

import pytest

from fwstab.benchmark.oracle import benchmark_oracle
from fwstab.errors import InputError


def test_the_bound_is_above_optimal_and_inside_the_budget(path_cfg, tmp_path):
    res = benchmark_oracle(path_cfg("benchmark_oracle", ["max_zoom=1.03", f"out={tmp_path / 'o.json'}"]))
    assert len(res["clips"]) == 2 and (tmp_path / "o.json").is_file()
    binds = 0
    for r in res["clips"]:
        o, opt = r["oracle"], r["optimal"]
        assert o["attenuation_db"] >= opt["attenuation_db"] - 0.05, r["clip"]  # no path in the budget does better
        if o["unheld"] == 0:
            assert o["need_max"] <= 1.03 * 1.005  # the adaptive zoom agrees: inside the budget
        binds += o["attenuation_db"] < 60  # the budget keeps it from the intended path itself
    assert binds >= 1
    # a generous budget holds the intended path itself (the metric's floor: jitter ~ 0)
    loose = benchmark_oracle(path_cfg("benchmark_oracle", ["max_zoom=1.5", "split=all"]))
    assert min(r["oracle"]["attenuation_db"] for r in loose["clips"]) > 60
    assert loose["mean"]["gyroflow_default"]["attenuation_db"] == pytest.approx(
        res["mean"]["gyroflow_default"]["attenuation_db"]
    )  # its own zoom: the budget does not touch it
    with pytest.raises(InputError, match="max_zoom >= 1"):
        benchmark_oracle(path_cfg("benchmark_oracle", ["max_zoom=0.9"]))
