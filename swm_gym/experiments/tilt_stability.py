"""Open-loop tilt stability of the physical plants, measured three ways (docs/model.md §12.7):
the env's own open-loop motion from a small and a large tilt (its growth rate), the Floquet
exponents of the env's linearized motion along its spinning orbit (the monodromy over whole
switching cycles, by central differences of the env's own step, every state the kernel
integrates), and the averaged linear tilt model along the orbit (the coils' magnetic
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
    "floquet",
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


def _quiet_env(env_id: str, **extra: Any):
    """The env at zero tilt with no disturbance, no angle noise and an exact current sensor (the
    orbit is the noise-free one), or None if the spin-up is lost."""
    import dataclasses

    import gymnasium as gym

    kw: dict[str, Any] = {
        "disturbance": None,
        "target_deg": (0.0, 0.0),
        "sensor_noise_deg": 0.0,
        "init_tilt_deg": 0.0,
        **extra,
    }
    try:
        env = gym.make(env_id, **kw)
    except ValueError:
        return None
    p0 = env.unwrapped.cfg.params  # type: ignore[attr-defined]
    ep = p0.electrical
    if ep.current_noise > 0:
        exact = dataclasses.replace(p0, electrical=dataclasses.replace(ep, current_noise=0.0))
        env = gym.make(env_id, **{**kw, "params": exact})
    return env


def floquet(env_id: str, level: int, interval: float, duration: float = 1.0) -> dict | None:
    """The Floquet (Lyapunov) exponents [1/s] of the env's motion linearized along its orbit
    from the warm start at zero tilt, zero action: the monodromy of each switching cycle (10
    intervals) by central differences of the env's own step (attitude as a stator-frame
    rotation vector, the stator-frame angular velocity, every coil current and loop integrator),
    the cycles' product over about ``duration`` seconds, and the exponents log|mu| / time of its
    eigenvalues mu (those above 1e-12 of the largest: what double precision resolves). A mode
    is a tilt mode where its eigenvector's attitude part is mostly tilt (x, y; rates weighted by
    1/(100 rad/s)). The cycles are taken along the actual orbit (so a spin still settling is
    in), put back on zero tilt at each cycle's start. None if the spin-up is lost."""
    from scipy.spatial.transform import Rotation

    from swm_gym.physics.geometry import matrix_to_quat, quat_to_matrix

    env = _quiet_env(env_id, spin_level=level, switch_interval=interval)
    if env is None:
        return None
    env.reset(seed=0)
    task = env.unwrapped._task
    st = task.state
    dt = task.dt
    n = round(10 * interval / dt)
    m = st.coil_i.shape[1]
    dim = 6 + 2 * m
    eps = np.r_[[1e-6] * 3, [1e-4] * 3, [1e-5] * (2 * m)]  # rad, rad/s, A, V
    zero = np.zeros((1, 2))

    def coords():
        R = quat_to_matrix(st.quat[0])
        return R, R @ st.omega[0], np.r_[st.coil_i[0], st.coil_z[0]]

    def run(snap, delta):
        task.set_state(*snap)
        if delta is not None:
            R = quat_to_matrix(st.quat[0])
            w_s = R @ st.omega[0] + delta[3:6]
            Rn = Rotation.from_rotvec(delta[:3]).as_matrix() @ R
            q = matrix_to_quat(Rn)
            st.quat[0] = q if q @ st.quat[0] >= 0 else -q
            st.omega[0] = Rn.T @ w_s
            st.coil_i[0] += delta[6 : 6 + m]
            st.coil_z[0] += delta[6 + m :]
        for _ in range(n):
            task.step(zero)
        return coords()

    def untilt():
        # back onto the zero-tilt orbit (invariant by the stator's symmetry; the rounding's
        # 1e-15 rad would otherwise grow where zero tilt is unstable): R = R_tilt R_z, keep R_z
        R = quat_to_matrix(st.quat[0])
        w_s = R @ st.omega[0]
        z = R[:, 2]
        ax = np.cross(z, [0.0, 0.0, 1.0])
        ang = math.atan2(float(np.linalg.norm(ax)), float(z[2]))
        if ang > 0.0:
            Rz = Rotation.from_rotvec(ax / np.linalg.norm(ax) * ang).as_matrix() @ R
            q = matrix_to_quat(Rz)
            st.quat[0] = q if q @ st.quat[0] >= 0 else -q
            st.omega[0] = Rz.T @ np.array([0.0, 0.0, w_s[2]])

    cycles = max(1, round(duration / (n * dt)))
    P = np.eye(dim)
    for _ in range(cycles):
        untilt()
        snap = task.get_state()
        cols = []
        for i in range(dim):
            d = np.zeros(dim)
            d[i] = eps[i]
            Rp, wp, xp = run(snap, d)
            Rm, wm, xm = run(snap, -d)
            rv = Rotation.from_matrix(Rp @ Rm.T).as_rotvec()
            cols.append(np.r_[rv, wp - wm, xp - xm] / (2 * eps[i]))
        P = np.array(cols).T @ P
        run(snap, None)  # the orbit's own next cycle
    T = cycles * n * dt
    mu, V = np.linalg.eig(P)
    lam = np.log(np.maximum(np.abs(mu), 1e-300)) / T
    # what the product resolves: eigenvalues above 1e-12 of the largest (double precision)
    floor = float(np.max(lam) + math.log(1e-12) / T)
    W = np.abs(V[:6]) ** 2 / np.r_[1.0, 1.0, 1.0, 1e4, 1e4, 1e4][:, None]
    is_tilt = W[[0, 1, 3, 4]].sum(axis=0) > 0.5 * np.maximum(W.sum(axis=0), 1e-300)
    order = np.argsort(-lam)
    lam, is_tilt = lam[order], is_tilt[order]
    ok = lam > floor
    return {
        "seconds": T,
        "cycles": cycles,
        "resolved_above": floor,
        "tilt_exponents": [float(v) for v in lam[is_tilt & ok][:4]],
        "other_exponents": [float(v) for v in lam[~is_tilt & ok][:4]],
        "max_tilt_exponent": float(lam[is_tilt][0]) if is_tilt.any() else None,
    }


def orbit_stiffness(env_id: str, level: int, interval: float) -> dict | None:
    """The tilt stiffness averaged along the steady spinning orbit (the env's warm start at zero
    tilt, zero action, an exact current sensor, one full switching cycle of 10 intervals
    sampled every 0.25 ms): the
    coils' magnetic stiffness at the actual pose and currents, plus the cogging's, their
    stator-frame tilt block averaged, and the spin rate. None if the spin-up is lost."""
    from swm_gym.physics import iron
    from swm_gym.physics.torque import magnetic_stiffness

    env = _quiet_env(env_id, spin_level=level, switch_interval=interval, control_period=2.5e-4)
    if env is None:
        return None
    env.reset(seed=0)
    task = env.unwrapped._task  # the pose and currents, exact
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
