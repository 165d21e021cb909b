"""Print the first-principles rotor mass properties and the split friction numbers.

    python scripts/rotor_mass_properties.py [--spin-check]

Everything comes from swm_gym.physics.mass_properties (docs/rotor_build.md quotes this output):
the per-part mass / inertia table of the default RotorBuild and of variants, the comparison with
Table 3, the spin-bearing drag at 187.5 / 1500 / 6000 / 7500 rpm, the magnetic stiffness of the
switching rows (calibrated and iron-core curves, zero tilt and 5 deg), the tilt damping ratios
with C_TILT, the gyroscopic tilt modes, and the eddy-current order of magnitude.
``--spin-check`` adds open-loop stepping runs (swm_gym.physics.spin.run_open_loop_spin) of the
physical inertia with the split friction (RotorParams.friction_spin / friction_tilt).
"""

from __future__ import annotations

import argparse
import dataclasses
import math

import numpy as np

from swm_gym.physics import mass_properties as mp
from swm_gym.physics import rotor_friction as rf
from swm_gym.physics.torque_curve import calibrated_curve, load_curve

TABLE3_IA, TABLE3_IT = 6.0576e-5, 3.8628e-5
SPEEDS_RPM = (187.5, 1500.0, 6000.0, 7500.0)
K_MARGINAL = 5.0  # N m/rad: softer tilt modes (iron core, 5 deg, rows 3 and 8) are not targeted


def _parts_table(name: str, r: mp.MassProperties) -> None:
    print(f"\n### {name}\n")
    print("| part | mass [g] | I_xx = I_yy [kg m^2] | I_zz [kg m^2] |")
    print("|---|---|---|---|")
    for p in r.parts:
        J = p.inertia
        print(f"| {p.name} | {p.mass * 1e3:.2f} | {J[0, 0]:.4e} | {J[2, 2]:.4e} |")
    J = r.inertia
    print(f"| **total** | **{r.mass * 1e3:.2f}** | **{J[0, 0]:.4e}** | **{J[2, 2]:.4e}** |")
    off = np.max(np.abs(J - np.diag(np.diag(J))))
    print(
        f"\nI_t = {r.I_t:.4e}, I_a = {r.I_a:.4e} kg m^2, I_a/I_t = {r.I_a / r.I_t:.3f}; "
        f"|COM| = {np.linalg.norm(r.com):.1e} m; largest off-diagonal {off:.1e} kg m^2; "
        f"I_t / Table 3 = {r.I_t / TABLE3_IT:.1f}, I_a / Table 3 = {r.I_a / TABLE3_IA:.1f}"
    )


def spin_check(r: mp.MassProperties, c_spin: float) -> None:
    """Open-loop stepping from rest (1 s ramp, 3 s run): held / lost per level and interval."""
    from swm_gym.physics.params import RotorParams, default
    from swm_gym.physics.spin import run_open_loop_spin

    base = default()
    levels = np.array([1, 2, 3, 4, 1, 2, 3, 4])
    dts = np.array([8e-3] * 4 + [1e-3] * 4)
    rotors = {
        f"I physical, c_spin {c_spin:.1e}, c_tilt {rf.C_TILT}": RotorParams(
            I_a=r.I_a, I_t=r.I_t, friction_spin=c_spin, friction_tilt=rf.C_TILT
        ),
        "I physical, c = 0.02 on all axes": RotorParams(I_a=r.I_a, I_t=r.I_t, friction=0.02),
        "Table 3 inertia, c = 0.02 (default preset)": RotorParams(),
    }
    print("\n## Open-loop stepping check (calibrated curve, 1 s ramp, 3 s)\n")
    head = " | ".join(f"n={n} {dt * 1e3:g} ms" for n, dt in zip(levels, dts, strict=True))
    print(f"| rotor | {head} |")
    print("|---" * (len(levels) + 1) + "|")
    for name, rp in rotors.items():
        run = run_open_loop_spin(dataclasses.replace(base, rotor=rp), levels, dts, duration=3.0)
        cells = " | ".join(
            ("held" if h else f"lost ({t:.0f} deg)")
            for h, t in zip(run.held, run.max_tilt_deg, strict=True)
        )
        print(f"| {name} | {cells} |")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--spin-check", action="store_true", help="add open-loop stepping runs")
    args = ap.parse_args()
    b = mp.RotorBuild()
    r = mp.mass_properties(b)
    print("## Mass properties (about the rotor centre, rotor frame, z = shaft)")
    _parts_table("default build: acetal shell 12.7 mm wall, steel shaft 8 x 220 mm", r)
    variants = {
        "aluminium 6061 shell (2700 kg/m^3)": dataclasses.replace(b, shell_density=2700.0),
        "ABS shell (1050 kg/m^3)": dataclasses.replace(b, shell_density=1050.0),
        "acetal shell, aluminium shaft (2700)": dataclasses.replace(b, shaft_density=2700.0),
        "acetal shell, no shaft": dataclasses.replace(b, shaft_diameter=0.0),
    }
    print("\n### variants\n")
    print("| build | mass [kg] | I_t [kg m^2] | I_a [kg m^2] | I_a/I_t |")
    print("|---|---|---|---|---|")
    for name, vb in {"default": b, **variants}.items():
        v = mp.mass_properties(vb)
        print(f"| {name} | {v.mass:.3f} | {v.I_t:.4e} | {v.I_a:.4e} | {v.I_a / v.I_t:.3f} |")
    mag = r.part("magnets")
    it_m = (mag.inertia[0, 0] + mag.inertia[1, 1]) / 2
    ia_m = mag.inertia[2, 2]
    print(
        f"\nmagnets only: {mag.mass * 1e3:.2f} g, I_t = {it_m:.4e}, I_a = {ia_m:.4e} kg m^2: "
        f"{it_m / TABLE3_IT:.2f}x and {ia_m / TABLE3_IA:.2f}x Table 3 "
        f"(ratio I_a/I_t {ia_m / it_m:.4f} vs Table 3 {TABLE3_IA / TABLE3_IT:.4f})"
    )

    W = r.mass * mp.G_STANDARD
    print(f"\n## Spin bearing (two 608-2Z), load = weight {W:.2f} N\n")
    brg = rf.SpinBearing()
    tc, cv, err = rf.spin_drag_fit(W)
    c187 = rf.spin_equivalent_viscous(187.5, W)
    print(
        "| rpm | omega [rad/s] | model M [mN m] | P [W] | c_eq = M/omega [N m s/rad] "
        "| fit Tc + cv w [mN m] | c187 w [mN m] | c = 0.02: M [N m] | P [W] |"
    )
    print("|---|---|---|---|---|---|---|---|---|")
    for rpm in SPEEDS_RPM:
        w = rpm * 2 * math.pi / 60
        M = float(rf.spin_bearing_torque(w, W))
        print(
            f"| {rpm:g} | {w:.1f} | {M * 1e3:.3f} | {M * w:.3f} | {M / w:.2e} "
            f"| {(tc + cv * w) * 1e3:.3f} | {c187 * w * 1e3:.2f} | {0.02 * w:.3f} "
            f"| {0.02 * w * w:.1f} |"
        )
    print(
        f"\nload term 0.5 mu F d = {0.5 * brg.mu * W * brg.bore * 1e3:.3f}"
        f" mN m; Coulomb + viscous fit (187.5-7500 rpm, relative LSQ): T_c = {tc:.3e} N m, "
        f"c_v = {cv:.3e} N m s/rad, max relative error {err:.2f}; c_eq(187.5 rpm) = {c187:.3e}"
    )

    print("\n## Magnetic stiffness of the switching rows (|u_m| = 1 A), N m/rad\n")
    curves = {"calibrated": calibrated_curve(), "iron_core": load_curve("iron_core")}
    stable_tilt: dict[str, list[float]] = {}
    print("| curve | pose | rows | tilt eigenvalues | spin eigenvalue | max abs(T) [N m] |")
    print("|---|---|---|---|---|---|")
    for cname, curve in curves.items():
        poses = [("zero tilt, nominal detent", 0.0, 0.0)]
        if cname == "iron_core":
            poses += [
                ("zero tilt, split detent -3.8 deg", 0.0, math.radians(-3.8)),
                ("zero tilt, split detent +3.8 deg", 0.0, math.radians(3.8)),
            ]
        poses.append(("Rx(5 deg) Rz(gamma_row), held", math.radians(5.0), 0.0))
        for pname, tilt, off in poses:
            rs = rf.row_stiffness(curve, tilt=tilt, gamma_offset=off)
            tilts = np.round(rs.tilt, 2)
            spins = np.round(rs.spin, 2)
            uniq = sorted(
                {(tuple(t), s) for t, s in zip(tilts.tolist(), spins.tolist(), strict=True)}
            )
            for (t1, t2), s in uniq:
                rows = [
                    i + 1
                    for i in range(len(rs.gamma))
                    if tuple(tilts[i]) == (t1, t2) and spins[i] == s
                ]
                tmax = max(float(np.abs(rs.torque[i - 1]).max()) for i in rows)
                print(f"| {cname} | {pname} | {rows} | {t1}, {t2} | {s} | {tmax:.2g} |")
                stable_tilt.setdefault(cname, []).extend(k for k in (t1, t2) if k > 0)

    print(f"\n## Tilt damping ratio with C_TILT = {rf.C_TILT} N m s/rad, I_t = {r.I_t:.4e}\n")
    print("| curve | stable tilt k [N m/rad] | f_n [Hz] | zeta |")
    print("|---|---|---|---|")
    for cname, ks in stable_tilt.items():
        for k in sorted(set(ks)):
            z = float(rf.damping_ratio(rf.C_TILT, k, r.I_t))
            fn = math.sqrt(k / r.I_t) / (2 * math.pi)
            print(f"| {cname} | {k} | {fn:.1f} | {z:.3f} |")
    ks_all = [k for v in stable_tilt.values() for k in v if k >= K_MARGINAL]
    c_lo = rf.c_for_damping_ratio(0.05, max(ks_all), r.I_t)
    c_hi = rf.c_for_damping_ratio(0.2, min(ks_all), r.I_t)
    print(
        f"\nzeta in [0.05, 0.2] for every tilt mode with k >= {K_MARGINAL} N m/rad "
        f"({min(ks_all)}-{max(ks_all)}) needs c in [{c_lo:.3f}, {c_hi:.3f}] N m s/rad"
    )
    rc = rf.row_stiffness(curves["calibrated"])
    ks = float(rc.spin[0])
    print(
        f"spin mode (calibrated, k = {ks:.2f}): "
        f"f_n = {math.sqrt(ks / r.I_a) / 2 / math.pi:.1f} Hz, "
        f"zeta with c_eq(187.5 rpm) = {float(rf.damping_ratio(c187, ks, r.I_a)):.1e}"
    )

    print("\n## Gyroscopic tilt modes (isotropic k = mean calibrated tilt stiffness)\n")
    kbar = float(np.mean(rc.tilt[0]))
    print("| rpm | nutation f [Hz] | zeta | precession f [Hz] | zeta |")
    print("|---|---|---|---|---|")
    for rpm in (0.0, *SPEEDS_RPM):
        w = rpm * 2 * math.pi / 60
        (f1, z1), (f2, z2) = rf.gyroscopic_tilt_modes(kbar, r.I_t, r.I_a, w, rf.C_TILT)
        print(f"| {rpm:g} | {f1:.2f} | {z1:.3f} | {f2:.2f} | {z2:.3f} |")

    print("\n## Eddy-current damping, thin sheet on the stator (order of magnitude)\n")
    print("| sheet | h [mm] | t [mm] | c_tilt [N m s/rad] | c_spin [N m s/rad] |")
    print("|---|---|---|---|---|")
    for mat, sigma in (("Al 6061", 2.5e7), ("Cu", 5.8e7)):
        for h, t in ((0.762, 0.5e-3), (5.0, 1e-3), (20.0, 3e-3)):
            ct, cs = rf.thin_sheet_eddy_damping(sigma, t, rf.EDDY_B2_AREA[h])
            print(f"| {mat} | {h:g} | {t * 1e3:g} | {ct:.2e} | {cs:.2e} |")
    if args.spin_check:
        spin_check(r, c187)


if __name__ == "__main__":
    main()
