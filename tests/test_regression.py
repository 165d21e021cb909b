"""No behaviour change across the re-layout (issue 9): the same seeds give the same rollouts,
harness metrics and paper numbers as the 0.1.0 layout, recorded before the move by
``scripts/record_regression.py`` into ``tests/data/regression_v0_1.json``.

Tolerances: the kernel allows FMA contraction, and two runs of the *same* code in two
processes differ by up to ~1e-9 in the last digits (array alignment decides which operations
contract; measured: rollouts 5e-10 absolute, metrics 1e-11 relative). The checks below allow
1e-7 on rollouts, far below any physical effect (1e-7 rad = 6e-6 deg) and far above that noise.
Fig. 8 is the exception, stated in its test: it now runs through the env instead of a second
numpy simulation loop.

The harness metrics are closed-loop statistics over 300 control periods (maxima and means of
steady-state errors in degrees, some of them near zero), and two last-bit sources feed them
that the rollouts above do not see: numba's cache-loaded code differs from freshly compiled code
in the last bit under the fast-math flags (CHANGELOG.md, "History: speed measurements"), and
the classical controllers' default backend is the compiled act (control's _nb twins, equal
to the numpy reference to 1e-9 per act, tested in test_controllers_compiled.py). Closed loops
grow those bits. Measured against the reference with cache-loaded code (the worse case): at
most 2.8e-5 relative on a 6e-4 deg offset (1.6e-8 deg absolute), 5.4e-7 deg absolute on any
metric. The harness check therefore allows 1e-7 deg plus 1e-5 relative, still far below sensor noise
(0.01 deg here) and any physical effect; the measured spread uses at most 0.29 of it (the
PPO-residual agent's mean offset on paper_fig9).

Deliberate changes since 0.1.0 are compared with the old behaviour switched back on
(``record_regression.v0_1_controllers``): the predictive PIDs on an observer predict with 2
RK4 substeps per 1 ms instead of 4 (issue 14); what that changes is measured by
``scripts/observer_substeps.py`` and held by
``test_controllers_compiled.py::test_the_predictive_pids_coarser_prediction_changes_little``.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
REF = json.loads((ROOT / "tests" / "data" / "regression_v0_1.json").read_text())
sys.path.insert(0, str(ROOT / "scripts"))
import record_regression as R  # noqa: E402

sys.path.pop(0)


def _close(new, ref, rtol, atol, path=""):
    if isinstance(ref, dict):
        assert set(new) >= set(ref), f"{path}: keys {sorted(set(ref) - set(new))} missing"
        for k in ref:
            _close(new[k], ref[k], rtol, atol, f"{path}/{k}")
    elif isinstance(ref, list | tuple) and ref and isinstance(ref[0], str | dict):
        assert len(new) == len(ref), path
        for i, (a, b) in enumerate(zip(new, ref, strict=True)):
            _close(a, b, rtol, atol, f"{path}[{i}]")
    elif isinstance(ref, list | tuple):
        a, b = np.asarray(new, dtype=float), np.asarray(ref, dtype=float)
        assert a.shape == b.shape, f"{path}: shape {a.shape} != {b.shape}"
        np.testing.assert_allclose(a, b, rtol=rtol, atol=atol, err_msg=path)
    elif isinstance(ref, float) or isinstance(new, float):
        assert new is not None and ref is not None, f"{path}: {new} vs {ref}"
        np.testing.assert_allclose(new, ref, rtol=rtol, atol=atol, err_msg=path)
    else:
        assert new == ref, f"{path}: {new!r} != {ref!r}"


def test_single_env_rollouts_unchanged():
    _close(R.single_rollouts(), REF["single"], rtol=1e-7, atol=1e-7)


def test_vector_env_rollout_unchanged():
    _close(R.vector_rollout(), REF["vector"], rtol=1e-7, atol=1e-7)


@pytest.mark.slow
def test_harness_metrics_unchanged():
    _close(R.harness_metrics(), REF["harness"], rtol=1e-5, atol=1e-7)


@pytest.mark.slow
def test_paper_numbers_unchanged():
    new = R.paper_numbers()
    ref = REF["paper"]
    for k in ("table1", "table4", "table5", "eigenvalues", "torque_curve", "fig7"):
        _close(new[k], ref[k], rtol=1e-9, atol=1e-12, path=k)
    _close(new["table8"], ref["table8"], rtol=1e-6, atol=1e-9, path="table8")
    _close(new["table8_fine"], ref["table8_fine"], rtol=1e-6, atol=1e-9, path="table8_fine")
    # Fig. 8 ran in a second numpy loop (exact g, its own sensor-noise stream); it now runs
    # through the env (the kernel's tabulated g, the env's noise blocks). Full-state
    # controllers agree to 1e-4 deg; the orientation-only ones see other noise samples, so
    # they are compared without noise (test_fig8_through_the_env_is_the_old_loop_noiseless).
    for c, r in ref["fig8_steady"].items():
        if "observer" in c:
            continue
        n = new["fig8_steady"][c]
        for key in ("max_alpha_deg", "max_beta_deg", "offset_alpha_deg", "offset_beta_deg"):
            assert abs(n[key] - r[key]) <= 1e-4, (c, key, n[key], r[key])
        np.testing.assert_allclose(
            new["fig8_alpha_deg"][c], ref["fig8_alpha_deg"][c], atol=1e-4, err_msg=c
        )


@pytest.mark.slow
def test_fig8_through_the_env_is_the_old_loop_noiseless():
    """Every Fig. 8 controller, sensor noise off, from rest through the start of the spin-up:
    the env-based run equals the deleted numpy loop of 0.1.0 (recorded from that commit into
    regression_v0_1_fig8_noiseless.json) to 1e-5 deg (measured <= 3e-6: tabulated vs exact
    g(c) in the torque model)."""
    from swm_gym.experiments.reproduce import fig8_run
    from swm_gym.physics.params import default

    ref = json.loads((ROOT / "tests" / "data" / "regression_v0_1_fig8_noiseless.json").read_text())
    for c, r in ref["fig8"].items():
        with R.v0_1_controllers():
            new = fig8_run(
                default(),
                c,
                ref["t_rest_s"],
                ref["t_total_s"],
                sensor_noise_deg=0.0,
                **R._privileged(),
            )
        for key in ("alpha_deg", "beta_deg"):
            np.testing.assert_allclose(new[key], r[key], atol=1e-5, err_msg=f"{c} {key}")


@pytest.mark.parametrize("scenario", ["amp_0.5", "spin_375rpm"])
def test_the_published_v1_leaderboard_reproduces_bit_for_bit(scenario):
    """The quick suite's leaderboard on SWM-v1 (docs/bench_quick_v1_leaderboard.json, 16
    episodes from seed 2000000): its first two episodes of four classical controllers, run
    again through the harness, give the recorded errors exactly (a refactor of the kernels
    that moved one bit of a step fails here)."""
    from swm_gym.experiments.harness import evaluate, make_policies
    from swm_gym.experiments.suite import load_suite

    board = json.loads((ROOT / "docs" / "bench_quick_v1_leaderboard.json").read_text())
    _, scenarios = load_suite("quick", scenario)
    names = "ol,pid-scheduled,lqr,mpc"
    res = evaluate(make_policies(names, scenarios[0]), scenarios[0], 2, board["seed"])
    for name in names.split(","):
        got = [e["rms_error_deg"] for e in res["policies"][name]["episodes"]]
        want = [
            e["rms_error_deg"]
            for e in board["scenarios"][scenario]["policies"][name]["episodes"][:2]
        ]
        assert got == want, name
