"""What ``swm-gym reproduce`` compares with and runs: the paper's printed numbers (its
eigenvalues and Table 8) and the policies and readings of each reproduced table and figure
(docs/controllers.md, "Table 8: the readings")."""

from __future__ import annotations

from typing import Any

__all__ = [
    "FIG8_POLICIES",
    "FINE_PERIOD",
    "FINE_POLICIES",
    "PAPER_EIGENVALUES",
    "PAPER_TABLE8",
    "TABLE8_POLICIES",
    "TABLE8_READINGS",
    "TABLE8_TIE_DEG",
]

# "Feedback Control" (printed to two decimals; observer x 100)
PAPER_EIGENVALUES = {
    "pd": [
        [-0.98, -31.52],
        [-0.98, 31.52],
        [-0.02, -0.73],
        [-0.02, 0.73],
        [-0.50, -4.77],
        [-0.50, 4.77],
    ],
    "observer": [
        [-134.0, -49.0],
        [-134.0, 49.0],
        [-366.0, -18.0],
        [-366.0, 18.0],
        [-362.0, 0.0],
        [-138.0, 0.0],
    ],
}


PAPER_TABLE8 = {
    "alpha_deg": {"ol": 0.24, "pd": 0.20, "pd_observer": 0.05},
    "beta_deg": {"ol": 0.19, "pd": 0.07, "pd_observer": 0.04},
}


# Table 8 rows: the paper's three, then ours beyond the paper
TABLE8_POLICIES = {
    "ol": "ol",
    "pd": "pd",
    "pd_observer": "pd-observer",
    "pd_tuned": "pd-tuned",
    "pd_tuned_observer": "pd-tuned-observer",
    "pid": "pid",
    "pid_observer": "pid-observer",
    "pid_kalman": "pid-kalman",
    "pid_kalman_observer": "pid-kalman-observer",
    "pid_kalman_observer_constant": "pid-kalman-observer-constant",
}


FINE_POLICIES = ("ol", "pd", "pd_observer", "pid")


# Table 8's readings (docs/controllers.md, "Table 8: the readings"): how the paper's gains and
# observer can be read, each run on the paper_fig9 case; "ol" / "pd" / "pd_observer" per
# reading. The linear one is the paper's own model (eq. 9b), computed, not simulated in the env.
# ``faithful``: the paper's controller and observer as written (an ambiguity of the gains'
# units read one way); only a faithful reading may be called a reproduction.
TABLE8_READINGS: dict[str, dict[str, Any]] = {
    "paper_observer_0.1ms": {
        "control_period": 1e-4,
        "policies": {"ol": "ol", "pd": "pd", "pd_observer": "pd-observer"},
        "what": "as written: acceleration-level gains on SI inertia, the paper's high-gain "
        "observer (no disturbance state), 0.1 ms (the continuous-time limit)",
        "faithful": True,
    },
    "as_shipped": {
        "control_period": None,
        "policies": {"ol": "ol", "pd": "pd", "pd_observer": "pd-observer"},
        "what": "as written at the env's 1 ms period: acceleration-level gains on SI inertia, "
        "the paper's observer",
        "faithful": True,
    },
    "torque_level_25us": {
        "control_period": 2.5e-5,
        "policies": {
            "ol": "ol",
            "pd": "pd-torque-level",
            "pd_observer": "pd-torque-level-observer",
        },
        "what": "the gains read at torque level (23 N m/rad, 1 N m s/rad), the paper's "
        "observer, 25 us",
        "faithful": True,
    },
    "unit_inertia_linear": {
        "control_period": None,
        "policies": {},
        "what": "the paper's linear model (eq. 9b) with unit inertia: torque-level gains, "
        "the paper's observer, no magnetic stiffness (OL undefined)",
        "faithful": True,
    },
    "paper_gains_eso_0.1ms": {
        "control_period": 1e-4,
        "policies": {"ol": "ol", "pd": "pd", "pd_observer": "pd-eso-observer"},
        "what": "not the paper's observer: acceleration-level gains, an observer with a "
        "disturbance state (ESO) that estimates and cancels the torque, 0.1 ms",
        "faithful": False,
    },
}


# an inequality of Table 8 that holds by less than this [deg] is a tie, not a reproduction
# (as written, PD adds ~1e-4 deg to OL: the two are the same controller there)
TABLE8_TIE_DEG = 1e-3


FIG8_POLICIES = ("ol", "pd", "pd-observer", "pd-tuned", "pid", "pid-observer")


FINE_PERIOD = 1e-4
