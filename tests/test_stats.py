"""The comparison's statistics (experiments.stats): interval coverage measured on synthetic
data, ties, ranks and the monotone episode score."""

import math

import numpy as np
import pytest
from scipy import integrate, stats

from swm_gym.experiments.stats import (
    FAIL_FACTOR,
    episode_score,
    gmean_ci,
    paired_ratio,
    rank_with_ties,
)

REPLICATES = 4000


def _true_gmean_normal(mu, sd):
    # exp(E[ln X]) for X ~ N(mu, sd) (mu / sd = 8: P(X <= 0) ~ 6e-16)
    f = lambda x: math.log(x) * stats.norm.pdf(x, mu, sd)  # noqa: E731
    val, _ = integrate.quad(f, mu - 7.9 * sd, mu + 12 * sd)  # (0.001, 0.2): the mass
    return math.exp(val)


def _coverage(draw, truth, n):
    rng = np.random.default_rng(12345 + n)
    hit = 0
    for _ in range(REPLICATES):
        ci = gmean_ci(draw(rng, n))["ci95"]
        hit += ci[0] <= truth <= ci[1]
    return hit / REPLICATES


@pytest.mark.parametrize("n", [8, 16])
@pytest.mark.parametrize("dist", ["normal", "lognormal"])
def test_the_95_interval_covers_at_least_93_percent(dist, n):
    """>= 2,000 synthetic replicates (4,000 here) of normal (mu 0.08, sd 0.01) and lognormal
    (sigma 1) samples at n = 8 and 16: the interval covers the statistic's true value (the
    geometric mean) in >= 93 % of them. The percentile bootstrap of the mean it replaced
    covered 88.5 / 92 % (normal) and 74 / 81 % (heavy-tailed)."""
    if dist == "normal":
        truth = _true_gmean_normal(0.08, 0.01)

        def draw(rng, k):
            return rng.normal(0.08, 0.01, k)
    else:
        truth = 1.0  # exp(mu), mu = 0

        def draw(rng, k):
            return rng.lognormal(0.0, 1.0, k)

    cov = _coverage(draw, truth, n)
    assert cov >= 0.93, cov
    assert cov <= 0.97, cov  # not vacuous either


def test_the_old_percentile_bootstrap_undercovers_the_heavy_tail():
    """The measurement that motivated the change (so the test above can fail)."""
    rng = np.random.default_rng(1)
    truth = math.exp(0.5)  # the lognormal's mean
    hit = 0
    for _ in range(400):
        v = rng.lognormal(0.0, 1.0, 8)
        means = v[rng.integers(0, 8, (500, 8))].mean(axis=1)  # the percentile bootstrap
        lo, hi = np.percentile(means, [2.5, 97.5])
        hit += lo <= truth <= hi
    assert hit / 400 < 0.9


def test_deterministic_values_are_marked_not_given_a_zero_width_interval():
    r = gmean_ci([0.505] * 8)
    assert r["deterministic"] and r["ci95"] is None and r["gmean"] == pytest.approx(0.505)
    assert gmean_ci([0.5, 0.6])["deterministic"] is False
    assert gmean_ci([None, None])["gmean"] is None
    with pytest.raises(ValueError, match=">= 0"):
        gmean_ci([0.1, -0.2])


def test_ties_from_paired_intervals():
    rng = np.random.default_rng(3)
    base = rng.lognormal(math.log(0.08), 0.5, 16)  # episode-to-episode spread, shared
    a = base * rng.lognormal(0.0, 0.02, 16)  # a and b differ at the noise level
    b = base * rng.lognormal(0.0, 0.02, 16)
    c = base * 1.3  # 30 % worse on every episode
    assert paired_ratio(a, b)["tie"]
    pc = paired_ratio(c, a)
    assert not pc["tie"] and pc["ratio"] == pytest.approx(1.3, rel=0.05)
    ranks = rank_with_ties({"a": a, "b": b, "c": c})
    assert ranks == {"a": 1, "b": 1, "c": 3}
    # the unpaired view would not separate them: c's interval overlaps a's
    ga, gc = gmean_ci(a)["ci95"], gmean_ci(c)["ci95"]
    assert ga[1] > gc[0]
    with pytest.raises(ValueError, match="same"):
        paired_ratio([1.0], [1.0, 2.0])
    # equal but for rounding: consistently 1e-7 apart, a t interval excludes 1; still a tie
    twin = a * (1 + 1e-7 * (1 + 0.01 * rng.standard_normal(16)))
    near = paired_ratio(twin, a)
    assert near["ci95"][0] > 1.0 and near["tie"]
    assert rank_with_ties({"a": a, "twin": twin, "c": c}) == {"a": 1, "twin": 1, "c": 3}


def test_a_failure_always_scores_worse_than_any_survival():
    W = 20.0
    worst_survivor = math.hypot(2 * W, 2 * W)  # both axes at +W, the target at -W
    fail = episode_score(0.01, True, W)
    assert fail == FAIL_FACTOR * W >= worst_survivor
    assert episode_score(26.0, False, W) == 26.0 < fail


def test_the_scenario_score_weighs_every_scenario_the_same():
    from swm_gym.experiments.stats import scenario_score, validation_key

    a = {"small": [0.02, 0.02], "large": [20.0, 20.0]}
    b = {"small": [0.04, 0.04], "large": [10.0, 10.0]}  # 2x worse on one, 2x better on other
    assert scenario_score(a) == pytest.approx(scenario_score(b))
    assert scenario_score(a) == pytest.approx(math.sqrt(0.02 * 20.0))
    assert scenario_score({"x": []}) is None
    assert validation_key(0.0, 9.0) < validation_key(0.01, 0.1)  # failing never wins
