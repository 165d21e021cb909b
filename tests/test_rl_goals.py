"""scripts/rl_goals.py: issue 15's like-for-like goals read from leaderboards (synthetic ones
here, so every branch has a known answer)."""

import importlib.util
from pathlib import Path

import numpy as np
import pytest

PATH = Path(__file__).resolve().parents[1] / "scripts" / "rl_goals.py"
M = "rms_error_penalized_deg"


def _mod():
    spec = importlib.util.spec_from_file_location("rl_goals", PATH)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _entry(err, fb=0.3, rate=0.5, fail=0.0, n=8, spread=None):
    """A leaderboard entry whose n episodes score ``err`` x a shared episode-to-episode
    factor (the same episodes for every policy) times its own small noise."""
    rng = np.random.default_rng(0)
    shared = np.exp(np.linspace(-0.4, 0.4, n))  # the episodes' difficulty, shared
    own = np.exp(rng.normal(0.0, 0.02, n)) if spread is None else spread
    eps = []
    for k in range(n):
        failed = k < round(fail * n)
        eps.append(
            {
                M: 56.57 if failed else float(err * shared[k] * own[k]),
                "rms_feedback_torque_nm": None if failed else fb * float(shared[k]),
                "rms_torque_rate_nm": None if failed else rate * float(shared[k]),
                "failed": failed,
            }
        )
    return {M: err, "failure_rate": fail, "episodes": eps}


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


def test_goals_against_one_declared_reference_with_paired_intervals():
    g = _mod()
    agent = _board({"a": {"agent": _entry(0.08)}, "b": {"agent": _entry(0.5, fb=0.9)},
                    "c": {"agent": _entry(0.1, fail=0.125)}})  # fmt: skip
    ctrl = _board(
        {
            "a": {"ref": _entry(0.10), "c2": _entry(0.05), "base": _entry(0.0805)},
            "b": {"ref": _entry(0.50), "c2": _entry(0.20), "base": _entry(0.25)},
            "c": {"ref": _entry(0.10), "c2": _entry(0.05), "base": _entry(0.1)},
        }
    )
    board = g.merge([agent, ctrl])
    res = g.goals(board, "agent", "ref", "base", held_out=("b", "c"))
    a, b = res["per_scenario"]["a"], res["per_scenario"]["b"]
    # against the declared reference only (c2 is better on both and is never picked)
    assert a["error_ratio"] == pytest.approx(0.8, rel=0.05) and not a["tie"]
    lo, hi = a["error_ratio_ci95"]
    assert lo < a["error_ratio"] < hi and hi < 1.0  # paired: the shared spread cancels
    assert b["feedback_torque_ratio"] == pytest.approx(3.0)
    assert res["per_scenario"]["c"]["agent_failure_rate"] == 0.125
    assert a["worse_than_base"] is False  # 0.08 vs 0.0805: a tie, not worse
    s = res["summary"]
    assert s["scenarios_at_or_below_0.8"] in (0, 1) and s["scenarios_significantly_better"] == 1
    assert s["scenarios_with_failures"] == ["c"]
    assert s["scenarios_worse_than_base"] == ["b"]
    assert s["ratio_ci95"][0] < s["ratio"] < s["ratio_ci95"][1]
    assert s["ratio_trained"] == pytest.approx(a["error_ratio"])  # "b", "c" held out
    md = g.markdown(res)
    assert "| b (held out) |" in md and "`ref`" in md


def test_a_list_of_classical_controllers_to_pick_from_is_refused(tmp_path, monkeypatch):
    g = _mod()
    f = tmp_path / "lb.json"
    import json

    f.write_text(json.dumps(_board({"a": {"agent": _entry(0.1), "ref": _entry(0.1)}})))
    monkeypatch.setattr("sys.argv", ["rl_goals", str(f), "--agent", "agent",
                                     "--classical", "ref,c2"])  # fmt: skip
    with pytest.raises(SystemExit, match="one declared reference"):
        g.main()


def test_leaderboards_of_other_episodes_are_refused():
    g = _mod()
    with pytest.raises(SystemExit, match="seed"):
        g.merge([_board({"a": {}}), _board({"a": {}}, seed=1)])


def test_a_seed_groups_effort_pairs_per_episode_with_a_single_policy():
    """A seed group lists its runs' episodes one run after the other (k x n); its effort per
    episode is the geometric mean over its seeds, n values that pair with the reference's n
    (the first v1 generalist group: 'paired_ratio: 80 and 16 episodes')."""
    g = _mod()
    runs = [_entry(0.05, fb=0.2 * f, rate=0.4 * f) for f in (1.0, 4.0)]  # two seeds
    group = {
        M: 0.05,
        "failure_rate": 0.0,
        "seeds": 2,
        "episodes": [e for r in runs for e in r["episodes"]],
        "episode_scores": [
            float(np.sqrt(a[M] * b[M]))
            for a, b in zip(runs[0]["episodes"], runs[1]["episodes"], strict=True)
        ],
    }
    board = _board({"a": {"agent": group, "ref": _entry(0.1, fb=0.2, rate=0.4)}})
    row = g.goals(board, "agent", "ref", None)["per_scenario"]["a"]
    assert row["feedback_torque_ratio"] == pytest.approx(2.0)  # sqrt(1 x 4)
    assert row["torque_rate_ratio"] == pytest.approx(2.0)
    assert row["error_ratio"] == pytest.approx(0.5, rel=0.05)
