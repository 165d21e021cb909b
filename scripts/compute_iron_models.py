"""Compute the stator cores' tables by the method of moments and write them as package data
(swm_gym/data/iron_models.json): per core geometry ("bore", "winding") the PM-iron cogging
curve (virtual work, fitted), its check against magpylib's direct force, the bore core's
torque curve and L gain, the flux waveform behind the iron losses and the saturation margin.

Needs the ``magnetics`` extra (magpylib, magpylib-material-response). Models and every
assumption: swm_gym/physics/magnetics_iron.py, swm_gym/physics/iron.py and docs/model.md,
"Iron cores". About 15 minutes on one core; prints a line per stage.

    python scripts/compute_iron_models.py [--out swm_gym/data/iron_models.json] [--quick]
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import time
from pathlib import Path

import numpy as np

# the bore curve's fit is the shipped magpylib curves' (same widths, same ridge; run as a
# script, this folder is on the path)
from compute_torque_curve import WIDTHS_DEG, fit_curve  # type: ignore[import-not-found]

from swm_gym.physics.coil import filament_inductance
from swm_gym.physics.magnetics import MU0, MagnetAssumptions
from swm_gym.physics.magnetics_iron import (
    SHIPPED_MESH,
    CoreSolver,
    rotor_pm_sources,
    stator_cores_energy,
)

# the core material (docs/model.md, "Iron cores"): a solid low-carbon steel rod
CONDUCTIVITY = 6.0e6  # [S/m] (1010-1018 steel, 5-7 MS/m)
STEINMETZ_ETA = 500.0  # hysteresis energy per cycle at 1 T [J/m^3] (annealed low-carbon steel)
STEINMETZ_BETA = 1.6  # Steinmetz exponent
POLES_PER_REV = 4  # electrical periods of a core's flux per revolution (8 PMs per layer)


def log(msg: str, t0: float) -> None:
    print(f"[{time.time() - t0:7.1f} s] {msg}", flush=True)


def cogging(cs: CoreSolver, step_deg: float, t0: float) -> dict:
    phi_deg = np.concatenate([np.arange(0.0, 40.0, step_deg), np.arange(40.0, 90.01, 2.0)])
    phi = np.radians(phi_deg)
    W = np.array([cs.cogging(p) for p in phi])
    from scipy.interpolate import CubicSpline

    # the energy is even in phi: mirror it for the spline's derivative at 0
    spl = CubicSpline(np.concatenate([-phi[:0:-1], phi]), np.concatenate([W[:0:-1], W]))
    tau = spl(phi, 1)
    i = int(np.argmax(tau))
    log(f"  cogging: peak {tau[i]:.4f} N m at {phi_deg[i]:.1f} deg, e(0) {W[0]:.4e} J", t0)
    check_deg = [2.0, 4.0, 6.0, 8.0, 10.0, 14.0]
    direct = [cs.cogging_torque_direct(math.radians(p)) for p in check_deg]
    vw = spl(np.radians(check_deg), 1)
    rel = [abs(d - v) / max(abs(tau).max(), 1e-30) for d, v in zip(direct, vw, strict=True)]
    log(f"  direct force vs virtual work at {check_deg} deg: {max(rel):.1%} of the peak", t0)
    return {
        "table": {"phi_deg": phi_deg.tolist(), "energy_j": W.tolist(), "torque_nm": tau.tolist()},
        "peak_deg": float(phi_deg[i]),
        "peak_nm": float(tau[i]),
        "check": {
            "phi_deg": check_deg,
            "direct_nm": direct,
            "virtual_work_nm": vw.tolist(),
            "max_rel_to_peak": max(rel),
        },
    }


def coil_curve(cs: CoreSolver, m: MagnetAssumptions, t0: float) -> dict:
    """The coil + core torque curve f(phi) of a pole pair: 2 [tau1(phi) + tau1(pi - phi)]."""
    src = cs.coil_core()
    phi_deg = np.concatenate([np.arange(0.0, 40.0, 1.0), np.arange(40.0, 90.01, 2.5)])
    one = {p: cs.coil_torque(math.radians(p), src) for p in phi_deg}
    far = {p: cs.coil_torque(math.radians(180.0 - p), src) for p in phi_deg[::4]}
    # the far side (the PM beyond the rotor's centre) is smooth and small: interpolated
    fk = np.array(sorted(far))
    one.update({180.0 - p: float(np.interp(p, fk, [far[k] for k in fk])) for p in phi_deg})
    f = np.array([2.0 * (one[p] + one[180.0 - p]) for p in phi_deg])
    psi_core = cs.core_flux_linkage()
    L_air = filament_inductance(m.turns, m.coil_od, m.coil_id, m.coil_length, 0.5 * 0.297e-3)
    i = int(np.argmax(f))
    phi = np.radians(phi_deg)
    w = fit_curve(phi, f)
    b = np.radians(WIDTHS_DEG)
    err = float(np.max(np.abs(phi * (np.exp(-((phi[:, None] / b) ** 2)) @ w) - f)))
    log(
        f"  torque curve: fit error {err:.2e} N m/A; peak {f[i]:.4f} N m/A at "
        f"{phi_deg[i]:.0f} deg; L gain {1 + psi_core / L_air:.3f} (core flux linkage "
        f"{psi_core:.3e} Wb, air L {L_air:.3e} H)",
        t0,
    )
    return {
        "table": {"phi_deg": phi_deg.tolist(), "torque_nm_per_a": f.tolist()},
        "fit": {"widths_rad": b.tolist(), "weights": w.tolist(), "max_abs_error": err},
        "peak_deg": float(phi_deg[i]),
        "peak_nm_per_a": float(f[i]),
        "inductance_gain": float(1 + psi_core / L_air),
        "air_inductance_h": float(L_air),
    }


def spin_waveform(cs: CoreSolver, t0: float) -> dict:
    """The mean axial polarization of the cores over one electrical period of the spin at zero
    tilt (the whole rotor on every core), its harmonics, the total cogging energy's ripple,
    and the largest polarization in a core (PM bias alone and with 1 A)."""
    from scipy.spatial.transform import Rotation

    gam = np.radians(np.arange(0.0, 90.0, 2.0))
    E, Bz = [], []
    for g in gam:
        e, ax = stator_cores_energy(cs, Rotation.from_rotvec([0, 0, g]))
        E.append(e)
        Bz.append(ax[0])
    E, Bz = np.array(E), np.array(Bz)
    spec = np.fft.rfft(Bz) / len(Bz)
    amp = 2 * np.abs(spec[1:8])
    dE = np.gradient(E, gam)
    log(
        f"  spin: core flux {Bz.min():.3f}..{Bz.max():.3f} T, harmonics {np.round(amp, 3)}, "
        f"spin cogging up to {np.abs(dE).max():.4f} N m",
        t0,
    )
    return {
        "gamma_deg": np.degrees(gam).tolist(),
        "energy_j": E.tolist(),
        "axial_polarization_t": Bz.tolist(),
        "harmonic_amplitudes_t": amp.tolist(),
        "spin_cogging_max_nm": float(np.abs(dE).max()),
    }


def losses(cs: CoreSolver, wave: dict, m: MagnetAssumptions) -> dict:
    """The iron-loss drag of all 20 cores from the flux waveform (physics.iron)."""
    d = cs.ia.diameter(m)
    a = d / 2
    V = math.pi * a * a * m.coil_length
    n_cores = 20
    B = np.asarray(wave["axial_polarization_t"])
    b_peak = 0.5 * (B.max() - B.min())
    # hysteresis: the major loop once per electrical period: P = eta B^beta f_e per volume,
    # f_e = POLES w / (2 pi): a constant drag T_h = P / w
    T_h = n_cores * V * STEINMETZ_ETA * b_peak**STEINMETZ_BETA * POLES_PER_REV / (2 * math.pi)
    mu = MU0 * cs.ia.mu_r
    eddy = []
    for n, bn in enumerate(wave["harmonic_amplitudes_t"], start=1):
        # classical eddy power sigma (n P w)^2 bn^2 a^2 / 16 per volume -> drag c_n w
        c = n_cores * V * CONDUCTIVITY * (n * POLES_PER_REV) ** 2 * bn**2 * a * a / 16
        kappa = a * math.sqrt(mu * CONDUCTIVITY * n * POLES_PER_REV / 2)  # x = kappa sqrt(w)
        if c > 1e-3 * T_h / 20.0:
            eddy.append([c, kappa])
    return {"T_h": T_h, "w_h": 0.5, "eddy": eddy, "b_peak_t": b_peak}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--out", type=Path, default=Path("swm_gym/data/iron_models.json"))
    ap.add_argument("--quick", action="store_true", help="coarse grids (a smoke run)")
    ap.add_argument(
        "--only", choices=("bore", "winding"), help="recompute one geometry, keep the other's"
    )
    args = ap.parse_args()
    from magpylib_material_response.logging_config import disable_logging

    disable_logging()
    t0 = time.time()
    m = MagnetAssumptions()
    out: dict = {
        "description": "Stator iron cores by the method of moments; see docs/model.md, 'Iron "
        "cores'. Generated by scripts/compute_iron_models.py.",
        "magnets": dataclasses.asdict(m),
        "material": {
            "conductivity_s_per_m": CONDUCTIVITY,
            "steinmetz_eta_j_per_m3": STEINMETZ_ETA,
            "steinmetz_beta": STEINMETZ_BETA,
        },
        "geometries": {},
    }
    if args.only and args.out.exists():
        out["geometries"] = json.loads(args.out.read_text())["geometries"]
    for geo in (args.only,) if args.only else ("bore", "winding"):
        ia = SHIPPED_MESH[geo]
        if args.quick:
            ia = dataclasses.replace(ia, cell=3e-3, first_layer=1e-3, pm_meshing=200)
        cs = CoreSolver(ia, m)
        log(f"{geo}: {cs.n} cells, mu_r {ia.mu_r}", t0)
        g: dict = {"assumptions": dataclasses.asdict(ia), "cells": cs.n}
        g["cogging"] = cogging(cs, 2.0 if args.quick else 0.5, t0)
        # the second discretization: a finer mesh at the curve's peak region
        fine = CoreSolver(ia.refined(), m)
        ph = [math.radians(p) for p in (0.0, 4.0, 6.0, 8.0)]
        e1 = np.array([cs.cogging(p) for p in ph])
        e2 = np.array([fine.cogging(p) for p in ph])
        s1 = (e1[3] - e1[1]) / math.radians(4.0)
        s2 = (e2[3] - e2[1]) / math.radians(4.0)
        g["refinement"] = {
            "cells": fine.n,
            "energy0_j": [float(e1[0]), float(e2[0])],
            "mean_torque_4_8_deg_nm": [float(s1), float(s2)],
        }
        log(f"  refined ({fine.n} cells): e(0) {e1[0]:.4e} -> {e2[0]:.4e} J, "
            f"mean torque 4-8 deg {s1:.4f} -> {s2:.4f} N m", t0)  # fmt: skip
        if geo == "bore":
            g["torque_curve"] = coil_curve(cs, m, t0)
        wave = spin_waveform(cs, t0)
        g["spin"] = wave
        g["losses"] = losses(cs, wave, m)
        # saturation: the largest |J| in a core with the PM aligned, alone and with 1 A
        Jpm = cs.solve(cs.pm_field(0.0))
        import magpylib as magpy

        from swm_gym.physics.magnetics import coil_loops

        Ji = cs.solve(np.asarray(magpy.getB(coil_loops(m), cs.centroids, sumup=True)))
        g["saturation"] = {
            "pm_aligned_max_t": float(np.linalg.norm(Jpm, axis=1).max()),
            "pm_aligned_mean_axial_t": float(np.sum(Jpm[:, 2] * cs.volumes) / cs.volumes.sum()),
            "one_amp_max_t": float(np.linalg.norm(Ji, axis=1).max()),
            "one_amp_mean_axial_t": float(np.sum(Ji[:, 2] * cs.volumes) / cs.volumes.sum()),
        }
        log(f"  saturation: {g['saturation']}", t0)
        out["geometries"][geo] = g
    # the pair model against the whole rotor on one core (the PMs' cross terms)
    out["rotor_check"] = "tests/test_iron.py"
    args.out.write_text(json.dumps(out, indent=1))
    log(f"wrote {args.out}", t0)
    _ = rotor_pm_sources


if __name__ == "__main__":
    main()
