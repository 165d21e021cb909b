"""The calibrated default curve ships as data (building parameters runs no solve); a fresh
derivation gives the shipped values, and the curve does what it was calibrated for."""

import math

import numpy as np
import pytest

from swm_gym.physics.calibration import derive_calibrated_curve
from swm_gym.physics.loader import curve_from_dict
from swm_gym.physics.params import CoilParams, Geometry, default
from swm_gym.physics.torque import static_deflection_over_rows
from swm_gym.physics.torque_curve import CALIBRATION_PEAK_DEG, calibrated_curve


def test_shipped_curve_is_the_derivation():
    shipped, fresh = calibrated_curve(), derive_calibrated_curve()
    assert shipped.widths == pytest.approx(fresh.widths, rel=1e-12)
    assert shipped.weights == pytest.approx(fresh.weights, rel=1e-12)
    assert default().curve == shipped and shipped.source == "calibrated"


def test_calibrated_curve_meets_its_targets():
    c = calibrated_curve()
    phi, _ = c.peak()
    assert math.degrees(phi) == pytest.approx(CALIBRATION_PEAK_DEG, abs=0.01)
    defl = static_deflection_over_rows(Geometry(), c, CoilParams(), np.array([0.05, 0, 0]))
    assert math.degrees(np.max(np.abs(defl[:, 0]))) == pytest.approx(0.24, rel=1e-6)


def test_other_calibrations_are_derived_on_demand():
    c = curve_from_dict({"kind": "calibrated", "deflection_deg": 0.48})
    # the deflection is inversely proportional to the scale
    assert c.weights[0] == pytest.approx(calibrated_curve().weights[0] / 2, rel=1e-9)
    assert curve_from_dict({"kind": "calibrated"}) == calibrated_curve()
