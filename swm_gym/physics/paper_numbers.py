"""The paper's exact numbers, computed from the model (Tables 1, 4, 5; eigenvalues).

``swm-gym reproduce`` (a later issue) prints these; the tests compare them with the paper.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from swm_gym.physics import switching
from swm_gym.physics.lagrangian import closed_loop_pd, linearize, observer_error_matrix
from swm_gym.physics.params import SWMParams, default

__all__ = ["PAPER_GAINS", "PAPER_OPERATING_POINT", "eigenvalues", "paper_numbers"]

# "Feedback Control": Kp = 23 I [1/s^2], Kd = I [1/s]; observer alpha = 5 (printed -5), eps = 0.01
PAPER_GAINS = {"kp": 23.0, "kd": 1.0, "observer_alpha": 5.0, "observer_eps": 0.01}
# Fig. 9: alpha = 5 deg, beta = 0, spin 187.5 rpm = 19.635 rad/s
PAPER_OPERATING_POINT = {"alpha": math.radians(5.0), "beta": 0.0, "spin_rate": 187.5 * math.pi / 30}


def _sorted(ev: np.ndarray) -> list[list[float]]:
    evs = sorted(ev, key=lambda z: (round(z.real, 9), z.imag))
    return [[float(z.real), float(z.imag)] for z in evs]


def eigenvalues(
    params: SWMParams | None = None,
    kp: float = PAPER_GAINS["kp"],
    kd: float = PAPER_GAINS["kd"],
    alpha: float = PAPER_GAINS["observer_alpha"],
    eps: float = PAPER_GAINS["observer_eps"],
    operating_point: dict[str, float] | None = None,
) -> dict[str, list[list[float]]]:
    """Closed-loop PD and observer-error eigenvalues at the operating point, as [re, im]."""
    params = params or default()
    op = operating_point or PAPER_OPERATING_POINT
    x_d = np.array([[op["alpha"], op["beta"], 0.0, 0.0, 0.0, op["spin_rate"]]])
    A = linearize(x_d, params.rotor.I_a, params.rotor.I_t)[0]
    pd = np.linalg.eigvals(closed_loop_pd(A, kp * np.eye(3), kd * np.eye(3)))
    obs = np.linalg.eigvals(observer_error_matrix(A, alpha, eps))
    return {"pd": _sorted(pd), "observer": _sorted(obs)}


def paper_numbers(params: SWMParams | None = None) -> dict[str, Any]:
    """Tables 1, 4, 5 (at dt_s = 1 ms, as printed) and the PD / observer eigenvalues."""
    params = params or default()
    g = params.geometry
    sym = switching.symmetry(g)
    return {
        "symmetry": {
            "psi_sym_deg": math.degrees(sym.psi_sym),
            "psi_min_deg": math.degrees(sym.psi_min),
            "n_sym": sym.n_sym,
            "n_max": sym.n_max,
            "n_rows": sym.n_rows,
        },
        "table1": switching.table1(g),
        "table4": switching.table4(g),
        "table5": switching.table5(g, 1e-3),
        "eigenvalues": eigenvalues(params),
    }
