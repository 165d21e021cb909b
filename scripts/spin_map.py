"""Map of spin level x switching interval -> held / lost, for a parameter preset.

Each case starts at rest in the row-1 detent, runs the switching controller alone with the
preset's start-up ramp, and is "held" when, over the last second, its mean spin rate is
within 1 % of n psi_min/dt_s and its tilt stays below 0.5 deg (swm_gym.spin).

    python scripts/spin_map.py --out docs/spin_map.json [--preset default] [--duration 2.5]
    python scripts/spin_map.py --preset physical --coil-dynamics --out docs/spin_map_physical.json
    python scripts/spin_map.py --preset physical_v1 --coil-dynamics --no-cogging --out OUT
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import time
from pathlib import Path

import numpy as np

import swm_gym.physics.params as P
from swm_gym.physics.spin import max_spin_torque, run_open_loop_spin
from swm_gym.physics.switching import symmetry


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--out", type=Path, default=Path("docs/spin_map.json"))
    ap.add_argument("--preset", choices=sorted(P.PRESETS), default="default")
    ap.add_argument(
        "--coil-dynamics",
        action="store_true",
        help="drive the coils through the coil model (R, L, back-EMF, supply, current loop)",
    )
    ap.add_argument("--no-cogging", action="store_true", help="the preset's iron without cogging")
    ap.add_argument(
        "--no-iron-losses", action="store_true", help="the preset's iron without its loss drag"
    )
    ap.add_argument("--duration", type=float, default=2.5)
    ap.add_argument("--intervals-ms", type=str, default="16,8,4,2,1")
    ap.add_argument("--no-fine-start", action="store_true")
    args = ap.parse_args()
    params = P.PRESETS[args.preset]()
    if args.no_cogging or args.no_iron_losses:
        if not params.iron.active:
            ap.error(f"--no-cogging/--no-iron-losses: preset {args.preset!r} has no iron terms")
        iron = dataclasses.replace(
            params.iron,
            cogging=params.iron.cogging and not args.no_cogging,
            losses=params.iron.losses and not args.no_iron_losses,
        )
        params = dataclasses.replace(params, iron=iron)
    sym = symmetry(params.geometry)
    levels = np.arange(1, sym.n_max + 1)
    rows = []
    t0 = time.time()
    t_max = max_spin_torque(params)
    for ms in [float(x) for x in args.intervals_ms.split(",")]:
        dts = ms * 1e-3
        drag = params.rotor.friction_axes[2] * levels * sym.psi_min / dts
        for n in levels[drag > t_max]:
            rows.append(
                {
                    "level": int(n),
                    "switch_interval_ms": ms,
                    "target_rpm": float(n * sym.psi_min / dts * 30 / math.pi),
                    "held": False,
                    "reason": f"viscous drag {params.rotor.friction_axes[2] * n * sym.psi_min / dts:.2f}"  # noqa: E501
                    f" N m exceeds the largest spin torque {t_max:.2f} N m",
                }
            )
        sim = levels[drag <= t_max]
        if len(sim) == 0:
            continue
        run = run_open_loop_spin(
            params,
            sim,
            np.full(len(sim), dts),
            args.duration,
            fine_start=not args.no_fine_start,
            coil_dynamics=args.coil_dynamics,
        )
        for i, n in enumerate(sim):
            rows.append(
                {
                    "level": int(n),
                    "switch_interval_ms": ms,
                    "target_rpm": float(run.target_rate[i] * 30 / math.pi),
                    "mean_rpm": float(run.mean_rate[i] * 30 / math.pi),
                    "max_tilt_deg": float(run.max_tilt_deg[i]),
                    "held": bool(run.held[i]),
                    "n_sub": run.n_sub,
                    "reason": "simulated",
                }
            )
        print(f"dt_s = {ms} ms done ({time.time() - t0:.0f} s)", flush=True)
    out = {
        "preset": args.preset,
        "friction": params.rotor.friction_axes.tolist(),
        "coil_dynamics": args.coil_dynamics,
        "ramp_time_s": params.timing.ramp_time,
        "duration_s": args.duration,
        "fine_start": not args.no_fine_start,
        "max_spin_torque_nm": t_max,
        "cases": rows,
    }
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(out, indent=1))
    rows.sort(key=lambda r: (-r["switch_interval_ms"], r["level"]))
    print(f"{'n':>2} {'dt_s ms':>7} {'target rpm':>10} {'mean rpm':>10} {'tilt deg':>9} held")
    for r in rows:
        if r["reason"] == "simulated":
            print(
                f"{r['level']:>2} {r['switch_interval_ms']:>7} {r['target_rpm']:>10.1f} "
                f"{r['mean_rpm']:>10.1f} {r['max_tilt_deg']:>9.3f} {r['held']}"
            )
        else:
            print(
                f"{r['level']:>2} {r['switch_interval_ms']:>7} {r['target_rpm']:>10.1f} "
                f"{'-':>10} {'-':>9} {r['held']} ({r['reason']})"
            )


if __name__ == "__main__":
    main()
