"""Can the target be held at all? The torque the action's box and the current limits leave
unmet at the target pose, period by period (docs/benchmark.md, "The adaptive MPC on the
stress suite").

For each period of an episode run by ``--policy``, at the target pose with the spin angle and
the switching row of that period: the smallest residual |K_xy (u_spin + du) + T_ext|_inf
(the tilt torque the coils can not supply to hold the target against the external torque
T_ext) over the increments du that keep the spin torque (K_z du = 0), keep every coil within
+-u_sat and request at most ``torque_scale`` per axis (the action's box; ``--no-box``: the
current limits only). A linear program per period (scipy's HiGHS), on the true plant's
curve. Prints, per episode, the share of the steady window's periods with a residual
> 1 mN m, the mean and largest residual, and the episode's steady RMS error; then the same
episodes with the action's torque scale doubled (``--scale2``).

    python scripts/holding_capacity.py --scenario steps_17deg --seeds 3000014,3000010
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import warnings

import gymnasium as gym
import numpy as np
from scipy.optimize import linprog

import swm_gym  # noqa: F401
from swm_gym.control.context import (
    context_from_env,
    nominal_torque_matrix,
    spin_row_currents,
    unpack_obs,
)
from swm_gym.control.registry import CONTROLLERS
from swm_gym.envs import true_state
from swm_gym.experiments.scenarios import env_kwargs
from swm_gym.experiments.suite_file import load_suite

TOL_NM = 1e-3


def residual(ctx, ang, u_spin, T_req, curve_scale, box: bool) -> float:
    """min t: |K_xy (u_spin + du) - T_req|_inf <= t, K_z du = 0, |u_spin + du| <= u_sat and,
    with ``box``, |K_nom,xy du| <= torque_scale (the request's box) [N m]."""
    K_nom = nominal_torque_matrix(ctx, ang[None])[0]
    K = curve_scale * K_nom
    m = K.shape[1]
    us = ctx.params.coils.u_sat
    base = K[:2] @ u_spin - T_req
    A, b = [], []
    for i in range(2):
        A += [np.r_[K[i], -1.0], np.r_[-K[i], -1.0]]
        b += [-base[i], base[i]]
        if box:
            A += [np.r_[K_nom[i], 0.0], np.r_[-K_nom[i], 0.0]]
            b += [ctx.torque_scale, ctx.torque_scale]
    c = np.zeros(m + 1)
    c[-1] = 1.0
    r = linprog(
        c, A_ub=np.array(A), b_ub=np.array(b), A_eq=np.r_[K[2], 0.0][None], b_eq=[0.0],
        bounds=[(-us - u, us - u) for u in u_spin] + [(0, None)], method="highs",
    )  # fmt: skip
    return float(r.x[-1]) if r.success else float("inf")


def episode(sc, seed: int, policy: str, box: bool) -> tuple[float, float, float, float]:
    spec = CONTROLLERS[policy]
    env = gym.make(sc.env_id, **{**env_kwargs(sc), **spec.env_overrides})
    ctx = context_from_env(env)
    ctrl = spec.factory(ctx, policy)
    obs, _ = env.reset(seed=seed)
    task = env.unwrapped._task  # the true plant and target: an offline analysis's privilege
    target = np.asarray(task.target.amp)[0]
    scale = float(np.asarray(task.plant.curve_scale)[0])
    state = ctrl.init_state(1)
    res, err = [], []
    for _ in range(sc.episode_steps):
        gamma = true_state(env).euler[0, 2]
        u_spin = spin_row_currents(ctx, unpack_obs(obs[None], ctx.observation_mode).theta)[0]
        a, state = ctrl.act(obs[None], state)
        obs, _, term, _, info = env.step(a[0])
        T_ext = np.asarray(info["privileged_external_torque"])[:2]
        ang = np.array([target[0], target[1], gamma])
        res.append(residual(ctx, ang, u_spin, -T_ext, scale, box))
        err.append(info["tilt_error_deg"])
        if term:
            break
    env.close()
    n = round(sc.steady_window_s / ctx.dt)
    r, e = np.array(res[-n:]), np.array(err[-n:])
    rms = float(np.sqrt(np.mean(e**2)))
    return float(np.mean(r > TOL_NM)), float(r.mean()), float(r.max()), rms


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--suite", default="stress")
    ap.add_argument("--scenario", default="steps_17deg")
    ap.add_argument("--seeds", default="3000014,3000010")
    ap.add_argument("--policy", default="mpc-adaptive")
    ap.add_argument("--no-box", action="store_true", help="the current limits only")
    ap.add_argument("--scale2", action="store_true", help="also with the torque scale doubled")
    args = ap.parse_args(argv)
    warnings.filterwarnings("ignore")
    _, scs = load_suite(args.suite, only=args.scenario)
    sc = scs[0]
    cases = [("", sc)]
    if args.scale2:
        kw = {**sc.env_kwargs, "torque_scale": 2 * sc.env_kwargs.get("torque_scale", 5.0)}
        cases.append((" (torque scale x2)", dataclasses.replace(sc, env_kwargs=kw)))
    print("| seed | periods unmet | mean unmet [N m] | largest [N m] | steady RMS error [deg] |")
    print("|---|---|---|---|---|")
    for label, case in cases:
        for seed in (int(s) for s in args.seeds.split(",")):
            share, mean, big, rms = episode(case, seed, args.policy, not args.no_box)
            print(f"| {seed}{label} | {share:.0%} | {mean:.3f} | {big:.3f} | {rms:.3f} |",
                  flush=True)  # fmt: skip
    return 0


if __name__ == "__main__":
    sys.exit(main())
