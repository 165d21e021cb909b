"""``swm-gym benchmark``: suites as package data, validation, ranks within information
groups, the leaderboard files (issue 11)."""

import json

import pytest

from swm_gym.experiments.suite import load_suite, run_benchmark, suite_names, write_leaderboard

TINY = """
name: tiny
defaults: {env_id: SWM-v0, episode_steps: 200, steady_window_s: 0.1}  # the ranking rules on v0
scenarios:
  - {name: a, env_kwargs: {disturbance: mixed, disturbance_max: 0.2}}
  - {name: b, env_kwargs: {target_deg: [5.0, 0.0], disturbance: null, init_tilt_deg: 0.0}}
"""


def test_shipped_suites_load_and_span_the_axes():
    assert {"standard", "quick"} <= set(suite_names())
    name, scs = load_suite("standard")
    kw = {s.name: s.env_kwargs for s in scs}
    assert name == "standard" and len(scs) >= 15
    assert {0.05, 0.2, 0.5} <= {k.get("disturbance_max") for k in kw.values()}
    assert any(k.get("disturbance_freq_hz", [0, 0])[1] > 88 for k in kw.values())  # the mode
    assert any(k.get("spin_level") == 2 for k in kw.values())
    assert any((k.get("randomize") or {}).get("curve_scale") == 0.3 for k in kw.values())
    assert any(k.get("target_deg") == [18.0, 0.0] for k in kw.values())
    assert any(k.get("control_period") == 0.00025 for k in kw.values())


def test_bad_suites_are_errors(tmp_path):
    with pytest.raises(ValueError, match="not found"):
        load_suite("nope")
    p = tmp_path / "s.yaml"
    p.write_text("name: x\nscenarios:\n  - {name: a, env_kwargs: {spinlevel: 2}}\n")
    with pytest.raises(ValueError, match="scenario 'a'.*unknown option"):
        load_suite(str(p))
    p.write_text("name: x\nscenario: []\n")
    with pytest.raises(ValueError, match="keys"):
        load_suite(str(p))


def test_tiny_benchmark_ranks_within_groups_and_writes_the_leaderboard(tmp_path):
    suite = tmp_path / "tiny.yaml"
    suite.write_text(TINY)
    board = run_benchmark("spin-only,pid,pd-observer", str(suite), episodes=2, seed=5)
    assert board["groups"] == {
        "spin-only": "full state",
        "pid": "full state",
        "pd-observer": "orientation-only",
    }
    for sc in board["scenarios"].values():
        p = sc["policies"]
        assert p["pid"]["rank"] == 1 and p["spin-only"]["rank"] == 2  # pid holds, spin-only not
        assert p["pd-observer"]["rank"] == 1  # alone in its group
        # b repeats one episode (no disturbance, fixed target, v0's exact state): marked
        det = p["pid"]["rms_error_penalized_deg_deterministic"]
        assert det == (sc["scenario"]["name"] == "b")
        assert (p["pid"]["rms_error_penalized_deg_gmean_ci95"] is None) == det
        assert "clean_rms_error_deg" in p["pid"] and len(p["pid"]["episodes"]) == 2
    assert board["overall"]["pid"]["mean_rank"] == 1.0
    files = write_leaderboard(board, tmp_path / "out")
    data = json.loads((tmp_path / "out" / "leaderboard.json").read_text())
    assert data["suite"] == "tiny" and data["version"] and "_traces" not in data
    md = (tmp_path / "out" / "leaderboard.md").read_text()
    assert "## full state" in md and "## orientation-only" in md and "| 1 | pid |" in md
    for f in files:
        assert f.stat().st_size > 0, f


def test_suite_scenario_selection():
    from swm_gym.experiments.suite import load_suite

    _, phys = load_suite("standard", "physical_*")
    assert [s.name for s in phys] == [
        "physical_amp_0.2",
        "physical_ideal_currents",
        "physical_latency",
        "physical_375rpm",
    ]
    assert all(s.env_id == "SWMPhysical-v0" for s in phys)
    _, two = load_suite("standard", "amp_0.05, physical_latency")
    assert [s.name for s in two] == ["amp_0.05", "physical_latency"]
    with pytest.raises(ValueError, match="matches no scenario"):
        load_suite("standard", "bogus*")


def test_a_seed_groups_interval_is_its_geometric_means():
    """A seed group's geometric mean gets its own two-level interval; the arithmetic mean's
    need not contain it (the first v1 generalist's board showed 0.02605 [0.0257, 0.0305],
    and matplotlib refused the negative error bar)."""
    from swm_gym.experiments.leaderboard import _ci, _gm_ci
    from swm_gym.experiments.metrics import iqm_ci_over_runs
    from swm_gym.experiments.numbers import num
    from swm_gym.experiments.stats import RANK_METRIC, gmean_ci
    from swm_gym.experiments.suite import _gmean_ci_over_runs

    # three seeds, each with two bad episodes in 16: the mean sits well above the geometric mean
    runs = [[0.02] * 14 + [0.5, 0.4], [0.021] * 14 + [0.45, 0.3], [0.019] * 14 + [0.6, 0.35]]
    g = gmean_ci([v for r in runs for v in r])["gmean"]
    mean_ci = iqm_ci_over_runs(runs, trim=0.0)
    assert not mean_ci[0] <= g <= mean_ci[1]  # the case that was drawn wrong
    lo, hi = _gmean_ci_over_runs(runs)
    assert lo <= g <= hi
    entry = {RANK_METRIC: 0.1, f"{RANK_METRIC}_ci95": mean_ci, f"{RANK_METRIC}_gmean": g,
             f"{RANK_METRIC}_gmean_ci95": [lo, hi]}  # fmt: skip
    assert _gm_ci(entry, g) == (lo, hi)
    assert _ci(entry, RANK_METRIC) == f"{num(g)} [{num(lo)}, {num(hi)}]"
    old = {k: v for k, v in entry.items() if not k.endswith("_gmean_ci95")}  # an older board
    assert _gm_ci(old, g) == (g, g) and _ci(old, RANK_METRIC) == num(g)


def test_leaderboards_of_the_same_episodes_merge_into_one_ranking(tmp_path):
    """experiments.suite.merge_boards (scripts/rerank_leaderboard.py and rl_goals.py with
    several boards): agents and controllers run apart on the same episodes rank as one
    board, and so do a suite's scenarios run apart; other episodes, a cell twice or a board
    with a policy missing from a scenario are refused."""
    from swm_gym.experiments.suite import merge_boards, rerank

    suite = tmp_path / "tiny.yaml"
    suite.write_text(TINY)
    a = run_benchmark("spin-only", str(suite), episodes=2, seed=5)
    b = run_benchmark("pid", str(suite), episodes=2, seed=5)
    board = rerank(merge_boards([json.loads(json.dumps(x, default=str)) for x in (a, b)]))
    for sc in board["scenarios"].values():
        p = sc["policies"]
        assert p["pid"]["rank"] == 1 and p["spin-only"]["rank"] == 2
    c = run_benchmark("pd", str(suite), episodes=2, seed=6)
    with pytest.raises(ValueError, match="seed"):
        merge_boards([a, c])
    with pytest.raises(ValueError, match="more than one"):
        merge_boards([a, a])
    # the scenarios split over runs: pid's first scenario from one board, its others from another
    a2, b2 = (json.loads(json.dumps(x, default=str)) for x in (a, b))
    names = list(b2["scenarios"])
    assert len(names) >= 2
    head = {**b2, "scenarios": {names[0]: b2["scenarios"][names[0]]}}
    tail = {**b2, "scenarios": {n: b2["scenarios"][n] for n in names[1:]}}
    split = rerank(merge_boards([a2, tail, head]))
    assert list(split["scenarios"]) == list(a2["scenarios"])  # the first board's order
    whole = rerank(merge_boards([a2, b2]))
    for n in names:
        for pol in ("pid", "spin-only"):
            got = split["scenarios"][n]["policies"][pol]
            want = whole["scenarios"][n]["policies"][pol]
            assert got["rank"] == want["rank"] and got["episodes"] == want["episodes"]
    with pytest.raises(ValueError, match="differ in their scenarios"):
        merge_boards([a2, tail])  # pid lacks the first scenario
