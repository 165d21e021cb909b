"""The benchmark's metrics on cases with known answers (issue 11): effort where it is spent,
bootstrap intervals, paired differences, failures folded in, settling, the clean run."""

import numpy as np
import pytest

from swm_gym.experiments.harness import Scenario, evaluate, make_policies
from swm_gym.experiments.metrics import paired
from swm_gym.experiments.policies import SpinOnly

CLEAN5 = {"target_deg": (5.0, 0.0), "disturbance": None, "init_tilt_deg": 0.0}


def _sc(**kw):
    # on v0: these check the metrics' definitions with v0's exact full state (v1's sensor
    # model would add its noise to every number here)
    base = {
        "name": "t",
        "env_id": "SWM-v0",
        "env_kwargs": dict(CLEAN5),
        "episode_steps": 300,
        "steady_window_s": 0.1,
    }
    return Scenario(**{**base, **kw})


def test_spin_only_spends_no_inclination_current_and_ol_no_feedback_torque():
    sc = _sc()
    res = evaluate([SpinOnly(), *make_policies(["ol", "pid"], sc)], sc, episodes=2, seed=0)
    m = res["policies"]
    # the switching law alone: u = u_spin exactly, no torque requested
    assert m["spin-only"]["rms_inclination_current_a"] == 0.0
    assert m["spin-only"]["rms_torque_rate_nm"] == 0.0
    # ...so its "feedback torque" is the whole feed-forward it leaves out (about 3 N m at 5 deg)
    assert 1.0 < m["spin-only"]["rms_feedback_torque_nm"] < 5.0
    # the open loop requests exactly the feed-forward: no feedback torque (up to the float32
    # rounding of the observations it computes it from: ~3e-8 of 3 N m)
    assert m["ol"]["rms_feedback_torque_nm"] < 1e-6
    assert m["ol"]["rms_inclination_current_a"] > 0.1  # it does spend inclination current
    # the feedback controller adds torque beyond the feed-forward, and changes it every period
    assert m["pid"]["rms_feedback_torque_nm"] > 1e-3 and m["pid"]["rms_torque_rate_nm"] > 0
    # the spin-dominated copper loss barely moves: the reason it is no effort metric
    assert abs(m["ol"]["rms_current_a"] - m["spin-only"]["rms_current_a"]) < 0.2


def test_paired_difference_of_a_policy_with_itself_is_zero():
    sc = _sc(env_kwargs={"disturbance": "mixed"})
    a = make_policies(["pd-tuned"], sc)[0]
    b = make_policies(["pd-tuned"], sc)[0]
    b.name = "pd-tuned-again"
    res = evaluate([a, b], sc, episodes=4, seed=3)
    d = res["paired"]["rms_error_penalized_deg"]["pd-tuned"]["pd-tuned-again"]
    assert d["ratio"] == 1.0 and d["ci95"] is None and d["tie"] and d["episodes"] == 4
    # against another policy: the geometric mean of the per-episode ratios, its paired
    # t interval on log ratios, and a tie only where that interval contains 1
    res2 = evaluate(make_policies(["ol", "pid"], sc), sc, episodes=4, seed=3)
    p = paired(res2)["ol"]["pid"]
    e_ol = [e["rms_error_penalized_deg"] for e in res2["policies"]["ol"]["episodes"]]
    e_pid = [e["rms_error_penalized_deg"] for e in res2["policies"]["pid"]["episodes"]]
    assert p["ratio"] == pytest.approx(np.exp(np.mean(np.log(np.divide(e_ol, e_pid)))))
    assert p["ci95"][0] <= p["ratio"] <= p["ci95"][1]
    assert p["tie"] == (p["ci95"][0] <= 1.0 <= p["ci95"][1])


class _Push:
    """Drives the rotor out of the workspace in a few tens of steps."""

    name = "push"

    def init_state(self, num_envs):
        return ()

    def act(self, obs, state):
        return np.ones((obs.shape[0], 2)), state


def test_failures_are_folded_into_the_penalized_error():
    sc = _sc(env_kwargs={"disturbance": None}, external_torque=(8.0, 0, 0), steady_window_s=0.1)
    m = evaluate([_Push(), SpinOnly()], sc, episodes=2, seed=0)["policies"]
    assert m["push"]["failure_rate"] == 1.0
    assert m["push"]["rms_error_deg"] is None  # survivors only: nobody survived
    # a failed episode scores 2 sqrt(2) x the workspace bound (20 deg): above any survival
    assert m["push"]["rms_error_penalized_deg"] == pytest.approx(2 * np.sqrt(2) * 20.0)
    assert m["push"]["rms_error_penalized_deg_gmean"] == pytest.approx(2 * np.sqrt(2) * 20.0)
    assert m["push"]["rms_error_penalized_deg_deterministic"]
    assert all(e["failed"] and e["rms_error_deg"] is None for e in m["push"]["episodes"])
    assert len(m["spin-only"]["episodes"]) == 2


def test_settling_is_the_last_entry_into_the_band_and_never_settled_is_counted():
    sc = _sc(episode_steps=400, settle_band_deg=0.1)
    m = evaluate([SpinOnly(), *make_policies(["pid"], sc)], sc, episodes=2, seed=0)["policies"]
    assert m["spin-only"]["settling_time_s"] is None  # 5 deg off, never in the band
    assert m["spin-only"]["never_settled_fraction"] == 1.0
    assert m["pid"]["never_settled_fraction"] == 0.0 and 0 < m["pid"]["settling_time_s"] < 0.4


def test_clean_run_attributes_the_error_to_the_disturbance():
    """Under a 0.3 N m constant torque the open loop deflects (no rejection); with it off the
    same episodes leave only the stepping ripple: the disturbance-attributable error is the
    difference in quadrature, and the clean error is the policy's own."""
    sc = _sc(external_torque=(0.3, 0.0, 0.0), episode_steps=600, steady_window_s=0.2)
    res = evaluate(make_policies(["ol"], sc), sc, episodes=1, seed=0, clean=True)
    m = res["policies"]["ol"]
    e, c = m["rms_error_deg"], m["clean_rms_error_deg"]
    assert c < e and m["disturbance_rms_error_deg"] == pytest.approx(np.sqrt(e * e - c * c))
    assert res["version"] and res["seeds"] == [0] and "machine" in res


def test_error_and_effort_are_on_the_same_named_windows():
    """Steady (the last steady_window_s) and transient (the periods before it): the error and
    every effort metric on both, recomputed here from the recorded traces."""
    sc = _sc(env_kwargs={"disturbance": "mixed", "disturbance_max": 0.3}, episode_steps=300,
             steady_window_s=0.1)  # fmt: skip
    res = evaluate(make_policies(["pid"], sc), sc, episodes=2, seed=1)
    m, rec = res["policies"]["pid"], res["_traces"]["pid"]
    w = round(0.1 / rec.dt)
    T = rec.T_d.shape[0]
    fb = np.linalg.norm(rec.T_d - rec.T_ff, axis=-1)
    rate = np.linalg.norm(np.diff(rec.T_d, axis=0), axis=-1)
    err = np.degrees(np.hypot(*(rec.ang - rec.tgt).transpose(2, 0, 1)))
    for ep, row in enumerate(m["episodes"]):

        def rms(x):
            return float(np.sqrt(np.mean(x**2)))

        assert row["rms_feedback_torque_nm"] == pytest.approx(rms(fb[T - w :, ep]))
        assert row["rms_feedback_torque_transient_nm"] == pytest.approx(rms(fb[: T - w, ep]))
        assert row["rms_torque_rate_nm"] == pytest.approx(rms(rate[T - w - 1 :, ep]))
        assert row["rms_torque_rate_transient_nm"] == pytest.approx(rms(rate[: T - w - 1, ep]))
        assert row["rms_error_deg"] == pytest.approx(rms(err[T - w :, ep]))
        assert row["rms_error_transient_deg"] == pytest.approx(rms(err[: T - w, ep]))
        assert row["rms_inclination_current_a"] == pytest.approx(
            float(np.sqrt(np.mean(rec.inc2[T - w :, ep])))
        )
    assert m["rms_feedback_torque_transient_nm_gmean"] is not None
