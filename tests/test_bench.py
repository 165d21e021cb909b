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


def test_controller_costs_take_env_options_and_refuse_bad_ones():
    """bench_controllers --env-options: the timed envs get the options (a declared latency
    makes the delay predictor run its model periods); a non-object or unknown option is refused
    with a message that names it."""
    from swm_gym.experiments.bench_controllers import controller_costs, main

    res = controller_costs(
        ["pid-predicted"], sizes=[2], steps=3, repeat=1, warmup=2,
        env_options={"actuation_delay": 2.0},
    )  # fmt: skip
    assert res["env_options"] == {"actuation_delay": 2.0}
    cost = res["controllers"]["pid-predicted"][2]
    assert cost["act_us"] > 0 and cost["env_step_us"] > 0
    argv = ["--names", "pid", "--sizes", "2", "--backends", "compiled", "--no-evaluate"]
    with pytest.raises(SystemExit) as e:
        main([*argv, "--env-options", "[1]"])
    assert e.value.code == 2
    with pytest.raises(SystemExit):
        main([*argv, "--env-options", "{not json"])
    with pytest.raises((TypeError, ValueError), match="no_such_option"):
        controller_costs(["pid"], sizes=[2], steps=2, repeat=1, warmup=1,
                         env_options={"no_such_option": 1})  # fmt: skip


def test_the_cost_targets_split_optimizing_mpcs_from_the_rest():
    """At N = 64 a controller that does not optimize is held to 1x the env step and an
    optimizing MPC to 5x; the worst of each kind and the names above their target."""
    from swm_gym.experiments.bench import _cost_targets, _over_target

    def cost(r64):
        return {16: {"ratio": 9.0}, 64: {"ratio": r64}, 1024: {"ratio": 9.0}}

    costs = {"pid-scheduled": cost(0.6), "pid-predicted": cost(1.3), "mpc": cost(1.4),
             "mpc-adaptive": cost(5.5), "mpc-jump": cost(1.7)}  # fmt: skip
    assert _cost_targets(costs) == {False: 1.3, True: 5.5}
    assert _over_target(costs) == {"pid-predicted": [1.3, 1.0], "mpc-adaptive": [5.5, 5.0]}
