"""The pole-pair torque curve f(phi) of eq. 6b, and its cheap form g(c).

f(phi) is the torque [N m/A] that one EM pole pair carrying 1 A exerts on one PM pole pair
whose axes are phi apart, about the axis (r x s)/|r x s|: positive f turns the PM axis r
toward the EM axis s (attraction for positive current, docs/model.md "Sign convention").
Because the PM pairs alternate in polarity, f(pi - phi) = f(phi).

Every curve here has the form (a smooth fit, cheap to evaluate, exact at phi -> 0)

    f(phi) = scale * phi' * sum_i w_i exp(-(phi'/b_i)^2),   phi' = min(phi, pi - phi),

and the torque model uses g(c) = f(arccos c) / sqrt(1 - c^2) (c = s.r), which is even in c
and finite at |c| = 1, so that K_j = -s_j x sum_k g(c_jk) r_k (DESIGN.md, numerical note).

Curves: :func:`calibrated_curve` (the default, shipped as data; one derivative-of-Gaussian
term peaking at 10 deg, scaled to the paper's open-loop Table 8 deflection) and the first-principles
magpylib curves shipped in ``swm_gym/data/torque_curves.json`` (:func:`load_curve`),
computed by ``scripts/compute_torque_curve.py``.
"""

from __future__ import annotations

import functools
import json
import math
from dataclasses import dataclass, replace
from importlib import resources
from typing import Any

import numpy as np

__all__ = [
    "TorqueCurve",
    "calibrated_curve",
    "gaussian_derivative",
    "load_curve",
    "load_curve_table",
    "shipped_curves",
]


@dataclass(frozen=True)
class TorqueCurve:
    """A pole-pair torque curve f(phi) as a sum of derivative-of-Gaussian terms.

    Attributes:
        widths: Gaussian widths b_i [rad], shape (n,).
        weights: weights w_i [N m/(A rad)], shape (n,).
        scale: dimensionless multiplier on the whole curve (configurable scale).
        source: where the curve comes from ("calibrated", "magpylib:air_core", ...).
    """

    widths: tuple[float, ...]
    weights: tuple[float, ...]
    scale: float = 1.0
    source: str = "custom"

    def __post_init__(self) -> None:
        if len(self.widths) == 0 or len(self.widths) != len(self.weights):
            raise ValueError("curve: widths and weights must be non-empty and of equal length")
        if not all(math.isfinite(b) and b > 0 for b in self.widths):
            raise ValueError(f"curve.widths: must be finite and > 0, got {self.widths}")
        if not all(math.isfinite(w) for w in self.weights):
            raise ValueError(f"curve.weights: must be finite, got {self.weights}")
        if not (math.isfinite(self.scale) and self.scale >= 0):
            raise ValueError(f"curve.scale: must be finite and >= 0, got {self.scale}")

    @functools.cached_property
    def _inv_b2(self) -> np.ndarray:
        return 1.0 / np.square(np.asarray(self.widths, dtype=float))

    @functools.cached_property
    def _w(self) -> np.ndarray:
        return self.scale * np.asarray(self.weights, dtype=float)

    def f(self, phi: np.ndarray) -> np.ndarray:
        """f(phi) [N m/A] for separation angles phi [rad] in [0, pi], any shape."""
        phi = np.asarray(phi, dtype=float)
        p = np.minimum(phi, np.pi - phi)
        return p * self._series(p * p)

    def g(self, c: np.ndarray) -> np.ndarray:
        """g(c) = f(arccos c)/sqrt(1 - c^2) for c = s.r in [-1, 1], any shape [N m/A]."""
        a = np.minimum(np.abs(c), 1.0)
        p = np.arccos(a)
        one_minus = 1.0 - a
        # phi/sin(phi) -> 1 + (1 - c)/3 as c -> 1 (no 0/0 at aligned axes)
        small = one_minus < 1e-8
        s = np.sqrt(np.where(small, 1.0, (1.0 - a) * (1.0 + a)))
        ratio = np.where(small, 1.0 + one_minus / 3.0, p / s)
        return ratio * self._series(p * p)

    def _series(self, p2: np.ndarray) -> np.ndarray:
        out = np.zeros_like(p2)
        for w, ib2 in zip(self._w, self._inv_b2, strict=True):
            out = out + w * np.exp(-p2 * ib2)
        return out

    def peak(self) -> tuple[float, float]:
        """(phi_peak [rad], f_peak [N m/A]) on [0, pi/2], to 0.01 deg."""
        phi = np.radians(np.arange(0.0, 90.0, 0.01))
        v = self.f(phi)
        i = int(np.argmax(v))
        return float(phi[i]), float(v[i])

    def scaled(self, scale: float) -> TorqueCurve:
        """The same curve with ``scale`` replaced."""
        return replace(self, scale=scale)


def gaussian_derivative(
    peak_deg: float, peak_value: float, source: str = "gaussian"
) -> TorqueCurve:
    """f(phi) = a phi exp(-(phi/b)^2) with its peak ``peak_value`` [N m/A] at ``peak_deg``.

    The peak of phi exp(-(phi/b)^2) is at b/sqrt(2), of height b/sqrt(2) e^-1/2.
    """
    if not (math.isfinite(peak_deg) and 0 < peak_deg < 45):
        raise ValueError(f"curve.peak_deg: must be in (0, 45), got {peak_deg}")
    if not (math.isfinite(peak_value) and peak_value >= 0):
        raise ValueError(f"curve.peak_value: must be >= 0, got {peak_value}")
    phi_p = math.radians(peak_deg)
    b = phi_p * math.sqrt(2.0)
    a = peak_value / (phi_p * math.exp(-0.5))
    return TorqueCurve(widths=(b,), weights=(a,), scale=1.0, source=source)


# The calibration target (DESIGN.md, "What makes the open-loop motor stable"; Table 8, OL row):
# open-loop maximum alpha deflection of 0.24 deg under T_ext = [0.05, 0, 0] N m.
CALIBRATION_PEAK_DEG = 10.0
CALIBRATION_DEFLECTION_DEG = 0.24
CALIBRATION_TORQUE_NM = 0.05


@functools.lru_cache(maxsize=1)
def calibrated_curve() -> TorqueCurve:
    """The default curve, calibrated to what the paper reports (labelled "calibrated").

    Shipped as data (``swm_gym/data/calibrated_curve.json``): one derivative-of-Gaussian term
    peaking at CALIBRATION_PEAK_DEG (a peak at >= 8.5 deg makes every zero-tilt detent of the
    switching rows stable, docs/model.md), scaled so that the largest static alpha deflection
    over the Table 1 rows under CALIBRATION_TORQUE_NM about X equals
    CALIBRATION_DEFLECTION_DEG. The derivation is a build step
    (:func:`swm_gym.physics.calibration.derive_calibrated_curve`,
    ``scripts/calibrate_curve.py``); a test re-derives the shipped values.
    """
    d = json.loads(resources.files("swm_gym").joinpath("data/calibrated_curve.json").read_text())
    return TorqueCurve(
        widths=tuple(d["widths_rad"]), weights=tuple(d["weights"]), source="calibrated"
    )


def _data() -> dict[str, Any]:
    text = resources.files("swm_gym").joinpath("data/torque_curves.json").read_text()
    return json.loads(text)


def shipped_curves() -> list[str]:
    """Names of the first-principles curves shipped as package data."""
    return sorted(_data()["curves"])


def load_curve(name: str, scale: float = 1.0) -> TorqueCurve:
    """The smooth fit of a shipped first-principles curve ("air_core", "iron_core")."""
    curves = _data()["curves"]
    if name not in curves:
        raise ValueError(f"curve: unknown shipped curve {name!r}; available: {sorted(curves)}")
    fit = curves[name]["fit"]
    return TorqueCurve(
        widths=tuple(fit["widths_rad"]),
        weights=tuple(fit["weights"]),
        scale=scale,
        source=f"magpylib:{name}",
    )


def load_curve_table(name: str) -> tuple[np.ndarray, np.ndarray]:
    """The computed table (phi [rad], f [N m/A]) of a shipped curve."""
    curves = _data()["curves"]
    if name not in curves:
        raise ValueError(f"curve: unknown shipped curve {name!r}; available: {sorted(curves)}")
    t = curves[name]["table"]
    return np.radians(np.asarray(t["phi_deg"])), np.asarray(t["torque_nm_per_a"])
