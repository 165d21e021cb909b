"""The stress suite and what "holds" means: a suite's declared run, the holds verdicts with
their failure-rate bounds, and the margins' bisection (experiments.suite_file, holds,
margins)."""

import math

import pytest

from swm_gym.experiments.holds import failure_rate_upper, holds_verdicts
from swm_gym.experiments.margins import bisect_margin, margins
from swm_gym.experiments.scenarios import Scenario
from swm_gym.experiments.suite import run_benchmark, write_leaderboard
from swm_gym.experiments.suite_file import SuiteRun, load_suite, suite_run


def test_the_stress_suite_declares_its_run_and_spans_the_kinds():
    run = suite_run("stress")
    assert run.episodes >= 32 and run.holds_rms_deg == 0.5 and run.margins_scenario == "nominal"
    # seeds disjoint from the standard suite's evaluation (2,000,000..) and from tuning (0..)
    assert run.seed >= 2_000_000 + 10_000
    _, scs = load_suite("stress")
    kw = [s.env_kwargs for s in scs]
    assert max(k.get("disturbance_max", 0) for k in kw) == 1.0
    assert any(k.get("disturbance") == "sinusoid" and k.get("randomize") for k in kw)
    assert any((k.get("randomize") or {}).get("curve_scale") == 0.5 for k in kw)
    corners = {tuple(sorted(k["plant_scale"].items())) for k in kw if "plant_scale" in k}
    want = {(("curve_scale", c), ("inertia", i)) for c in (0.5, 1.5) for i in (0.5, 1.5)}
    assert want <= corners
    assert {2.0, 3.0} <= {k.get("actuation_delay", 0) + k.get("sensing_delay", 0) for k in kw}
    assert any(k.get("target_max_deg") == 17.0 and k.get("init_tilt_deg") == 0.0 for k in kw)
    assert {0.1, 0.2} <= {k.get("sensor_noise_deg") for k in kw}
    phys = [s for s in scs if s.env_id == "SWMPhysical-v0"]
    assert phys and all(s.env_kwargs["disturbance_max"] == 1.0 for s in phys)
    assert all(s.env_kwargs.get("sensor_model") == "measured" for s in phys)
    assert all(s.env_id in ("SWM-v1", "SWMPhysical-v0") for s in scs)
    # the default run of a suite that declares none
    assert suite_run("standard") == SuiteRun()


def test_a_suites_declared_run_is_validated(tmp_path):
    p = tmp_path / "s.yaml"
    body = "name: x\nscenarios:\n  - {name: a}\n"
    for bad, msg in [
        ("episodes: 0\n", "episodes"),
        ("seed: -1\n", "seed"),
        ("holds_rms_deg: .nan\n", "holds_rms_deg"),
        ("margins_scenario: b\n", "margins_scenario 'b'"),
        ("episode: 3\n", "keys must be among"),
    ]:
        p.write_text(bad + body)
        with pytest.raises(ValueError, match=msg):
            load_suite(str(p))


def test_failure_rate_upper_bounds():
    assert failure_rate_upper(0, 32) == pytest.approx(1 - 0.05 ** (1 / 32))  # 8.9 %
    assert failure_rate_upper(0, 16) == pytest.approx(0.171, abs=1e-3)  # the 17 %
    assert failure_rate_upper(32, 32) == 1.0
    assert failure_rate_upper(1, 32) > failure_rate_upper(0, 32)
    with pytest.raises(ValueError):
        failure_rate_upper(3, 2)


def _board(eps_by_policy: dict) -> dict:
    return {
        "scenarios": {
            scn: {"policies": {n: {"episodes": eps} for n, eps in pols.items()}}
            for scn, pols in eps_by_policy.items()
        }
    }


def test_holds_needs_every_episode_of_every_scenario():
    ok = [{"failed": False, "rms_error_deg": 0.1}] * 4
    one_high = [*ok[:3], {"failed": False, "rms_error_deg": 0.51}]
    one_failed = [*ok[:3], {"failed": True, "rms_error_deg": None}]
    board = _board(
        {"s1": {"a": ok, "b": ok, "c": ok}, "s2": {"a": ok, "b": one_high, "c": one_failed}}
    )
    v = holds_verdicts(board, 0.5)
    assert v["a"]["holds"] and v["a"]["held"] == 2 and v["a"]["worst_rms_deg"] == 0.1
    assert not v["b"]["holds"] and v["b"]["held"] == 1 and v["b"]["worst_scenario"] == "s2"
    assert v["b"]["worst_rms_deg"] == 0.51
    assert not v["c"]["holds"] and v["c"]["worst_rms_deg"] is None  # a failure: inf
    assert v["c"]["per_scenario"]["s2"]["failures"] == 1
    assert v["c"]["per_scenario"]["s2"]["failure_rate_upper95"] > 0.5


def test_bisection_finds_the_first_failing_value():
    crossing = 1.37
    calls = []

    def holds(v):
        calls.append(v)
        return v < crossing

    r = bisect_margin(holds, 1.0, 10.0, 0.02, log=True)
    assert not r["beyond_range"] and r["held"] < crossing <= r["value"]
    assert math.log(r["value"] / r["held"]) <= 0.02
    r = bisect_margin(lambda v: v > 0.42, 1.0, 0.1, 0.02, log=True)  # downwards
    assert r["held"] > 0.42 >= r["value"]
    r = bisect_margin(lambda v: v < 2.3, 0.0, 32.0, 0.125, log=False)
    assert r["held"] < 2.3 <= r["value"] and r["value"] - r["held"] <= 0.125
    r = bisect_margin(lambda v: True, 1.0, 10.0, 0.02, log=True)
    assert r["beyond_range"] and r["value"] == 10.0


def test_margins_measure_what_the_controller_was_not_told():
    sc = Scenario(
        name="nominal",
        env_kwargs={"disturbance": None, "target_deg": [3.0, 0.0]},
        episode_steps=150,
        steady_window_s=0.05,
    )
    m = margins("lqr,spin-only", sc, episodes=1, seed=3, bound_deg=0.5, progress=False)
    lqr = m["policies"]["lqr"]
    assert lqr["nominal_holds"]
    assert lqr["gain_down"]["value"] < 1.0 < lqr["gain_up"]["value"]
    assert lqr["delay"]["value"] > 0.0
    # the open spin drive does not hold the 3 deg target: no margins
    assert not m["policies"]["spin-only"]["nominal_holds"]
    assert m["policies"]["spin-only"]["gain_up"]["value"] is None


def test_a_suite_run_carries_holds_and_margins_into_the_leaderboard(tmp_path):
    p = tmp_path / "s.yaml"
    p.write_text(
        "name: s\nepisodes: 2\nseed: 7\nholds_rms_deg: 0.5\nmargins_scenario: a\n"
        "defaults: {env_id: SWM-v1, episode_steps: 150, steady_window_s: 0.05}\n"
        "scenarios:\n"
        "  - {name: a, env_kwargs: {disturbance: null, target_deg: [3.0, 0.0]}}\n"
        "  - {name: b, env_kwargs: {disturbance: null, target_deg: [3.0, 0.0], "
        "plant_scale: {curve_scale: 0.2}}}\n"
    )
    board = run_benchmark("lqr", str(p), margins=True, margin_episodes=1)
    assert board["episodes"] == 2 and board["seed"] == 7  # the suite's declared run
    assert set(board["holds"]["lqr"]["per_scenario"]) == {"a", "b"}
    assert board["margins"]["scenario"] == "a"
    lqr = board["margins"]["policies"]["lqr"]
    # the margin and the corner agree: curve 0.2 is below the measured gain-down margin
    assert board["holds"]["lqr"]["per_scenario"]["b"]["holds"] == (lqr["gain_down"]["held"] <= 0.2)
    write_leaderboard(board, tmp_path / "out")
    md = (tmp_path / "out" / "leaderboard.md").read_text()
    assert "| policy | holds | scenarios held |" in md and "| lqr |" in md
    assert "| policy | gain down | gain up | delay [periods] |" in md
    with pytest.raises(ValueError, match="margins_scenario"):
        run_benchmark("lqr", "quick", margins=True)
