"""A split (spin / tilt) friction model of the rotor, from first principles.

Offline physics for a ``physical`` preset (docs/rotor_build.md); nothing here is used by the
environment at run time. The single viscous coefficient of
:class:`swm_gym.physics.params.RotorParams` is split into a spin drag about the body z axis
(the shaft's rolling bearings: :func:`spin_bearing_torque`, SKF's simplified load term plus
Palmgren's viscous term) and a viscous tilt damping about body x, y (:data:`C_TILT`, chosen
for a stated damping ratio of the magnetic tilt modes; see :func:`row_stiffness`,
:func:`damping_ratio`, :func:`thin_sheet_eddy_damping`). The rotor's mass properties are
swm_gym.physics.mass_properties.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from swm_gym.physics.mass_properties import is_finite, require

if TYPE_CHECKING:
    from swm_gym.physics.params import SWMParams
    from swm_gym.physics.torque_curve import TorqueCurve

__all__ = [
    "C_SPIN_AT_187_5_RPM",
    "C_TILT",
    "EDDY_B2_AREA",
    "SPIN_COULOMB",
    "SPIN_VISCOUS",
    "RowStiffness",
    "SpinBearing",
    "c_for_damping_ratio",
    "damping_ratio",
    "gyroscopic_tilt_modes",
    "row_stiffness",
    "spin_bearing_torque",
    "spin_drag_fit",
    "spin_equivalent_viscous",
    "thin_sheet_eddy_damping",
]


@dataclass(frozen=True)
class SpinBearing:
    """The shaft's rolling bearings (the spin bearing; assumption: two 608-2Z deep-groove ball
    bearings, 8 x 22 x 7 mm, shielded, grease-lubricated, carried by a tilting yoke).

    Attributes:
        bore: bearing bore d [m] (SKF's simplified model uses it; 8 mm).
        pitch_diameter: d_m = (d + D)/2 [m] (Palmgren's model uses it; 15 mm).
        count: number of bearings (2).
        mu: SKF's constant coefficient of friction for deep-groove ball bearings (0.0015).
        f0: Palmgren's lubrication factor (deep-groove ball bearings 0.7-2; 2.0, fresh grease,
            the upper end).
        viscosity: kinematic viscosity of the base oil at running temperature [m^2/s]
            (1e-4 = 100 mm^2/s, a general-purpose NLGI 2 grease near 40 degC).
        seal_torque: contact-seal torque per bearing [N m] (0 for shields; a 2RS contact seal
            adds of the order of 1-5 mN m each).
    """

    bore: float = 0.008
    pitch_diameter: float = 0.015
    count: int = 2
    mu: float = 0.0015
    f0: float = 2.0
    viscosity: float = 100e-6
    seal_torque: float = 0.0

    def __post_init__(self) -> None:
        for name in ("bore", "pitch_diameter", "mu", "f0", "viscosity", "seal_torque"):
            v = getattr(self, name)
            require(is_finite(v) and v >= 0, name, f"must be finite and >= 0, got {v!r}")
        require(self.bore > 0, "bore", f"must be > 0, got {self.bore}")
        require(
            self.pitch_diameter > self.bore,
            "pitch_diameter",
            f"must exceed the bore {self.bore}, got {self.pitch_diameter}",
        )
        require(
            isinstance(self.count, int) and self.count >= 1,
            "count",
            f"must be an int >= 1, got {self.count!r}",
        )


def spin_bearing_torque(
    omega: np.ndarray | float, load: float, bearing: SpinBearing | None = None
) -> np.ndarray:
    """Magnitude of the bearings' frictional moment [N m] at spin rate ``omega`` [rad/s].

    M = 0.5 mu F d (SKF's simplified load term, F = ``load`` [N] shared by the bearings)
      + count * M0 (Palmgren's viscous term per bearing, load independent):
        M0 = 1e-7 f0 (nu n)^(2/3) d_m^3 [N mm] for nu n >= 2000, 160e-7 f0 d_m^3 below
        (nu [mm^2/s], n [rpm], d_m [mm])
      + count * seal_torque.
    """
    b = bearing or SpinBearing()
    require(is_finite(load) and load >= 0, "load", f"must be finite and >= 0, got {load!r}")
    w = np.abs(np.asarray(omega, dtype=float))
    n_rpm = w * 60.0 / (2 * math.pi)
    nu_n = b.viscosity * 1e6 * n_rpm
    dm3 = (b.pitch_diameter * 1e3) ** 3
    m0 = np.where(nu_n >= 2000.0, 1e-7 * b.f0 * np.power(nu_n, 2 / 3) * dm3, 160e-7 * b.f0 * dm3)
    m_visc = b.count * m0 * 1e-3  # N mm -> N m
    m_load = 0.5 * b.mu * load * b.bore
    return m_load + m_visc + b.count * b.seal_torque


def spin_equivalent_viscous(rpm: float, load: float, bearing: SpinBearing | None = None) -> float:
    """The viscous coefficient c [N m s/rad] that gives the bearing moment at ``rpm``: M/omega."""
    require(is_finite(rpm) and rpm > 0, "rpm", f"must be > 0, got {rpm!r}")
    w = rpm * 2 * math.pi / 60
    return float(spin_bearing_torque(w, load, bearing)) / w


def spin_drag_fit(
    load: float,
    bearing: SpinBearing | None = None,
    rpm_range: tuple[float, float] = (187.5, 7500.0),
    n: int = 64,
) -> tuple[float, float, float]:
    """Coulomb + viscous pair T = T_c + c_v omega fitted to :func:`spin_bearing_torque` over
    ``rpm_range`` (least squares of the relative error, ``n`` log-spaced speeds).

    Returns (T_c [N m], c_v [N m s/rad], largest relative error of the pair over the range).
    """
    lo, hi = rpm_range
    require(0 < lo < hi and math.isfinite(hi), "rpm_range", f"must be 0 < lo < hi, got {rpm_range}")
    w = np.geomspace(lo, hi, n) * 2 * math.pi / 60
    M = spin_bearing_torque(w, load, bearing)
    A = np.stack([np.ones_like(w), w], axis=1)
    (tc, cv), *_ = np.linalg.lstsq(A / M[:, None], np.ones_like(M), rcond=None)
    err = float(np.max(np.abs(A @ np.array([tc, cv]) - M) / M))
    return float(tc), float(cv), err


def damping_ratio(c: float, k: np.ndarray | float, inertia: float) -> np.ndarray:
    """zeta = c / (2 sqrt(k I)) of a mode of stiffness k [N m/rad]; NaN where k <= 0."""
    k = np.asarray(k, dtype=float)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(k > 0, c / (2 * np.sqrt(np.abs(k) * inertia)), np.nan)


def c_for_damping_ratio(zeta: float, k: float, inertia: float) -> float:
    """Viscous coefficient [N m s/rad] that gives damping ratio ``zeta`` to a mode (k, I)."""
    require(is_finite(k) and k > 0, "k", f"must be > 0 (a stable mode), got {k!r}")
    return 2.0 * zeta * math.sqrt(k * inertia)


def gyroscopic_tilt_modes(
    k: float, I_t: float, I_a: float, spin_rate: float, c_tilt: float
) -> list[tuple[float, float]]:
    """Tilt modes of a spinning rotor with isotropic tilt stiffness k, as (frequency [Hz],
    damping ratio): roots of I_t s^2 + (c_tilt + i I_a Omega) s + k = 0 for the complex tilt
    theta_x + i theta_y (body-frame tilt damping is non-rotating: it damps theta_dot). At
    Omega = 0 the pair is the plain mode; with spin it splits into nutation (fast) and
    precession (slow)."""
    roots = np.roots([I_t, complex(c_tilt, I_a * spin_rate), k])
    out = []
    for s in sorted(roots, key=lambda r: -abs(r)):
        out.append((abs(s.imag) / (2 * math.pi), float(-s.real / abs(s))))
    return out


# Integral of the squared normal field of one Table 2 magnet (12.7 x 12.7 mm, 1.35 T) over an
# infinite plane normal to its axis at a distance h from its face [T^2 m^2], by magpylib
# (120 mm square, 0.5 mm grid; docs/rotor_build.md gives the command). Keys: h [mm].
EDDY_B2_AREA = {0.762: 2.795e-5, 2.0: 1.491e-5, 5.0: 4.482e-6, 10.0: 1.028e-6, 20.0: 1.482e-7}


def thin_sheet_eddy_damping(
    sigma: float,
    thickness: float,
    b2_area: float,
    n_magnets: int = 16,
    arm: float = 0.0762,
    phi_r: float = math.radians(20.0),
) -> tuple[float, float]:
    """Order-of-magnitude eddy-current damping of the PMs moving past a thin conducting sheet
    fixed to the stator: (c_tilt, c_spin) [N m s/rad].

    Low magnetic Reynolds number (mu0 sigma t v << 1) and an infinite thin sheet: a field B_n
    moving at v parallel to it dissipates sigma t v^2 int B_n^2 dA times <k_x^2/k^2> = 1/2, so
    each magnet sees a drag coefficient c_1 = sigma t int B_n^2 dA / 2 [N s/m]. A rotation
    omega moves a magnet at omega * arm * sin(angle to the rotation axis): averaged over a
    2 m_r layout at latitude phi_r, sin^2 is 1 - cos^2(phi_r)/2 for a tilt axis and
    cos^2(phi_r) for the spin axis. The same conductor therefore damps spin *more* than tilt.
    """
    for name, v in (("sigma", sigma), ("thickness", thickness), ("b2_area", b2_area)):
        require(is_finite(v) and v >= 0, name, f"must be finite and >= 0, got {v!r}")
    c1 = 0.5 * sigma * thickness * b2_area
    cos2 = math.cos(phi_r) ** 2
    base = n_magnets * c1 * arm**2
    return base * (1 - cos2 / 2), base * cos2


@dataclass(frozen=True, eq=False)
class RowStiffness:
    """Magnetic stiffness of the switching rows under their spin currents (stator axes).

    Attributes:
        gamma: spin angle of each pose [rad], (n_rows,).
        R: the poses, (n_rows, 3, 3).
        eigenvalues: eigenvalues of the symmetric part of S = -dT/dtheta [N m/rad], ascending,
            (n_rows, 3).
        spin_index: which eigenvalue belongs to the mode closest to the shaft axis, (n_rows,).
        torque: magnetic torque at the pose [N m], (n_rows, 3) (zero at an equilibrium; at a
            tilted pose held by something else it is the torque that must be held).
    """

    gamma: np.ndarray
    R: np.ndarray
    eigenvalues: np.ndarray
    spin_index: np.ndarray
    torque: np.ndarray

    @property
    def spin(self) -> np.ndarray:
        """Spin-mode stiffness per row [N m/rad]."""
        return self.eigenvalues[np.arange(len(self.gamma)), self.spin_index]

    @property
    def tilt(self) -> np.ndarray:
        """The two tilt-mode stiffnesses per row, ascending [N m/rad], (n_rows, 2)."""
        mask = np.ones_like(self.eigenvalues, dtype=bool)
        mask[np.arange(len(self.gamma)), self.spin_index] = False
        return self.eigenvalues[mask].reshape(-1, 2)


def row_stiffness(
    curve: TorqueCurve,
    params: SWMParams | None = None,
    tilt: float = 0.0,
    gamma_offset: float = 0.0,
) -> RowStiffness:
    """Stiffness of every Table 1 row at |u_m| = ``params.coils.u_spin``.

    tilt == 0: the zero-tilt equilibrium found by Newton (``find_equilibrium``) from
    Rz(gamma_row + gamma_offset), gamma_row the row's nominal detent (as in
    ``static_deflection_over_rows``); a nonzero offset finds a split detent. tilt != 0: the
    pose Rx(tilt) Rz(gamma_row + gamma_offset), held there (not an equilibrium of the spin
    currents alone; ``torque`` says how far from one), with the same row currents.
    """
    from swm_gym.physics.geometry import rot_x, rot_z
    from swm_gym.physics.params import default
    from swm_gym.physics.switching import row_detent_angles, switching_rows
    from swm_gym.physics.torque import (
        find_equilibrium,
        forward_torque,
        magnetic_stiffness,
        torque_matrix,
    )

    p = params or default()
    g = p.geometry
    u = p.coils.u_spin * switching_rows(g)
    gam = row_detent_angles(g) + gamma_offset
    R = np.einsum("ij,bjk->bik", rot_x(np.array(tilt)), rot_z(gam))
    if tilt == 0.0:
        R, S = find_equilibrium(R, u, g.stator_axes, g.rotor_axes, curve)
    else:
        S = magnetic_stiffness(R, u, g.stator_axes, g.rotor_axes, curve)
    T = forward_torque(torque_matrix(R, g.stator_axes, g.rotor_axes, curve), u)
    w, V = np.linalg.eigh(0.5 * (S + np.swapaxes(S, 1, 2)))
    shaft = R[:, :, 2]  # body z in stator axes
    spin_index = np.argmax(np.abs(np.einsum("bi,bij->bj", shaft, V)), axis=1)
    gamma = np.arctan2(R[:, 1, 0], R[:, 0, 0]) if tilt == 0.0 else gam
    return RowStiffness(gamma=gamma, R=R, eigenvalues=w, spin_index=spin_index, torque=T)


# The default build's numbers (scripts/rotor_mass_properties.py prints them; a test checks the
# constants against the functions). Load = the rotor's weight; the net magnetic radial pull is
# zero at the centred pose by inversion symmetry (docs/rotor_build.md).
C_SPIN_AT_187_5_RPM = 5.3e-5  # N m s/rad: bearing moment / omega at 187.5 rpm


SPIN_COULOMB = 9.3e-4  # N m: Coulomb part of the Coulomb + viscous fit, 187.5-7500 rpm


SPIN_VISCOUS = 1.6e-5  # N m s/rad: viscous part of that fit


C_TILT = 0.05  # N m s/rad, body x and y: zeta 0.06-0.15 of the tilt modes with k >= 5 N m/rad
