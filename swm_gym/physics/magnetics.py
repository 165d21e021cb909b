"""First-principles pole-pair torque f(phi) with magpylib (offline only; optional extra).

Used by ``scripts/compute_torque_curve.py`` to make the shipped tables, and by a test that
recomputes a few points. The environment never imports this module.

Model (every assumption is listed in docs/torque_curve.md):
- PM: cylinder 12.7 mm x 12.7 mm, axial polarization 1.35 T (Table 2), axis radial, outer
  face flush with the rotor surface (radius 76.2 mm).
- EM: axis radial, inner face 0.762 mm outside the rotor surface (air gap, Table 2).
  "air_core": 1050 turns of circular loops filling a winding of outer diameter 19.05 mm
  (Table 2), inner diameter ``coil_id`` and length ``coil_length`` (not given by the paper),
  discretized in ``n_r`` x ``n_z`` loops. "iron_core": the pole as an equivalent magnet, a
  19.05 mm cylinder of length ``coil_length`` whose polarization is ``mu_app`` mu0 N I/L
  (the solenoid's equivalent magnetization times an apparent permeability).
- A pole pair is two magnets (or coils) at both ends of one diameter, both with their
  moment along the pair axis (+r for the PMs, +s for the EMs at positive current), so the
  EM pair attracts the PM pair toward alignment: f > 0 (docs/model.md, sign convention).
- f(phi) is the torque on the PM pair about the rotor centre, along (r x s)/|r x s|.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["MagnetAssumptions", "coil_loops", "pm_magnet", "pole_pair_torque", "rotation_to"]

MU0 = 4e-7 * math.pi


@dataclass(frozen=True)
class MagnetAssumptions:
    """Dimensions and material data [SI]; defaults are those of the shipped tables."""

    rotor_radius: float = 0.0762
    pm_diameter: float = 0.0127
    pm_length: float = 0.0127
    pm_polarization: float = 1.35
    air_gap: float = 0.762e-3
    turns: int = 1050
    coil_od: float = 0.01905
    coil_id: float = 0.00635
    coil_length: float = 0.01905
    n_r: int = 4
    n_z: int = 8
    mu_app: float = 3.7
    pm_meshing: int = 200


def rotation_to(axis: np.ndarray):
    from scipy.spatial.transform import Rotation

    z = np.array([0.0, 0.0, 1.0])
    axis = axis / np.linalg.norm(axis)
    c = float(axis @ z)
    if c < -1 + 1e-12:
        return Rotation.from_rotvec([math.pi, 0.0, 0.0])
    v = np.cross(z, axis)
    s = np.linalg.norm(v)
    if s < 1e-15:
        return Rotation.identity()
    return Rotation.from_rotvec(v / s * math.atan2(s, c))


def coil_loops(a: MagnetAssumptions, sign: float = 1.0) -> list:
    """The coil at 1 A on +Z as ``n_r x n_z`` filament loops, moment along ``sign`` Z."""
    import magpylib as magpy

    z0 = a.rotor_radius + a.air_gap
    loops = []
    for ir in range(a.n_r):
        d = a.coil_id + (a.coil_od - a.coil_id) * (ir + 0.5) / a.n_r
        for iz in range(a.n_z):
            z = z0 + a.coil_length * (iz + 0.5) / a.n_z
            loops.append(
                magpy.current.Circle(
                    current=sign * a.turns / (a.n_r * a.n_z), diameter=d, position=(0, 0, z)
                )
            )
    return loops


def _em(axis: np.ndarray, sign: float, model: str, a: MagnetAssumptions):
    """One EM at the +axis end, moment sign*axis for 1 A."""
    import magpylib as magpy

    rot = rotation_to(axis)
    z0 = a.rotor_radius + a.air_gap
    if model == "air_core":
        obj = magpy.Collection(*coil_loops(a, sign))
    elif model == "iron_core":
        J = sign * a.mu_app * MU0 * a.turns / a.coil_length
        obj = magpy.magnet.Cylinder(  # type: ignore[assignment]
            polarization=(0, 0, J),
            dimension=(a.coil_od, a.coil_length),
            position=(0, 0, z0 + a.coil_length / 2),
        )
    else:
        raise ValueError(f"model: unknown {model!r}; use 'air_core' or 'iron_core'")
    obj.rotate(rot, anchor=0)
    return obj


def pm_magnet(axis: np.ndarray, sign: float, a: MagnetAssumptions):
    import magpylib as magpy

    m = magpy.magnet.Cylinder(
        polarization=(0, 0, sign * a.pm_polarization),
        dimension=(a.pm_diameter, a.pm_length),
        position=(0, 0, a.rotor_radius - a.pm_length / 2),
    )
    m.rotate(rotation_to(axis), anchor=0)
    return m


def pole_pair_torque(
    phi: np.ndarray, model: str = "air_core", assumptions: MagnetAssumptions | None = None
) -> np.ndarray:
    """f(phi) [N m/A] of one EM pole pair (1 A) on one PM pole pair, for angles phi [rad].

    The EM pair axis is s = Z; the PM pair axis r = [sin phi, 0, cos phi]; f = -T_y, the
    torque component along (r x s)/|r x s| = -Y (for 0 < phi < pi).
    """
    import magpylib as magpy

    a = assumptions or MagnetAssumptions()
    s = np.array([0.0, 0.0, 1.0])
    out = []
    for p in np.atleast_1d(np.asarray(phi, dtype=float)):
        r = np.array([math.sin(p), 0.0, math.cos(p)])
        # the far EM at -s carries the moment +s too: its local moment points along -axis
        ems = magpy.Collection(_em(s, 1.0, model, a), _em(-s, -1.0, model, a))
        pms = magpy.Collection(pm_magnet(r, 1.0, a), pm_magnet(-r, -1.0, a))
        mesh = {m: a.pm_meshing for m in pms.children}
        _, T = magpy.getFT(ems, pms, pivot=(0.0, 0.0, 0.0), meshing=mesh)
        out.append(-float(np.asarray(T).reshape(-1, 3)[0, 1]))
    return np.array(out)
