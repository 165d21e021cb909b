"""Aggregates across scenarios (experiments.aggregate, rliable): normalization against the
references (the open loop, the best classical controller by the declared rule), the
stratified bootstrap's intervals, probability of improvement."""

import math

import numpy as np
import pytest

pytest.importorskip("rliable")

from swm_gym.experiments.aggregate import aggregates, normalized_scores, reference


def _board(rng, episodes=8):
    """Three scenarios of very different scales (0.02 / 0.5 / 5 deg): ol, the reference,
    an agent twice as good as the reference everywhere, one twice as bad, one that fails
    half of one scenario's episodes."""
    ref = "ref"
    scenarios = {}
    for s, scale in (("a", 0.02), ("b", 0.5), ("c", 5.0)):
        base = scale * rng.lognormal(0.0, 0.2, episodes)
        pols = {
            "ol": 10 * base,
            ref: base,
            "good": 0.5 * base,
            "bad": 2.0 * base,
            "flaky": base.copy(),
        }
        if s == "b":
            pols["flaky"][: episodes // 2] = 2 * math.sqrt(2) * 20.0  # failed episodes
        scenarios[s] = {
            "policies": {
                n: {"episodes": [{"rms_error_penalized_deg": float(v)} for v in x]}
                for n, x in pols.items()
            }
        }
    groups = dict.fromkeys(scenarios["a"]["policies"], "full state")
    # the three made-up policies are agents: the classical reference by the rule is "ref"
    trained = dict.fromkeys(("good", "bad", "flaky"), "SWM-v1")
    return {"groups": groups, "scenarios": scenarios, "trained_on": trained}


def test_normalized_scores_put_the_references_at_0_and_1():
    board = _board(np.random.default_rng(0))
    norm, scen = normalized_scores(board, "full state")
    assert scen == ["a", "b", "c"]
    ref = "ref"
    assert reference(board, "full state") == "ref"
    for j in range(3):  # the geometric means over episodes sit at 0 and 1 exactly
        assert np.mean(norm["ol"][:, j]) == pytest.approx(0.0, abs=1e-12)
        assert np.mean(norm[ref][:, j]) == pytest.approx(1.0, abs=1e-12)
    assert np.all(norm["good"] > norm[ref]) and np.all(norm["bad"] < norm[ref])


def test_aggregates_order_the_policies_and_count_failures():
    agg = aggregates(_board(np.random.default_rng(1)))["full state"]
    p = agg["policies"]
    ref = "ref"
    assert agg["reference"] == ref and agg["lower"] == "ol"
    assert p["good"]["ratio"] == pytest.approx(0.5, rel=1e-9)  # exactly half, every episode
    assert p["bad"]["ratio"] == pytest.approx(2.0, rel=1e-9)
    for m in p.values():
        for key in ("iqm", "mean", "ratio"):
            lo, hi = m[f"{key}_ci95"]
            assert lo <= m[key] + 1e-12 and m[key] <= hi + 1e-12
    assert p["good"]["iqm"] > p[ref]["iqm"] > p["bad"]["iqm"] > p["ol"]["iqm"]
    assert p["good"]["p_improvement"] == 1.0 and p["bad"]["p_improvement"] == 0.0
    assert p[ref]["p_improvement"] is None
    # half the episodes of one scenario failed: worse than the reference on the mean and the
    # ratio (the IQM trims, which is why the mean and the ratio are shown beside it)
    assert p["flaky"]["mean"] < p[ref]["mean"] and p["flaky"]["ratio"] > 1.5
    again = aggregates(_board(np.random.default_rng(1)))["full state"]
    assert again == agg  # seeded bootstrap


def test_no_aggregates_without_the_references():
    board = _board(np.random.default_rng(2))
    for sc in board["scenarios"].values():
        del sc["policies"]["ol"]
    del board["groups"]["ol"]
    assert aggregates(board) == {}  # no open loop
    board = _board(np.random.default_rng(2))
    board["trained_on"]["ref"] = "SWM-v1"
    assert reference(board, "full state") is None and aggregates(board) == {}  # no classical


def test_the_reference_is_the_best_classical_controller_over_the_suite():
    board = _board(np.random.default_rng(3))
    del board["trained_on"]["good"]  # now a classical controller, better than "ref"
    assert reference(board, "full state") == "good"
    agg = aggregates(board)["full state"]
    assert agg["reference"] == "good" and agg["policies"]["good"]["ratio"] == 1.0
    assert agg["policies"]["ref"]["ratio"] == pytest.approx(2.0, rel=1e-9)
