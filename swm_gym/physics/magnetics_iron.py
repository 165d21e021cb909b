"""The stator's iron cores by the method of moments (offline only; the ``magnetics`` extra).

Used by ``scripts/compute_iron_models.py`` to make the shipped iron tables
(``swm_gym/data/iron_models.json``) and by tests that recompute points of them; the
environment never imports this module. Derivation, assumptions and range of validity:
docs/model.md, "Iron cores".

Method: each core is a linear, isotropic soft-iron cylinder (relative permeability
``mu_r``) cut into cells of uniform polarization J; J solves the point-matched
method-of-moments system ``(I - S T) J = S B_ext`` of magpylib-material-response
(``apply_demag``; S the susceptibility, T the cells' demagnetizing interaction, B_ext the
applied field at the cells' centroids). The PMs are rigid (susceptibility 0). The system
matrix depends on the core's cells only, so :class:`CoreSolver` assembles it once through
the package's own assembly and factors it; ``tests/test_iron.py`` checks that its solutions
equal ``apply_demag``'s. The mesh is graded along the axis (thin cells at the face that
looks at the rotor, where the PM field varies fastest).

Quantities (one core on the stator axis s = Z, its face ``air_gap`` outside the rotor):

- the cogging energy of one PM whose axis is phi from the core's: the energy of the
  induced magnetization, W = -1/(2 mu0) sum_i J_i . B_pm(x_i) V_i (linear medium), and the
  torque on the PM two ways: -dW/dphi (virtual work, re-solving at each phi) and magpylib's
  force/torque on the PM from the magnetized cells (``getFT``);
- the coil's torque curve with its core (the coil as filament loops, the core magnetized by
  the coil's field at 1 A);
- the coil's flux linkage with and without the core (the core's gain on L).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from swm_gym.physics.magnetics import MU0, MagnetAssumptions, coil_loops, pm_magnet, rotation_to

__all__ = [
    "GEOMETRIES",
    "SHIPPED_MESH",
    "CoreSolver",
    "IronAssumptions",
    "core_cells",
    "pm_direction",
]

# the core's geometry options: "bore" fills the coil's bore (the winding's inner diameter);
# "winding" is a rod of the winding's outer diameter (the volume the first iron-core curve
# treated as iron; the copper occupies it in a real coil)
GEOMETRIES = ("bore", "winding")


@dataclass(frozen=True)
class IronAssumptions:
    """The core's material and mesh (SI).

    Attributes:
        geometry: "bore" (diameter ``coil_id``) or "winding" (diameter ``coil_od``); length
            ``coil_length`` either way (MagnetAssumptions).
        mu_r: relative permeability of the linear core (low-carbon steel below its knee).
        first_layer: thickness of the cell layer at the face [m]; the layers grow by
            ``growth`` toward the back.
        growth: ratio of successive layer thicknesses.
        cell: target in-plane cell size [m].
        pm_meshing: points of the PM in magpylib's force computation.
    """

    geometry: str = "bore"
    mu_r: float = 1000.0
    first_layer: float = 0.4e-3
    growth: float = 1.6
    cell: float = 1.6e-3
    pm_meshing: int = 800

    def __post_init__(self) -> None:
        if self.geometry not in GEOMETRIES:
            raise ValueError(f"geometry: unknown {self.geometry!r}; use one of {GEOMETRIES}")

    def diameter(self, m: MagnetAssumptions) -> float:
        """The core's diameter [m]."""
        return m.coil_id if self.geometry == "bore" else m.coil_od

    def refined(self, factor: float = 0.7) -> IronAssumptions:
        """The same core on a finer mesh (every cell size times ``factor``)."""
        from dataclasses import replace

        return replace(self, first_layer=self.first_layer * factor, cell=self.cell * factor)


# the meshes of the shipped tables (scripts/compute_iron_models.py; its refinement check uses
# each at 0.7x the cell sizes): the wide winding rod gets the same in-plane cell as the bore's
# at a coarser face layer, for its cost grows with the square of the cell count
SHIPPED_MESH = {
    "bore": IronAssumptions(geometry="bore", first_layer=0.28e-3, cell=1.12e-3),
    "winding": IronAssumptions(geometry="winding", first_layer=0.4e-3, cell=1.6e-3, pm_meshing=400),
}


def _layers(length: float, first: float, growth: float) -> list[tuple[float, float]]:
    # (start, thickness) of the axial layers from the face: geometric, the last one filling up
    out, z, t = [], 0.0, first
    while z + t < length - 1e-12:
        out.append((z, t))
        z += t
        t *= growth
    if length - z < 0.5 * out[-1][1]:
        z0, _ = out.pop()
        out.append((z0, length - z0))
    else:
        out.append((z, length - z))
    return out


def core_cells(ia: IronAssumptions, m: MagnetAssumptions | None = None) -> list:
    """The cells (magpylib Cylinder/CylinderSegment, polarization 0) of one core on +Z, its
    face at ``rotor_radius + air_gap``."""
    import magpylib as magpy
    from magpylib_material_response.meshing import mesh_Cylinder

    m = m or MagnetAssumptions()
    d = ia.diameter(m)
    z0 = m.rotor_radius + m.air_gap
    nr = max(1, round(d / 2 / ia.cell))
    nphi = max(4, round(math.pi * d / 2 / ia.cell))
    cells = []
    for zs, t in _layers(m.coil_length, ia.first_layer, ia.growth):
        layer = magpy.magnet.Cylinder(
            polarization=(0, 0, 0), dimension=(d, t), position=(0, 0, z0 + zs + t / 2)
        )
        cells.extend(mesh_Cylinder(layer, (nphi, nr, 1)).children)
    return cells


def pm_direction(phi: float) -> np.ndarray:
    """The PM axis phi from +Z in the XZ plane."""
    return np.array([math.sin(phi), 0.0, math.cos(phi)])


class CoreSolver:
    """One core's method-of-moments system, assembled and factored once.

    ``solve(B)`` gives the cells' polarization J (n, 3) [T] for the applied field B (n, 3)
    [T] at their centroids; ``energy(J, B)`` the induced magnetization's energy in that
    field [J]; ``magnetized()`` the cells with the last J set (magpylib sources)."""

    def __init__(self, ia: IronAssumptions, m: MagnetAssumptions | None = None):
        import scipy.linalg
        from magpylib_material_response import demag

        self.ia, self.m = ia, m or MagnetAssumptions()
        self.cells = core_cells(ia, self.m)
        n = len(self.cells)
        chi = ia.mu_r - 1.0
        self.centroids = np.array([c.centroid for c in self.cells])
        self.volumes = np.array([c.volume for c in self.cells])
        # the package's own point-matched assembly (apply_demag's direct path)
        positions, clusters = demag._analyze_collection(self.cells, "point")
        T = demag._assemble_T_dense(self.cells, positions, clusters, "point")
        self._chi = demag._cell_susceptibilities(
            np.full(3 * n, chi), [c.orientation for c in self.cells]
        )
        Q = demag._subtract_susceptibility_product(T, self._chi)
        self._lu = scipy.linalg.lu_factor(Q, overwrite_a=True, check_finite=False)
        self.n = n

    def solve(self, B: np.ndarray) -> np.ndarray:
        """J (n, 3) [T] for the applied field B (n, 3) [T] at the centroids."""
        import scipy.linalg
        from magpylib_material_response import demag

        rhs = demag._apply_susceptibility(self._chi, np.reshape(B, (3 * self.n,), order="F"))
        x = scipy.linalg.lu_solve(self._lu, rhs, check_finite=False)
        J = np.reshape(x, (self.n, 3), order="F")
        self._J = J
        return J

    def energy(self, J: np.ndarray, B: np.ndarray) -> float:
        """-1/(2 mu0) sum_i J_i . B_i V_i [J]: the energy of the induced magnetization."""
        return float(-0.5 / MU0 * np.sum(np.sum(J * B, axis=1) * self.volumes))

    def magnetized(self, J: np.ndarray | None = None) -> list:
        """The cells as magpylib sources with polarization J (default: the last solve's)."""
        J = self._J if J is None else J
        for c, j in zip(self.cells, J, strict=True):
            c.polarization = tuple(c.orientation.inv().apply(j))
        return self.cells

    def pm(self, phi: float, sign: float = 1.0):
        """A rotor PM on the axis phi from the core's (magnetics._pm)."""
        return pm_magnet(pm_direction(phi), sign, self.m)

    def pm_field(self, phi: float) -> np.ndarray:
        """The field (n, 3) [T] of a PM at phi at the centroids."""
        import magpylib as magpy

        return np.asarray(magpy.getB(self.pm(phi), self.centroids))

    def cogging(self, phi: float) -> float:
        """The cogging energy [J] of one PM at phi (virtual work's potential)."""
        B = self.pm_field(phi)
        return self.energy(self.solve(B), B)

    def cogging_torque_direct(self, phi: float, meshing: int | None = None) -> float:
        """The torque [N m] on one PM at phi from the cells it magnetizes, about the axis that
        turns the PM toward the core (-Y), by magpylib's force computation."""
        import magpylib as magpy

        self.solve(self.pm_field(phi))
        pm = self.pm(phi)
        mesh = self.ia.pm_meshing if meshing is None else meshing
        _, T = magpy.getFT(self.magnetized(), pm, pivot=(0.0, 0.0, 0.0), meshing=mesh)
        return -float(np.asarray(T).reshape(-1, 3).sum(axis=0)[1])

    # -- the coil with its core ------------------------------------------------------------

    def coil_core(self) -> list:
        """The coil at 1 A (filament loops) and its core magnetized by the loops' field: the
        sources of the EM's current-linear field (the core's response to the PMs is the
        cogging, apart by linearity)."""
        import magpylib as magpy

        loops = coil_loops(self.m)
        self.solve(np.asarray(magpy.getB(loops, self.centroids, sumup=True)))
        return [*loops, *self.magnetized()]

    def coil_torque(self, phi: float, sources: list, meshing: int = 200) -> float:
        """The torque [N m] of ``sources`` (coil_core) on one outward PM at phi, about the axis
        that turns it toward the coil, by magpylib's force computation (``meshing`` points:
        200 as magnetics.pole_pair_torque, whose air-core curve it reproduces)."""
        import magpylib as magpy

        _, T = magpy.getFT(sources, self.pm(phi), pivot=(0.0, 0.0, 0.0), meshing=meshing)
        return -float(np.asarray(T).reshape(-1, 3).sum(axis=0)[1])

    def core_flux_linkage(self, n_rho: int = 24, n_az: int = 4) -> float:
        """The flux linkage [Wb] of the coil (1 A) with the field of its magnetized core
        (``coil_core`` first): sum over the loops of turns x the core field's flux through the
        loop's disc (Gauss-Legendre in rho on [0, r_core] and [r_core, r_loop], averaged over
        ``n_az`` azimuths). L = L_air + this, per coil."""
        import magpylib as magpy

        m = self.m
        rc = 0.5 * self.ia.diameter(m)
        x, w = np.polynomial.legendre.leggauss(n_rho)
        z0 = m.rotor_radius + m.air_gap
        total = 0.0
        cells = self.magnetized()
        for ir in range(m.n_r):
            rl = 0.5 * (m.coil_id + (m.coil_od - m.coil_id) * (ir + 0.5) / m.n_r)
            spans = [(0.0, min(rc, rl))] + ([(rc, rl)] if rl > rc else [])
            rho, wt = [], []
            for lo, hi in spans:
                rho.append(lo + (hi - lo) * (x + 1) / 2)
                wt.append(w * (hi - lo) / 2)
            rho_a, wt_a = np.concatenate(rho), np.concatenate(wt)
            az = np.arange(n_az) * (2 * math.pi / n_az) + 0.3
            for iz in range(m.n_z):
                z = z0 + m.coil_length * (iz + 0.5) / m.n_z
                pts = np.stack(
                    [
                        (rho_a[:, None] * np.cos(az)).ravel(),
                        (rho_a[:, None] * np.sin(az)).ravel(),
                        np.full(rho_a.size * n_az, z),
                    ],
                    axis=1,
                )
                bz = np.asarray(magpy.getB(cells, pts, sumup=True))[:, 2].reshape(-1, n_az)
                flux = float(np.sum(bz.mean(axis=1) * wt_a * 2 * math.pi * rho_a))
                total += m.turns / (m.n_r * m.n_z) * flux
        return total


def rotor_pm_sources(m: MagnetAssumptions, rot=None) -> list:
    """The rotor's 16 PMs (the paper's layout, swm_gym.physics.params.Geometry), turned by
    the scipy Rotation ``rot`` about the centre."""
    from swm_gym.physics.params import Geometry

    out = []
    for x in Geometry().rotor_axes:
        for sign in (1.0, -1.0):
            pm = pm_magnet(sign * x, sign, m)
            if rot is not None:
                pm.rotate(rot, anchor=0)
            out.append(pm)
    return out


def stator_cores_energy(solver: CoreSolver, rot) -> tuple[float, np.ndarray]:
    """The cogging energy [J] of all 20 cores in the field of the whole rotor turned by
    ``rot``, each core solved by the method of moments in the field of all 16 PMs (no
    core-core coupling), and the mean axial polarization of each core (20,) [T]. Every core
    has the same cells turned, so one factored system serves them all (the field is
    turned into the core's frame and back)."""
    import magpylib as magpy

    from swm_gym.physics.params import Geometry

    pms = rotor_pm_sources(solver.m, rot)
    total = 0.0
    axial = []
    for s in Geometry().stator_axes:
        for axis in (s, -s):
            rc = rotation_to(axis)
            pts = rc.apply(solver.centroids)
            B = rc.inv().apply(np.asarray(magpy.getB(pms, pts, sumup=True)))
            J = solver.solve(B)
            total += solver.energy(J, B)
            axial.append(float(np.sum(J[:, 2] * solver.volumes) / solver.volumes.sum()))
    return total, np.array(axial)
