"""scripts/rl_goals.py: issue 15's like-for-like goals read from leaderboards (synthetic ones
here, so every branch has a known answer)."""

import importlib.util
from pathlib import Path

import pytest

PATH = Path(__file__).resolve().parents[1] / "scripts" / "rl_goals.py"
M = "rms_error_penalized_deg"


def _mod():
    spec = importlib.util.spec_from_file_location("rl_goals", PATH)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _entry(err, fb=0.3, rate=0.5, fail=0.0):
    return {
        M: err,
        f"{M}_ci95": [err * 0.9, err * 1.1],
        "rms_feedback_torque_nm": fb,
        "rms_torque_rate_nm": rate,
        "failure_rate": fail,
    }


def _board(policies_by_scenario, seed=2000000):
    return {
        "suite": "standard",
        "episodes": 16,
        "seed": seed,
        "scenarios": {
            sc: {"scenario": {"name": sc, "env_id": "SWM-v0"}, "policies": pol}
            for sc, pol in policies_by_scenario.items()
        },
    }


def test_goals_pick_the_best_classical_per_scenario_and_judge_every_goal():
    g = _mod()
    agent = _board({"a": {"agent": _entry(0.08)}, "b": {"agent": _entry(0.3, fb=0.9, fail=0.1)}})
    ctrl = _board(
        {
            "a": {"c1": _entry(0.10), "c2": _entry(0.12), "base": _entry(0.09)},
            "b": {"c1": _entry(0.50), "c2": _entry(0.20), "base": _entry(0.25)},
        }
    )
    board = g.merge([agent, ctrl])
    res = g.goals(board, "agent", ["c1", "c2", "base"], "base", held_out=("b",))
    a, b = res["per_scenario"]["a"], res["per_scenario"]["b"]
    assert a["best_classical"] == "base" and b["best_classical"] == "c2"
    assert a["error_ratio"] == pytest.approx(0.08 / 0.09)
    assert b["error_ratio"] == pytest.approx(1.5)
    assert b["feedback_torque_ratio"] == pytest.approx(3.0)
    s = res["summary"]
    assert s["scenarios_at_or_below_0.8"] == 0
    assert s["scenarios_effort_within_1.2"] == 1
    assert s["scenarios_with_failures"] == ["b"]
    assert s["scenarios_worse_than_base"] == ["b"]
    assert s["mean_ratio"] == pytest.approx((0.08 + 0.3) / (0.09 + 0.2))
    assert s["mean_ratio_trained"] == pytest.approx(0.08 / 0.09)  # "b" is held out
    md = g.markdown(res)
    assert "| b (held out) |" in md and "**1.50**" in md
    assert "0.0800 [0.0720, 0.0880]" in md


def test_leaderboards_of_other_episodes_are_refused():
    g = _mod()
    with pytest.raises(SystemExit, match="seed"):
        g.merge([_board({"a": {}}), _board({"a": {}}, seed=1)])
