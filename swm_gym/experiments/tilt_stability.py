"""Open-loop tilt stability of the physical plants, measured two ways (docs/model.md §12.6):
the env's own open-loop motion from a small and a large tilt (its growth rate), and the
averaged linear tilt model along the env's steady spinning orbit (the coils' magnetic
stiffness at the actual poses and currents plus the PM-iron cogging's, averaged over one
switching cycle, with the spin's gyroscopic coupling and the tilt damping). Also the back-EMF
constant against the supply and the stiffness at the rows' detents.
``scripts/physical_claims.py`` runs them for SWMPhysical-v0 and -v1; tests/test_iron.py checks
the two ways against each other on the env.
"""

from __future__ import annotations

import math
import time
from typing import Any

import numpy as np

__all__ = [
    "SPEEDS",
    "TILTS_DEG",
    "averaged_eigenvalues",
    "averaged_growth",
    "back_emf",
    "growth_rate",
    "open_loop",
    "orbit_stiffness",
    "stiffness",
]

# (level, switch interval): 93.75-187.5 rpm in five steps, then 375-750 rpm
SPEEDS = (
    (1, 16e-3),
    (1, 14e-3),
    (1, 12e-3),
    (1, 10e-3),
    (1, 8e-3),
    (2, 8e-3),
    (3, 8e-3),
    (4, 8e-3),
)
TILTS_DEG = (0.05, 2.0)  # a perturbation in the linear range, and a large one


def back_emf(params) -> dict:
    """Peak of a pair's back-EMF constant (K_j . z for a spin about z, at zero tilt, over the
    spin angle) [V s/rad] and the speeds [rpm] where it reaches the supply and the supply less
    R times 1 A."""
    from swm_gym.physics.geometry import rot_z
    from swm_gym.physics.torque import torque_matrix

    g = params.geometry
    R = rot_z(np.radians(np.arange(0.0, 90.0, 0.05)))
    K = torque_matrix(R, g.stator_axes, g.rotor_axes, params.curve)  # (n, 3, m_s)
    k = float(np.max(np.abs(K[:, 2, :])))
    ep = params.electrical
    rpm = 60.0 / (2 * math.pi)
    return {
        "peak_v_s_per_rad": k,
        "rpm_at_supply": ep.supply_voltage / k * rpm,
        "rpm_at_supply_less_ir_1a": (ep.supply_voltage - ep.resistance * 1.0) / k * rpm,
    }


def stiffness(params) -> dict:
    """Tilt stiffness eigenvalues [N m/rad] at the rows' zero-tilt detents (EM, spin currents
    at 1 A), of the cogging alone at the same poses, and the cogging's tilt stiffness averaged
    over the spin angle (what a spinning rotor sees)."""
    from scipy.spatial.transform import Rotation

    from swm_gym.physics import iron
    from swm_gym.physics.rotor_friction import row_stiffness

    rs = row_stiffness(params.curve, params)
    em = rs.tilt  # (rows, 2)

    def s_cog(rot, h=1e-4):
        out = np.zeros((3, 3))
        for i in range(3):
            dv = np.zeros(3)
            dv[i] = h
            Tp = iron.cogging_torque((Rotation.from_rotvec(dv) * rot).as_matrix()[None], params)
            Tm = iron.cogging_torque((Rotation.from_rotvec(-dv) * rot).as_matrix()[None], params)
            out[:, i] = -(Tp[0] - Tm[0]) / (2 * h)
        return out

    cog = [s_cog(Rotation.from_matrix(R)) for R in rs.R]
    cog_tilt = [np.linalg.eigvalsh(0.5 * (S[:2, :2] + S[:2, :2].T)).tolist() for S in cog]
    sweep = [s_cog(Rotation.from_euler("z", g, degrees=True)) for g in np.arange(0.0, 9.0, 0.25)]
    mean = np.mean(sweep, axis=0)
    return {
        "em_tilt_at_detents": em.tolist(),
        "cogging_tilt_at_detents": cog_tilt,
        "cogging_spin_at_detents": [float(S[2, 2]) for S in cog],
        "cogging_tilt_spin_average": float(0.5 * (mean[0, 0] + mean[1, 1])),
        "em_tilt_average": float(np.mean(em)),
    }


def orbit_stiffness(env_id: str, level: int, interval: float) -> dict | None:
    """The tilt stiffness averaged along the steady spinning orbit (the env's warm start at zero
    tilt, zero action, an exact current sensor, one full switching cycle of 10 intervals
    sampled every 0.25 ms): the
    coils' magnetic stiffness at the actual pose and currents, plus the cogging's, their
    stator-frame tilt block averaged, and the spin rate. None if the spin-up is lost."""
    import gymnasium as gym

    from swm_gym.physics import iron
    from swm_gym.physics.torque import magnetic_stiffness

    kw: dict[str, Any] = {
        "spin_level": level,
        "switch_interval": interval,
        "disturbance": None,
        "target_deg": (0.0, 0.0),
        "sensor_noise_deg": 0.0,
        "init_tilt_deg": 0.0,
        "control_period": 2.5e-4,
    }
    try:
        env = gym.make(env_id, **kw)
    except ValueError:
        return None
    ep = env.unwrapped.cfg.params.electrical  # type: ignore[attr-defined]
    if ep.current_noise > 0:
        # the orbit is the noise-free one: an exact current sensor on the same plant
        import dataclasses

        p0 = env.unwrapped.cfg.params  # type: ignore[attr-defined]
        exact = dataclasses.replace(p0, electrical=dataclasses.replace(ep, current_noise=0.0))
        env = gym.make(env_id, **{**kw, "params": exact})
    env.reset(seed=0)
    task = env.unwrapped._task  # type: ignore[attr-defined]  # the pose and currents, exact
    p = task.cfg.params
    g = p.geometry
    Rs, us, w = [], [], []
    for _ in range(round(10 * interval / 2.5e-4)):
        env.step(np.zeros(2, dtype=np.float32))
        from swm_gym.physics.geometry import quat_to_matrix

        Rs.append(quat_to_matrix(task.state.quat[0]))
        us.append(task.out.currents[0].copy())
        w.append(task.state.euler[0, 5])
    R = np.array(Rs)
    S = magnetic_stiffness(R, np.array(us), g.stator_axes, g.rotor_axes, p.curve)
    if p.iron.cogging_curve() is not None:
        from scipy.spatial.transform import Rotation

        h = 1e-4
        for i in range(3):
            dv = np.zeros(3)
            dv[i] = h
            Rp = (Rotation.from_rotvec(dv) * Rotation.from_matrix(R)).as_matrix()
            Rm = (Rotation.from_rotvec(-dv) * Rotation.from_matrix(R)).as_matrix()
            S[:, :, i] += -(iron.cogging_torque(Rp, p) - iron.cogging_torque(Rm, p)) / (2 * h)
    tilt = S[:, :2, :2].mean(axis=0)
    ev = np.linalg.eigvalsh(0.5 * (tilt + tilt.T))
    return {"k_mean": float(ev.mean()), "k_eigs": ev.tolist(), "spin_rate": float(np.mean(w))}


def averaged_eigenvalues(params, k_tilt: float) -> dict:
    """The averaged tilt model I_t th'' + (c + I_a w J) th' + k th = 0 (stator frame, the
    spin's rotating anisotropy averaged to its mean k): its largest real part [1/s] per
    spin rate, and the slowest rate from which it is stable."""
    I_t, I_a = params.rotor.I_t, params.rotor.I_a
    c = params.rotor.friction_axes[0]
    J = np.array([[0.0, 1.0], [-1.0, 0.0]])
    rates = np.linspace(0.0, 300.0, 601)
    re_list: list[float] = []
    for w in rates:
        A = np.block(
            [
                [np.zeros((2, 2)), np.eye(2)],
                [-k_tilt / I_t * np.eye(2), -(c * np.eye(2) + I_a * w * J) / I_t],
            ]
        )
        re_list.append(float(np.max(np.linalg.eigvals(A).real)))
    re = np.array(re_list)
    stable = np.where(re < 0)[0]
    return {
        "k_tilt": k_tilt,
        "rpm": (rates * 60 / (2 * math.pi)).tolist()[::20],
        "max_real_part": re.tolist()[::20],
        "stable_from_rpm": float(rates[stable[0]] * 60 / (2 * math.pi)) if stable.size else None,
    }


def growth_rate(tilt: np.ndarray) -> float:
    """The growth rate [1/s] of an oscillating tilt: a line through the log of its maximum over
    5 ms windows: while it stays below 1 deg (the linear range) if it grows past that, else
    from 0.2 s on."""
    w = 5
    n = tilt.size // w
    env = tilt[: n * w].reshape(n, w).max(axis=1)
    t = (np.arange(n) + 0.5) * w * 1e-3
    big = np.nonzero(env > 1.0)[0]
    if env[0] < 1.0 and big.size and big[0] >= 4:
        sel = np.arange(1, big[0])
    else:
        sel = np.nonzero(t >= 0.2)[0]
    if sel.size < 3:
        return float("nan")
    return float(np.polyfit(t[sel], np.log(np.maximum(env[sel], 1e-12)), 1)[0])


def averaged_growth(params, k: float, w: float) -> float:
    """The largest real part [1/s] of I_t th'' + (c + I_a w J) th' + k th = 0."""
    I_t, I_a = params.rotor.I_t, params.rotor.I_a
    c = params.rotor.friction_axes[0]
    J = np.array([[0.0, 1.0], [-1.0, 0.0]])
    A = np.block(
        [
            [np.zeros((2, 2)), np.eye(2)],
            [-k / I_t * np.eye(2), -(c * np.eye(2) + I_a * w * J) / I_t],
        ]
    )
    return float(np.max(np.linalg.eigvals(A).real))


def open_loop(env_id: str, t0: float, speeds=None) -> list[dict]:
    """Zero action from a tilt about X of each of TILTS_DEG, for 2 s at each spin speed: the
    tilt's growth rate [1/s] (the small tilt's is the linearized motion's dominant exponent),
    its end value, and whether it left the workspace."""
    import gymnasium as gym

    import swm_gym  # noqa: F401

    out = []
    for level, interval in speeds or SPEEDS:
        rpm = level * 9.0 / 360.0 / interval * 60.0  # level x 9 deg per interval
        try:
            env = gym.make(
                env_id,
                spin_level=level,
                switch_interval=interval,
                disturbance=None,
                target_deg=(0.0, 0.0),
                sensor_noise_deg=0.0,
            )
        except ValueError as e:  # the spin-up itself is lost (the warm start's check)
            print(f"[{time.time() - t0:6.1f} s] {env_id} {rpm:7.2f} rpm: no spin-up ({e})")
            out.append(
                {"rpm": rpm, "level": level, "interval_ms": interval * 1e3, "spin_up": False}
            )
            continue
        rec: dict = {"rpm": rpm, "level": level, "interval_ms": interval * 1e3, "spin_up": True}
        for tilt0 in TILTS_DEG:
            env.reset(seed=0, options={"euler_deg": (tilt0, 0.0, 0.0)})
            trace: list[float] = []
            term = False
            for _ in range(2000):
                _, _, term, _, info = env.step(np.zeros(2, dtype=np.float32))
                trace.append(info["tilt_error_deg"])
                if term:
                    break
            tilt = np.array(trace)
            key = f"tilt_{tilt0:g}deg"
            rec[key] = {
                "growth_rate": growth_rate(tilt),
                "end_tilt_deg": float(tilt[-1]),
                "max_tilt_deg": float(tilt.max()),
                "terminated": bool(term),
                "steps": int(tilt.size),
            }
            left = " (left the workspace)" if term else ""
            print(
                f"[{time.time() - t0:6.1f} s] {env_id} {rpm:7.2f} rpm, {tilt0:g} deg: growth "
                f"{rec[key]['growth_rate']:+.2f}/s, end {tilt[-1]:.3f} deg{left}",
                flush=True,
            )
        out.append(rec)
    return out
