"""``swm-gym bench`` runs end to end and reports every target as a ratio (tiny sizes: a
smoke run, not a measurement; speed is checked by the bench itself, never by timed tests)."""

import json
import math

import pytest

from swm_gym.experiments.bench import run_bench


@pytest.mark.slow  # compiles every kernel build it times (about 100 s in a fresh clone)
def test_bench_reports_every_target_and_the_single_env_ceiling(tmp_path):
    res = run_bench(tmp_path, steps=4, repeat=1, controllers=False)
    assert json.loads((tmp_path / "bench.json").read_text())["targets"] == res["targets"]
    for key in ("single_ratio_to_pendulum", "single_ratio_ceiling_kernel_only"):
        value, target = res["targets"][key]
        assert math.isfinite(value) and value > 0 and target == ">= 0.85"
    b = res["breakdown"]
    assert b["task_kernel_us"] > 0 and b["single_step_us"] > b["task_kernel_us"] * 0.5
