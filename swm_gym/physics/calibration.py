"""How the default torque curve is calibrated (a build step; its output ships as data).

The paper does not publish f(phi). The default curve is one derivative-of-Gaussian term whose
peak sits at ``peak_deg`` and whose scale makes the largest static alpha deflection over the
Table 1 rows (spin currents at |u_m| = 1 A, paper geometry) under an external torque
``ext_torque`` about X equal ``deflection_deg`` (the paper's OL row of Table 8). Because the
torque is linear in f, the deflection is inversely proportional to the scale, so one evaluation
at unit peak fixes it. ``scripts/calibrate_curve.py`` writes the result to
``swm_gym/data/calibrated_curve.json``; ``torque_curve.calibrated_curve`` reads it, so building
a parameter object runs no solve. tests/test_calibration.py re-derives the shipped values.
"""

from __future__ import annotations

import functools
import math

import numpy as np

from swm_gym.physics.params import CoilParams, Geometry
from swm_gym.physics.torque import static_deflection_over_rows
from swm_gym.physics.torque_curve import (
    CALIBRATION_DEFLECTION_DEG,
    CALIBRATION_PEAK_DEG,
    CALIBRATION_TORQUE_NM,
    TorqueCurve,
    gaussian_derivative,
)

__all__ = ["derive_calibrated_curve"]


@functools.lru_cache(maxsize=8)
def derive_calibrated_curve(
    peak_deg: float = CALIBRATION_PEAK_DEG,
    deflection_deg: float = CALIBRATION_DEFLECTION_DEG,
    ext_torque: float = CALIBRATION_TORQUE_NM,
) -> TorqueCurve:
    """The calibrated curve for a peak position [deg] and an OL deflection target [deg] under
    ``ext_torque`` [N m] about X (labelled "calibrated")."""
    unit = gaussian_derivative(peak_deg, 1.0, source="calibrated")
    defl = static_deflection_over_rows(
        Geometry(), unit, CoilParams(), np.array([ext_torque, 0.0, 0.0])
    )
    max_alpha = float(np.max(np.abs(defl[:, 0])))
    peak_value = max_alpha / math.radians(deflection_deg)
    return gaussian_derivative(peak_deg, peak_value, source="calibrated")
