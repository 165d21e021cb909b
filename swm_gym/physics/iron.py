"""The stator's iron cores in the plant: PM-iron cogging and iron-loss drag (numpy reference).

The cores are linear soft iron; their tables come from the method of moments
(swm_gym.physics.magnetics_iron, ``scripts/compute_iron_models.py``) and ship as
``swm_gym/data/iron_models.json``. Derivations, assumptions and validity: docs/model.md,
"Iron cores". The compiled kernels read the same models (physics.torque_nb.cogging_table,
physics.electrical_nb); tests/test_iron.py checks them against this module.

**Cogging.** One PM at angle phi from one core (both radial) has the energy e(phi) of the
magnetization it induces (quadratic in its field, so independent of its polarity); the
torque turning it toward the core is tau(phi) = de/dphi = sin(phi) rho(phi)
(:class:`CoggingCurve`, a spline of the tabulated energy). An EM pair (cores at +-s)
and a PM pair (magnets at +-r) have W = 2 [e(phi) + e(pi - phi)], so with c = s.r the
cogging torque of the rotor is

    T_cog = -sum_j s_j x sum_k g_cog(c_jk) r_k,   g_cog(c) = 2 [rho(phi) - rho(pi - phi)],

the form of the torque model (docs/model.md section 3) with unit "currents" and a g that
is odd in c (the torque model's is even: it is linear in the PM's polarity). Neglected:
the field of two PMs together in one core (their cross term) and the cores' fields on each
other (both measured, docs/model.md).

**Iron losses.** The rotor's PMs sweep an alternating flux through every core (four
electrical periods per revolution), whose hysteresis and eddy-current losses brake the
spin: tau_z = -(T_h tanh(w / w_h) + sum_n c_n w F(kappa_n sqrt|w|)) on the body's spin
axis, with T_h the hysteresis drag (Steinmetz: energy per cycle eta B^beta), c_n w the
classical eddy drag of flux harmonic n (sigma omega^2 B^2 a^2 / 16 per volume for a solid
cylinder of radius a) and F(x), x = a / delta, the skin-effect factor of a solid cylinder
driven at a fixed mean flux (exact: 4 Im(1/r) / x^2, r = 2 J1(z) / (z J0(z)), z = (1 - j)
x; :func:`skin_factor` is its fit, within 0.8 %).
"""

from __future__ import annotations

import functools
import json
import math
from dataclasses import dataclass
from importlib import resources
from typing import Any

import numpy as np

__all__ = [
    "CORE_GEOMETRIES",
    "CoggingCurve",
    "IronLoss",
    "IronParams",
    "bore_curve",
    "cogging_energy",
    "cogging_torque",
    "core_inductance_gain",
    "iron_data",
    "iron_drag",
    "skin_factor",
    "skin_factor_exact",
]

CORE_GEOMETRIES = ("none", "bore", "winding")
# the skin factor's fit F(x) = (1 + (x/X0)^(2M))^(-1/(2M)) to the exact solid-cylinder factor
SKIN_X0 = 1.99398633
SKIN_M = 2.49393651


def skin_factor(x):
    """The fit of the eddy-loss skin factor F(x) (x = core radius / skin depth; F(0) = 1,
    F ~ 2/x for large x), within 0.8 % of :func:`skin_factor_exact`."""
    x = np.asarray(x, dtype=float)
    return (1.0 + (x / SKIN_X0) ** (2 * SKIN_M)) ** (-1.0 / (2 * SKIN_M))


def skin_factor_exact(x):
    """The eddy loss of a solid cylinder at a fixed mean axial flux density, relative to the
    classical (low-frequency) loss sigma omega^2 B^2 a^2 / 16: 4 Im(1/r) / x^2 with
    r = 2 J1(z) / (z J0(z)), z = (1 - j) x (scipy's Bessel functions)."""
    from scipy.special import jv

    x = np.atleast_1d(np.asarray(x, dtype=float))
    out = np.ones_like(x)
    big = x > 1e-3
    z = (1 - 1j) * x[big]
    r = 2 * jv(1, z) / (z * jv(0, z))
    out[big] = 4 * np.imag(1 / r) / x[big] ** 2
    return out


@dataclass(frozen=True)
class CoggingCurve:
    """The cogging of one PM on one core from the method of moments' energy table: e(phi)
    [J] at angles phi [rad] (from 0, even in phi; zero torque beyond the table's end, where
    e is below 1e-5 of its depth). A cubic spline of e (mirrored about 0) gives tau(phi) =
    de/dphi, the torque turning the PM toward the core [N m], and rho = tau / sin(phi)."""

    phi: tuple[float, ...]
    energy_j: tuple[float, ...]
    source: str = "custom"

    def __post_init__(self) -> None:
        p = np.asarray(self.phi, dtype=float)
        if p.size < 4 or p.size != len(self.energy_j) or p[0] != 0.0 or np.any(np.diff(p) <= 0):
            raise ValueError("cogging: phi must start at 0, increase, and match energy_j")
        if not (p[-1] <= math.pi / 2 and np.all(np.isfinite(self.energy_j))):
            raise ValueError("cogging: phi must end by pi/2 and the energies be finite")

    @functools.cached_property
    def _spline(self):
        from scipy.interpolate import CubicSpline

        p = np.asarray(self.phi)
        e = np.asarray(self.energy_j)
        return CubicSpline(np.concatenate([-p[:0:-1], p]), np.concatenate([e[:0:-1], e]))

    def tau(self, phi):
        """The torque [N m] turning a PM at phi (in [0, pi]) toward the core."""
        phi = np.asarray(phi, dtype=float)
        inside = phi <= self.phi[-1]
        return np.where(inside, self._spline(np.where(inside, phi, 0.0), 1), 0.0)

    def rho(self, phi):
        """tau(phi) / sin(phi) [N m] (its limit e''(0) at phi = 0)."""
        phi = np.asarray(phi, dtype=float)
        s = np.sin(phi)
        small = np.abs(phi) < 1e-6
        return np.where(small, self._spline(0.0, 2), self.tau(phi) / np.where(small, 1.0, s))

    def energy(self, phi):
        """e(phi) [J] (the table's last value beyond its end)."""
        phi = np.asarray(phi, dtype=float)
        return self._spline(np.minimum(phi, self.phi[-1]))

    def g(self, c):
        """g_cog(c) = 2 [rho(phi) - rho(pi - phi)], phi = arccos c: odd in c."""
        phi = np.arccos(np.clip(np.asarray(c, dtype=float), -1.0, 1.0))
        return 2.0 * (self.rho(phi) - self.rho(math.pi - phi))


@dataclass(frozen=True)
class IronLoss:
    """The spin drag of the cores' losses (module doc): hysteresis ``T_h`` [N m] (smoothed
    over ``w_h`` [rad/s]) and eddy terms ``eddy`` = ((c_n [N m s/rad], kappa_n
    [(s/rad)^1/2]), ...)."""

    T_h: float = 0.0
    w_h: float = 0.5
    eddy: tuple[tuple[float, float], ...] = ()

    def drag(self, w):
        """The drag torque magnitude [N m] at spin rate w [rad/s] (odd in w)."""
        w = np.asarray(w, dtype=float)
        out = self.T_h * np.tanh(w / self.w_h)
        for c, kappa in self.eddy:
            out = out + c * w * skin_factor(kappa * np.sqrt(np.abs(w)))
        return out


@dataclass(frozen=True)
class IronParams:
    """The stator cores in the plant (SWMPhysical-v1; off in v0 and the paper's plant).

    Attributes:
        geometry: "none" (no iron terms, v0), "bore" (a core in the coil's 6.35 mm bore) or
            "winding" (a rod of the winding's 19.05 mm outer diameter); docs/model.md.
        cogging: include the PM-iron cogging torque.
        losses: include the iron-loss spin drag.
        material: "solid" (low-carbon steel rod) or "laminated" (no eddy drag: laminations
            thin against the skin depth; the hysteresis stays).
    """

    geometry: str = "none"
    cogging: bool = True
    losses: bool = True
    material: str = "solid"

    def __post_init__(self) -> None:
        if self.geometry not in CORE_GEOMETRIES:
            raise ValueError(
                f"iron.geometry: unknown {self.geometry!r}; use one of {CORE_GEOMETRIES}"
            )
        if self.material not in ("solid", "laminated"):
            raise ValueError(f"iron.material: unknown {self.material!r}; solid or laminated")
        for name in ("cogging", "losses"):
            if not isinstance(getattr(self, name), bool):
                raise ValueError(f"iron.{name}: must be a bool")

    @property
    def active(self) -> bool:
        """Whether the plant has any iron term."""
        return self.geometry != "none" and (self.cogging or self.losses)

    def cogging_curve(self) -> CoggingCurve | None:
        """The geometry's cogging curve, or None when off."""
        if self.geometry == "none" or not self.cogging:
            return None
        t = iron_data()["geometries"][self.geometry]["cogging"]["table"]
        return CoggingCurve(
            tuple(np.radians(t["phi_deg"]).tolist()), tuple(t["energy_j"]), f"mom:{self.geometry}"
        )

    def loss(self) -> IronLoss:
        """The geometry's iron-loss drag (zero when off)."""
        if self.geometry == "none" or not self.losses:
            return IronLoss()
        d = iron_data()["geometries"][self.geometry]["losses"]
        eddy = () if self.material == "laminated" else tuple(tuple(e) for e in d["eddy"])
        return IronLoss(T_h=float(d["T_h"]), w_h=float(d["w_h"]), eddy=eddy)


@functools.lru_cache(maxsize=1)
def iron_data() -> dict[str, Any]:
    """The shipped iron tables (swm_gym/data/iron_models.json)."""
    text = resources.files("swm_gym").joinpath("data/iron_models.json").read_text()
    return json.loads(text)


def cogging_torque(R: np.ndarray, params) -> np.ndarray:
    """T_cog (B, 3) [N m] in the stator frame for rotations R (B, 3, 3) (zero without
    cogging)."""
    R = np.asarray(R, dtype=float)
    curve = params.iron.cogging_curve()
    if curve is None:
        return np.zeros((*R.shape[:-2], 3))
    g = params.geometry
    r = np.einsum("...ij,kj->...ki", R, g.rotor_axes)  # (B, m_r, 3)
    S = g.stator_axes  # (m_s, 3)
    c = np.einsum("js,...ks->...jk", S, r)
    v = np.einsum("...jk,...ks->...js", curve.g(c), r)
    return -np.cross(S, v).sum(axis=-2)


def cogging_energy(R: np.ndarray, params) -> np.ndarray:
    """The cogging potential (B,) [J]: sum over EM and PM pairs of 2 [e(phi) + e(pi - phi)]
    (zero without cogging); T_cog = -dW/dtheta (tests/test_iron.py)."""
    R = np.asarray(R, dtype=float)
    curve = params.iron.cogging_curve()
    if curve is None:
        return np.zeros(R.shape[:-2])
    g = params.geometry
    r = np.einsum("...ij,kj->...ki", R, g.rotor_axes)
    phi = np.arccos(np.clip(np.einsum("js,...ks->...jk", g.stator_axes, r), -1.0, 1.0))
    # relative to the energy far from every core (the table's end)
    e = curve.energy(phi) - curve.energy_j[-1]
    e2 = curve.energy(math.pi - phi) - curve.energy_j[-1]
    return 2.0 * (e + e2).sum(axis=(-2, -1))


def iron_drag(omega_body: np.ndarray, params) -> np.ndarray:
    """The iron-loss drag torque (B, 3) [N m] on the body axes (on the spin axis only)."""
    w = np.asarray(omega_body, dtype=float)
    out = np.zeros_like(w)
    out[..., 2] = -params.iron.loss().drag(w[..., 2])
    return out


def bore_curve():
    """The torque curve of the coil with a core in its bore (method of moments, fitted like
    the shipped magpylib curves: physics.torque_curve)."""
    from swm_gym.physics.torque_curve import TorqueCurve

    fit = iron_data()["geometries"]["bore"]["torque_curve"]["fit"]
    return TorqueCurve(tuple(fit["widths_rad"]), tuple(fit["weights"]), source="mom:bore")


# the first pass's rod permeability (physics.coil.coil_rl's mu_app): the winding geometry's
# inductance gain, the one its torque curve (magpylib's equivalent magnet) assumes
WINDING_MU_APP = 3.7


def core_inductance_gain(geometry: str) -> float:
    """L with the core / L of the air coil: the method of moments' flux linkage for "bore",
    the equivalent magnet's mu_app for "winding" (docs/model.md, "Iron cores")."""
    if geometry == "bore":
        return float(iron_data()["geometries"]["bore"]["torque_curve"]["inductance_gain"])
    if geometry == "winding":
        return WINDING_MU_APP
    raise ValueError(f"iron.geometry: {geometry!r} has no core")
