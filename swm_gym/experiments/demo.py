"""``swm-gym demo``: the open-loop switching spin of docs/index.md, as a user first runs it."""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

import numpy as np

import swm_gym.physics.params as P
from swm_gym.files import claim_out_dir
from swm_gym.files.atomic import save_figure, use_file_backend, write_text
from swm_gym.physics.spin import run_open_loop_spin
from swm_gym.physics.switching import symmetry

__all__ = ["demo"]


def demo(args: argparse.Namespace) -> int:
    """``swm-gym demo``: the switching controller spins the rotor up, open loop; prints the
    spin and tilt over time and writes demo.json and demo.png to ``args.out``. Exit code 2
    on a bad argument."""
    params = P.PRESETS[args.preset]()
    sym = symmetry(params.geometry)
    if not 1 <= args.level <= sym.n_max:
        print(f"error: --level must be in 1..{sym.n_max}, got {args.level}", file=sys.stderr)
        return 2
    dts = args.switch_interval_ms * 1e-3
    try:
        P.Timing(switch_interval=dts)
    except ValueError as e:
        print(f"error: --switch-interval-ms: {e}", file=sys.stderr)
        return 2
    if args.duration <= params.timing.ramp_time + 0.5:
        print(
            f"error: --duration must exceed the {params.timing.ramp_time} s ramp by > 0.5 s",
            file=sys.stderr,
        )
        return 2
    target_rpm = args.level * math.degrees(sym.psi_min) / dts / 6
    print(
        f"SWM open-loop spin demo: preset {params.name!r}, level n = {args.level}, "
        f"dt_s = {args.switch_interval_ms} ms -> {target_rpm:.1f} rpm after a "
        f"{params.timing.ramp_time} s start-up ramp, no inclination current"
    )
    t0 = time.time()
    run = run_open_loop_spin(
        params,
        np.array([args.level]),
        np.array([dts]),
        args.duration,
        window=min(1.0, args.duration - params.timing.ramp_time - 0.25),
    )
    wall = time.time() - t0
    rpm = np.gradient(run.gamma[:, 0], run.t) * 30 / math.pi
    half = max(10, round(2.5 * dts / params.timing.control_period))  # average over 5 steps
    print(f"{'t [s]':>6} {'spin [rpm]':>11} {'tilt [deg]':>11}   (spin averaged over 5 steps)")
    for tt in np.arange(0.0, args.duration + 1e-9, args.duration / 10):
        i = round(tt / (run.t[1] - run.t[0]))
        lo, hi = max(0, i - half), min(len(rpm), i + half)
        print(f"{run.t[i]:>6.2f} {rpm[lo:hi].mean():>11.1f} {run.tilt_deg[i, 0]:>11.4f}")
    status = "HELD" if run.held[0] else "LOST"
    print(
        f"mean spin over the last window: {run.mean_rate[0] * 30 / math.pi:.2f} rpm "
        f"(target {target_rpm:.2f}), max tilt {run.max_tilt_deg[0]:.4f} deg -> {status}"
    )
    print(f"simulated {args.duration} s in {wall:.1f} s wall ({run.n_sub} RK4 substeps/ms)")
    out = Path(args.out)
    claim_out_dir(out, "swm-gym demo", overwrite=args.overwrite).release()
    write_text(
        out / "demo.json",
        json.dumps(
            {
                "level": args.level,
                "switch_interval_ms": args.switch_interval_ms,
                "target_rpm": target_rpm,
                "mean_rpm": float(run.mean_rate[0] * 30 / math.pi),
                "max_tilt_deg": float(run.max_tilt_deg[0]),
                "held": bool(run.held[0]),
            },
            indent=1,
        ),
    )
    try:
        import matplotlib

        use_file_backend(matplotlib)
        import matplotlib.pyplot as plt
    except ImportError:
        print(f"wrote {out / 'demo.json'} (install matplotlib for the plot)")
        return 0
    fig, ax = plt.subplots(2, 1, figsize=(7, 5), sharex=True)
    kernel = np.ones(2 * half) / (2 * half)
    ax[0].plot(run.t, rpm, lw=0.4, color="0.75", label="instantaneous")
    ax[0].plot(run.t, np.convolve(rpm, kernel, mode="same"), lw=1.2, label="mean over 5 steps")
    ax[0].axhline(target_rpm, color="k", ls="--", lw=0.8, label="target")
    ax[0].set_ylabel("spin rate [rpm]")
    ax[0].legend()
    ax[1].plot(run.t, run.tilt_deg[:, 0], lw=0.8)
    ax[1].set_ylabel("shaft tilt [deg]")
    ax[1].set_xlabel("time [s]")
    fig.suptitle(f"Open-loop switching spin, n = {args.level}, dt_s = {args.switch_interval_ms} ms")
    fig.tight_layout()
    save_figure(fig, out / "demo.png")
    print(f"wrote {out / 'demo.json'} and {out / 'demo.png'}")
    return 0
