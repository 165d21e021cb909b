"""First-principles rotor mass properties.

Offline physics for a ``physical`` preset (docs/rotor_build.md). Nothing here is used by the
environment at run time; it produces the numbers a preset would carry.

Mass properties. :class:`RotorBuild` is the assumed construction of the 76.2 mm-radius rotor
(Tables 2-3; the paper gives no material, shell, shaft or bearing, so each of those is a stated
assumption): 2 m_r NdFeB cylinders, axis radial, outer face centre flush with the sphere, at
+-x_i of eq. 1 (:attr:`swm_gym.physics.params.Geometry.rotor_axes`); a spherical shell holding
them in through-pockets; a through-shaft along the rotor z axis. :func:`mass_properties` sums
full 3x3 inertia tensors about the rotor centre: each magnet's centroidal tensor rotated onto
its axis and moved with the parallel-axis theorem, the full spherical shell minus the exact
shell material displaced by each magnet (cylinder ∩ shell, closed form) and by the shaft, and
the shaft. Material occupancy: magnet, else shaft, else shell.

The friction model built on these (bearings, tilt damping, magnetic stiffness) is
swm_gym.physics.rotor_friction.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field

import numpy as np

from swm_gym.physics.params import Geometry

__all__ = [
    "G_STANDARD",
    "MassProperties",
    "PartProperties",
    "RotorBuild",
    "is_finite",
    "magnet_axes",
    "magnet_centres",
    "mass_properties",
    "parallel_axis",
    "require",
    "rotate_inertia",
    "rotation_from_z",
    "solid_cylinder_inertia",
    "spherical_shell_inertia",
]

G_STANDARD = 9.80665  # standard gravity [m/s^2]


def require(cond: bool, name: str, msg: str) -> None:
    """ValueError "name: msg" unless ``cond`` (the build's and the friction model's checks)."""
    if not cond:
        raise ValueError(f"{name}: {msg}")


def is_finite(v: float) -> bool:
    """A finite Python number."""
    return isinstance(v, int | float) and math.isfinite(v)


# --------------------------------------------------------------------------- construction


@dataclass(frozen=True)
class RotorBuild:
    """Assumed construction of the SWM rotor (SI units; docs/rotor_build.md gives the sources).

    Attributes:
        radius: outer radius of the rotor sphere [m] (Tables 2 and 3: 76.2 mm = 3 in radius).
        shell_thickness: wall of the spherical shell [m]; = magnet length, so every magnet sits
            in a through-pocket, outer face flush, inner face at radius - shell_thickness.
            ``shell_thickness == radius`` is a solid sphere. Assumption.
        shell_density: shell material [kg/m^3]; acetal homopolymer (Delrin, 1410): machinable
            to the 0.76 mm air gap, non-magnetic and non-conducting (no eddy currents from the
            EM fields). Assumption; aluminium 6061 is 2700, ABS 1050.
        magnet_diameter, magnet_length: NdFeB cylinder [m] (Table 2: OD = L = 0.5 in; the
            table prints 12.5 mm, the footnote R = d = 6.35 mm: 12.7 mm).
        magnet_density: sintered NdFeB [kg/m^3] (7500, handbook value 7.4-7.6 g/cm^3).
        m_r, phi_r: PM pole pairs and their latitude [rad] (Table 3; eq. 1). A pole pair is
            two magnets at both ends of one diameter: 2 m_r magnets.
        shaft_diameter: through-shaft along the rotor z axis [m] (8 mm, the bore of a 608
            bearing). Assumption.
        shaft_length: its total length, symmetric about the centre [m] (0.22 m: bearings at
            |z| = 105 mm, outside an EM ring that ends near 96 mm radius). Assumption.
        shaft_density: shaft material [kg/m^3] (steel, 7850).
    """

    radius: float = 0.0762
    shell_thickness: float = 0.0127
    shell_density: float = 1410.0
    magnet_diameter: float = 0.0127
    magnet_length: float = 0.0127
    magnet_density: float = 7500.0
    m_r: int = 8
    phi_r: float = math.radians(20.0)
    shaft_diameter: float = 0.008
    shaft_length: float = 0.22
    shaft_density: float = 7850.0

    def __post_init__(self) -> None:
        for name in (
            "radius",
            "shell_thickness",
            "shell_density",
            "magnet_diameter",
            "magnet_length",
            "magnet_density",
            "phi_r",
            "shaft_diameter",
            "shaft_length",
            "shaft_density",
        ):
            v = getattr(self, name)
            require(is_finite(v), name, f"must be a finite number, got {v!r}")
        for name in ("radius", "magnet_diameter", "magnet_length", "magnet_density"):
            v = getattr(self, name)
            require(v > 0, name, f"must be > 0, got {v}")
        for name in ("shell_density", "shaft_density", "shaft_diameter", "shaft_length"):
            v = getattr(self, name)
            require(v >= 0, name, f"must be >= 0, got {v}")
        require(
            0 < self.shell_thickness <= self.radius,
            "shell_thickness",
            f"must be in (0, radius={self.radius}], got {self.shell_thickness}",
        )
        require(
            self.magnet_length < self.radius,
            "magnet_length",
            f"must be < radius={self.radius} (the inner face is at radius - length), "
            f"got {self.magnet_length}",
        )
        geometry = self.geometry  # validates m_r and phi_r (errors name them)
        # each magnet lies inside the cone of half-angle atan(a / r_inner) about its axis;
        # cones of different magnets must not overlap (a sufficient non-overlap condition)
        a = self.magnet_diameter / 2
        r_inner = self.radius - self.magnet_length
        half = math.atan2(a, r_inner)
        axes = _axes_of(geometry)
        cosines = np.clip(axes @ axes.T, -1.0, 1.0)
        np.fill_diagonal(cosines, -1.0)
        closest = math.acos(float(cosines.max()))
        require(
            closest >= 2 * half,
            "magnet_diameter",
            f"magnets overlap: axes {math.degrees(closest):.2f} deg apart, each magnet needs "
            f"{math.degrees(2 * half):.2f} deg",
        )
        # the shaft (radius b along z) must stay clear of every magnet:
        # a magnet point is at least (radius - length) cos(phi_r) - a from the z axis
        clearance = r_inner * math.cos(self.phi_r) - a
        require(
            self.shaft_diameter / 2 < clearance,
            "shaft_diameter",
            f"a shaft of radius {self.shaft_diameter / 2} m would cut the magnets "
            f"(clearance {clearance:.4g} m)",
        )

    @property
    def geometry(self) -> Geometry:
        """The pole-pair layout (m_r, phi_r) as :class:`~swm_gym.physics.params.Geometry`."""
        return Geometry(m_r=self.m_r, phi_r=self.phi_r)

    @property
    def inner_radius(self) -> float:
        """Inner radius of the shell [m] (0 for a solid sphere)."""
        return self.radius - self.shell_thickness

    @property
    def n_magnets(self) -> int:
        """Number of magnets, 2 m_r."""
        return 2 * self.m_r


def _axes_of(geometry: Geometry) -> np.ndarray:
    x = geometry.rotor_axes  # (m_r, 3), with the polarity sign of eq. 1
    return np.concatenate([x, -x], axis=0)  # both ends of each diameter


def magnet_axes(build: RotorBuild) -> np.ndarray:
    """Outward unit axes of the 2 m_r magnets, (2 m_r, 3): +x_i and -x_i of eq. 1.

    The polarity (-1)^(i-1) of eq. 1 only decides which end is which; a pole pair has a magnet
    at both ends of its diameter.
    """
    return _axes_of(build.geometry)


def magnet_centres(build: RotorBuild) -> np.ndarray:
    """Magnet centres [m], (2 m_r, 3), at radius - length/2 along each axis."""
    return (build.radius - build.magnet_length / 2) * magnet_axes(build)


# --------------------------------------------------------------------------- tensor algebra


def solid_cylinder_inertia(mass: float, radius: float, length: float) -> np.ndarray:
    """Centroidal inertia tensor of a solid cylinder with its axis along local z [kg m^2]:
    diag(m (3 a^2 + L^2)/12, m (3 a^2 + L^2)/12, m a^2/2)."""
    t = mass * (3 * radius**2 + length**2) / 12
    return np.diag([t, t, mass * radius**2 / 2])


def rotation_from_z(axis: np.ndarray) -> np.ndarray:
    """Rotation matrix Q with Q e_z = axis/|axis| (Rodrigues; Q = diag(1, -1, -1) for -e_z)."""
    e = np.asarray(axis, dtype=float)
    e = e / np.linalg.norm(e)
    z = np.array([0.0, 0.0, 1.0])
    c = float(e @ z)
    if c < -1 + 1e-15:
        return np.diag([1.0, -1.0, -1.0])
    v = np.cross(z, e)
    vx = np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])
    return np.eye(3) + vx + vx @ vx / (1 + c)


def rotate_inertia(inertia: np.ndarray, Q: np.ndarray) -> np.ndarray:
    """Tensor of a body rotated by Q: Q I Q^T."""
    return Q @ inertia @ Q.T


def parallel_axis(inertia_c: np.ndarray, mass: float, offset: np.ndarray) -> np.ndarray:
    """Inertia about a point at -offset from the centre of mass:
    I_c + m (|d|^2 1 - d d^T), d = offset (the COM seen from the new reference point)."""
    d = np.asarray(offset, dtype=float)
    return inertia_c + mass * (float(d @ d) * np.eye(3) - np.outer(d, d))


def spherical_shell_inertia(density: float, r_in: float, r_out: float) -> tuple[float, np.ndarray]:
    """(mass, inertia tensor about the centre) of a full spherical shell r_in <= r <= r_out:
    m = 4/3 pi rho (r_out^3 - r_in^3), I = 8/15 pi rho (r_out^5 - r_in^5) 1."""
    m = 4.0 / 3.0 * math.pi * density * (r_out**3 - r_in**3)
    i = 8.0 / 15.0 * math.pi * density * (r_out**5 - r_in**5)
    return m, i * np.eye(3)


def _axisym_moments(a: float, z0: float, z1: float, r_in: float, r_out: float) -> np.ndarray:
    """Moments of {rho <= a, z0 <= zeta <= z1, r_in <= |p| <= r_out} (0 <= z0 <= z1): the part of
    a cylinder of radius a, coaxial with a line through the sphere centre, that lies in the
    spherical shell. Returns [V, int zeta dV, int zeta^2 dV, int rho^2 dV] in closed form.

    With u = rho^2 (dV = pi du dzeta) the zeta-range at u is [max(z0, sqrt(r_in^2 - u)),
    min(z1, sqrt(r_out^2 - u))]; each bound is a constant or sqrt(c - u) between breakpoints,
    whose integrals are elementary.
    """
    if a <= 0 or z1 <= z0:
        return np.zeros(4)
    ri2, ro2 = r_in**2, r_out**2
    cuts = {0.0, a * a}
    for b in (ri2 - z0**2, ri2 - z1**2, ro2 - z0**2, ro2 - z1**2, ri2, ro2):
        if 0.0 < b < a * a:
            cuts.add(b)
    us = sorted(cuts)
    out = np.zeros(4)
    for ua, ub in itertools.pairwise(us):
        if ub <= ua:
            continue
        um = 0.5 * (ua + ub)
        if um >= ro2:
            continue
        s_in = math.sqrt(ri2 - um) if um < ri2 else 0.0
        s_out = math.sqrt(ro2 - um)
        lo_is_sqrt, hi_is_sqrt = s_in > z0, s_out < z1
        lo_m = s_in if lo_is_sqrt else z0
        hi_m = s_out if hi_is_sqrt else z1
        if hi_m <= lo_m:
            continue
        hi = _bound_integrals(ro2, ua, ub) if hi_is_sqrt else _const_integrals(z1, ua, ub)
        lo = _bound_integrals(ri2, ua, ub) if lo_is_sqrt else _const_integrals(z0, ua, ub)
        d = hi - lo  # [int g, int g^2, int g^3, int u g] over [ua, ub]
        out += math.pi * np.array([d[0], d[1] / 2, d[2] / 3, d[3]])
    return out


def _const_integrals(k: float, ua: float, ub: float) -> np.ndarray:
    du = ub - ua
    return np.array([k * du, k * k * du, k**3 * du, k * (ub * ub - ua * ua) / 2])


def _bound_integrals(c: float, ua: float, ub: float) -> np.ndarray:
    """Integrals over [ua, ub] of g, g^2, g^3, u g for g = sqrt(c - u) (w = c - u)."""
    wa, wb = max(c - ua, 0.0), max(c - ub, 0.0)
    w32 = wa**1.5 - wb**1.5
    w52 = wa**2.5 - wb**2.5
    return np.array(
        [2 / 3 * w32, (wa * wa - wb * wb) / 2, 2 / 5 * w52, c * 2 / 3 * w32 - 2 / 5 * w52]
    )


def _axisym_tensor(density: float, moments: np.ndarray, axis: np.ndarray, mirrored: bool = False):
    """(mass, first moment (3,), inertia about the centre (3, 3)) of an axisymmetric body with
    local moments [V, int zeta, int zeta^2, int rho^2] about ``axis`` through the centre.
    Local tensor diag(S_zz + S_rr/2, S_zz + S_rr/2, S_rr), rotated onto the axis."""
    V, Mz, Szz, Srr = moments
    if mirrored:  # add the mirror image zeta -> -zeta (the other half of a centred body)
        V, Mz, Szz, Srr = 2 * V, 0.0, 2 * Szz, 2 * Srr
    Q = rotation_from_z(axis)
    local = np.diag([Szz + Srr / 2, Szz + Srr / 2, Srr])
    return density * V, density * Mz * Q[:, 2], density * rotate_inertia(local, Q)


# --------------------------------------------------------------------------- mass properties


@dataclass(frozen=True, eq=False)
class PartProperties:
    """One part's mass [kg], first moment [kg m] and inertia tensor about the rotor centre
    [kg m^2]; ``volume`` [m^3]."""

    name: str
    mass: float
    volume: float
    first_moment: np.ndarray
    inertia: np.ndarray

    @property
    def com(self) -> np.ndarray:
        """Centre of mass [m] (zeros for a massless part)."""
        return self.first_moment / self.mass if self.mass > 0 else np.zeros(3)


@dataclass(frozen=True, eq=False)
class MassProperties:
    """Whole-rotor mass properties with the per-part breakdown (about the rotor centre)."""

    parts: tuple[PartProperties, ...]
    build: RotorBuild = field(repr=False)

    @property
    def mass(self) -> float:
        """Total mass [kg]."""
        return float(sum(p.mass for p in self.parts))

    @property
    def com(self) -> np.ndarray:
        """Centre of mass [m] in the rotor frame (zero by symmetry)."""
        return np.sum([p.first_moment for p in self.parts], axis=0) / self.mass

    @property
    def inertia(self) -> np.ndarray:
        """Inertia tensor about the rotor centre [kg m^2], rotor frame (z = shaft)."""
        return np.sum([p.inertia for p in self.parts], axis=0)

    @property
    def I_t(self) -> float:
        """Transverse moment (I_xx + I_yy)/2 [kg m^2]."""
        J = self.inertia
        return float(J[0, 0] + J[1, 1]) / 2

    @property
    def I_a(self) -> float:
        """Axial (spin) moment I_zz [kg m^2]."""
        return float(self.inertia[2, 2])

    @property
    def principal(self) -> np.ndarray:
        """Principal moments (ascending) of the tensor about the centre [kg m^2]."""
        return np.linalg.eigvalsh(self.inertia)

    def part(self, name: str) -> PartProperties:
        """The part called ``name`` ("magnets", "shell", "shaft")."""
        for p in self.parts:
            if p.name == name:
                return p
        raise KeyError(f"no part {name!r}; parts: {[p.name for p in self.parts]}")


def mass_properties(build: RotorBuild | None = None) -> MassProperties:
    """Mass, centre of mass and inertia tensor of the rotor ``build`` (default construction).

    Parts: "magnets" (2 m_r solid cylinders: centroidal tensor, rotated onto each axis, moved to
    the rotor centre by the parallel-axis theorem), "shell" (the full spherical shell minus the
    material displaced by each magnet and by the shaft, i.e. cylinder ∩ shell in closed form),
    "shaft" (a solid cylinder along z, centred).
    """
    b = build or RotorBuild()
    a = b.magnet_diameter / 2
    L = b.magnet_length
    r_out, r_in = b.radius, b.inner_radius
    parts = []

    # magnets
    m_mag = b.magnet_density * math.pi * a * a * L
    I_c = solid_cylinder_inertia(m_mag, a, L)
    I_mag = np.zeros((3, 3))
    first = np.zeros(3)
    for e, c in zip(magnet_axes(b), magnet_centres(b), strict=True):
        I_mag += parallel_axis(rotate_inertia(I_c, rotation_from_z(e)), m_mag, c)
        first += m_mag * c
    n = b.n_magnets
    parts.append(PartProperties("magnets", n * m_mag, n * math.pi * a * a * L, first, I_mag))

    # shell: full shell minus magnet pockets minus the shaft's bore
    m_sh, I_sh = spherical_shell_inertia(b.shell_density, r_in, r_out)
    V_sh = 4.0 / 3.0 * math.pi * (r_out**3 - r_in**3)
    first_sh = np.zeros(3)
    pocket = _axisym_moments(a, r_out - L, r_out, r_in, r_out)
    for e in magnet_axes(b):
        m_p, f_p, I_p = _axisym_tensor(b.shell_density, pocket, e)
        m_sh, first_sh, I_sh = m_sh - m_p, first_sh - f_p, I_sh - I_p
        V_sh -= pocket[0]
    bs = b.shaft_diameter / 2
    bore = _axisym_moments(bs, 0.0, b.shaft_length / 2, r_in, r_out)
    m_p, f_p, I_p = _axisym_tensor(b.shell_density, bore, np.array([0.0, 0.0, 1.0]), mirrored=True)
    m_sh, first_sh, I_sh = m_sh - m_p, first_sh - f_p, I_sh - I_p
    V_sh -= 2 * bore[0]
    parts.append(PartProperties("shell", m_sh, V_sh, first_sh, I_sh))

    # shaft, centred on the rotor centre along z
    V_shaft = math.pi * bs * bs * b.shaft_length
    m_shaft = b.shaft_density * V_shaft
    I_shaft = solid_cylinder_inertia(m_shaft, bs, b.shaft_length)
    parts.append(PartProperties("shaft", m_shaft, V_shaft, np.zeros(3), I_shaft))
    return MassProperties(parts=tuple(parts), build=b)
