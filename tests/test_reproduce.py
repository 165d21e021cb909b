"""`swm-gym reproduce`: a fast subset, the JSON schema and the exact numbers."""

import json
import math

import numpy as np
import pytest

from swm_gym.cli import main

pytestmark = pytest.mark.slow  # end-to-end reproduce run (make test-fast skips it)


@pytest.fixture(scope="module")
def paper(tmp_path_factory):
    out = tmp_path_factory.mktemp("reproduce")
    assert main(["reproduce", "--out", str(out), "--fast"]) == 0
    return out, json.loads((out / "paper.json").read_text())


def test_schema(paper):
    out, res = paper
    assert {"table1", "table4", "table5", "eigenvalues", "table8", "torque_curve"} <= set(res)
    assert set(res["eigenvalues"]) == {"pd", "observer"}
    for k in ("pd", "observer"):
        ev = res["eigenvalues"][k]
        assert len(ev) == 6 and all(len(z) == 2 for z in ev)
    t8 = res["table8"]
    assert {"ol", "pd", "pd_observer", "paper"} <= set(t8)
    for k in ("ol", "pd", "pd_observer"):
        assert {"alpha_deg", "beta_deg"} <= set(t8[k])
        assert all(isinstance(t8[k][a], float) for a in ("alpha_deg", "beta_deg"))
    # the published values, per controller
    assert t8["paper"] == {
        "ol": {"alpha_deg": 0.24, "beta_deg": 0.19},
        "pd": {"alpha_deg": 0.20, "beta_deg": 0.07},
        "pd_observer": {"alpha_deg": 0.05, "beta_deg": 0.04},
    }
    # issue 30's Table 8 goal for the full state at the env's 1 ms period: below the paper's OL
    # and PD values on both axes (measured 0.014 / 0.020 deg)
    for ref in ("ol", "pd"):
        assert t8["pid_kalman"]["alpha_deg"] < t8["paper"][ref]["alpha_deg"]
        assert t8["pid_kalman"]["beta_deg"] < t8["paper"][ref]["beta_deg"]
    tc = res["torque_curve"]
    assert len(tc["phi_deg"]) == len(tc["torque_nm_per_a"]) > 100
    assert (out / "paper.md").read_text().startswith("# The paper, reproduced")
    for f in res["figures"]:
        assert (out / f).stat().st_size > 10_000, f


def test_exact_numbers(paper):
    _, res = paper
    assert res["table1"] == [
        "NSNSN", "NSNSS", "NSNNS", "NSSNS", "NNSNS", "SNSNS", "SNSNN", "SNSSN", "SNNSN", "SSNSN",
    ]  # fmt: skip
    t4 = {r["n"]: r for r in res["table4"]}
    assert t4[1]["sequence"] == list(range(1, 11))
    assert t4[3]["sequence"] == [1, 4, 7, 10, 3, 6, 9, 2, 5, 8]
    assert t4[5]["sequence"] == [1, 6]
    assert [t4[n]["psi_deg"] for n in range(1, 6)] == [9, 18, 27, 36, 45]
    assert [round(r["spin_rpm"]) for r in res["table5"]] == [1500, 3000, 4500, 6000, 7500]
    assert [round(r["omega_s_rad_s"]) for r in res["table5"]] == [628, 1257, 1885, 2513, 3142]
    ours = {k: sorted((round(re, 2), round(abs(im), 2)) for re, im in v)
            for k, v in res["eigenvalues"].items()}  # fmt: skip
    assert ours["pd"] == sorted([(-0.98, 31.52)] * 2 + [(-0.02, 0.73)] * 2 + [(-0.5, 4.77)] * 2)
    obs = sorted((round(re / 100, 2), round(abs(im) / 100, 2))
                 for re, im in res["eigenvalues"]["observer"])  # fmt: skip
    assert obs == sorted([(-1.34, 0.49)] * 2 + [(-3.66, 0.18)] * 2 + [(-3.62, 0.0), (-1.38, 0.0)])
    phi = np.asarray(res["torque_curve"]["phi_deg"])
    f = np.asarray(res["torque_curve"]["torque_nm_per_a"])
    assert phi[np.argmax(f)] == pytest.approx(10.0, abs=0.25)
    assert f.max() == pytest.approx(1.557, abs=2e-3)
    # Fig. 8: OL from gamma = 30 deg at rest moves toward alpha = 5 deg even in the short run
    assert res["fig8"]["ol"]["alpha_deg"][-1] == pytest.approx(5.0, abs=0.5)


def test_linear_reading_converges_to_the_static_pd_deflection():
    """The paper's linear model with unit inertia: PD and PD + the paper's observer both
    settle at Q/Kp = 0.05/23 rad = 0.1246 deg (the slow -0.02 +- 0.73j mode decays over ~50 s),
    so in that model the observer cannot beat PD: the ordering the paper prints needs
    something the linear model lacks (the disturbance estimate of the ESO reading)."""
    from swm_gym.experiments.reproduce import linear_reading
    from swm_gym.physics.params import default

    r = linear_reading(default(), duration=400.0, window=20.0, dt=0.02)
    static = math.degrees(0.05 / 23.0)
    assert r["pd"]["alpha_deg"] == pytest.approx(static, rel=0.01)
    assert r["pd_observer"]["alpha_deg"] == pytest.approx(static, rel=0.01)
    assert r["ol"] is None
    short = linear_reading(default())
    assert 0.05 < short["pd"]["peak_alpha_deg"] < 0.5  # the paper's magnitude within seconds


@pytest.mark.slow
def test_table8_readings_say_which_inequalities_hold_and_which_reading_is_faithful():
    """Table 8's readings, honestly (docs/controllers.md): the ESO at 0.1 ms, not the paper's
    observer, beats PD by a factor > 2 and is within 3x of every printed value, but its
    OL >= PD holds by less than TABLE8_TIE_DEG (PD adds nearly nothing to OL): a tie, so it
    reproduces no ordering. The paper's observer as written at 0.1 ms is worse than PD (the
    PD >= PD + observer inequality fails). Only faithful readings may be called
    reproductions."""
    from swm_gym.experiments.reproduce import (
        TABLE8_READINGS,
        TABLE8_TIE_DEG,
        _reading_verdict,
        table8_runs,
    )

    assert TABLE8_READINGS["paper_gains_eso_0.1ms"]["faithful"] is False
    assert next(iter(TABLE8_READINGS)) == "paper_observer_0.1ms"  # as written, first
    rd = TABLE8_READINGS["paper_gains_eso_0.1ms"]
    rows, _, _ = table8_runs(2000, rd["control_period"], rd["policies"])
    v = _reading_verdict(rows)
    assert v["within_3x"] and not v["ordered"], (rows, v)
    ineq = v["inequalities"]
    for ax in ("alpha", "beta"):
        assert ineq[f"PD >= PD + obs. ({ax})"]["verdict"] == "holds"
    assert ineq["OL >= PD (alpha)"]["verdict"] == "tie"
    assert abs(ineq["OL >= PD (alpha)"]["margin_deg"]) < TABLE8_TIE_DEG
    assert rows["pd_observer"]["alpha_deg"] < 0.5 * rows["pd"]["alpha_deg"]
    rd = TABLE8_READINGS["paper_observer_0.1ms"]
    rows, _, _ = table8_runs(2000, rd["control_period"], rd["policies"])
    v = _reading_verdict(rows)
    assert not v["ordered"]
    assert v["inequalities"]["PD >= PD + obs. (alpha)"]["verdict"] == "fails", v
    shipped = TABLE8_READINGS["as_shipped"]
    rows, _, _ = table8_runs(2000, shipped["control_period"], shipped["policies"])
    assert not _reading_verdict(rows)["within_3x"]
