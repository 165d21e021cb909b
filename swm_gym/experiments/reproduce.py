"""``swm-gym reproduce --out DIR``: what the model can regenerate of the paper.

Tables 1, 4, 5 and the PD / observer eigenvalues (exact numbers, computed from the geometry and
the corrected Lagrangian), the torque curve f(phi), Fig. 7 (the OL inclination currents, exact
push-pull inverse and the fitted Fourier law), Fig. 8 (from rest at alpha = beta = 0,
gamma = 30 deg to alpha = 5 deg), Fig. 9 (the controllers under T_ext = [0.05, 0, 0] N m at
187.5 rpm) and Table 8 beside the published values, at the env's 1 ms control period and at
0.1 ms (the paper simulated in continuous time). Writes DIR/paper.json, DIR/paper.md and PNGs.
``fast=True`` runs short episodes (for tests; the table and eigenvalue numbers are the same).
"""

from __future__ import annotations

import dataclasses
import json
import math
import sys
import time
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from swm_gym.control.context import (
    ControllerContext,
    context_from_env,
    model_torque,
)
from swm_gym.control.open_loop import load_fourier_law, push_pull_inclination
from swm_gym.control.registry import CONTROLLERS
from swm_gym.envs import true_state
from swm_gym.experiments.harness import evaluate, load_scenario, make_policies
from swm_gym.experiments.paper_data import (
    FIG8_POLICIES,
    FINE_PERIOD,
    FINE_POLICIES,
    PAPER_EIGENVALUES,
    PAPER_TABLE8,
    TABLE8_POLICIES,
    TABLE8_READINGS,
    TABLE8_TIE_DEG,
)
from swm_gym.experiments.reproduce_report import paper_figures, paper_markdown
from swm_gym.files.atomic import write_text
from swm_gym.physics import switching
from swm_gym.physics.geometry import zyz_to_xyz
from swm_gym.physics.paper_numbers import eigenvalues
from swm_gym.physics.params import SWMParams, default

__all__ = [
    "PAPER_EIGENVALUES",
    "PAPER_TABLE8",
    "TABLE8_READINGS",
    "TABLE8_TIE_DEG",
    "reproduce",
]


def _log(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


def torque_curve_table(params: SWMParams, n: int = 181) -> dict[str, list[float]]:
    phi = np.linspace(0.0, 45.0, n)
    return {
        "phi_deg": phi.tolist(),
        "torque_nm_per_a": params.curve.f(np.radians(phi)).tolist(),
    }


def fig7_data(ctx: ControllerContext) -> dict[str, Any]:
    """u_ab,j over alpha_bar at beta_bar = 2, 6, 10 deg: exact push-pull inverse and the law."""
    law = load_fourier_law()
    a_bar = np.radians(np.arange(-180.0, 181.0, 2.0))
    out: dict[str, Any] = {"alpha_bar_deg": np.degrees(a_bar).tolist(), "beta_bar": {}}
    for b in (2.0, 6.0, 10.0):
        bb = np.full_like(a_bar, math.radians(b))
        target = zyz_to_xyz(np.stack([a_bar, bb, -a_bar], axis=1))[:, :2]
        out["beta_bar"][f"{b:g}"] = {
            "exact": push_pull_inclination(ctx, target).T.tolist(),
            "fourier": law(a_bar, bb).T.tolist(),
        }
    return out


def fig8_run(
    params: SWMParams,
    controller: str,
    t_rest: float,
    t_total: float,
    seed: int = 0,
    sensor_noise_deg: float = 0.01,
    **env_kwargs: Any,
) -> dict[str, Any]:
    """The paper's Fig. 8 and what follows it, through the env: from rest at alpha = beta = 0,
    gamma = 30 deg past the row-1 detent (the paper's gamma = 0; reset option ``euler_deg``),
    the controller commands alpha = 5 deg with the row-1 currents held; from ``t_rest`` on
    (reset option ``spin_start_s``) the switching law ramps the spin up to 187.5 rpm (the
    start-up ramp, docs/model.md) while the controller keeps the tilt. Clean plant, the env's
    torque allocation; orientation-only controllers get the env's 0.01 deg sensor noise. The
    controllers are given the drive's spin command of the moment (``info["spin_rate_cmd"]``:
    0 at rest, then the ramp), which the feed-forward's half-period advance uses.
    ``env_kwargs`` are further env options (e.g. ``allocator``)."""
    spec = CONTROLLERS[controller]
    n = round(t_total / params.timing.control_period)
    env = gym.make(
        "SWM-v0",
        params=params,
        target_deg=(5.0, 0.0),
        disturbance=None,
        init_tilt_deg=0.0,
        sensor_noise_deg=sensor_noise_deg,
        horizon_steps=n,
        max_episode_steps=n,
        **{**spec.env_overrides, **env_kwargs},
    )
    obs, info = env.reset(seed=seed, options={"spin_start_s": t_rest, "euler_deg": (0, 0, 30)})
    ctx = context_from_env(env)
    pol = spec.factory(ctx, controller)
    state = pol.init_state(1)
    gamma0 = switching.row_detent_angles(params.geometry)[0]
    dt = ctx.dt
    spin_cmd = info["spin_rate_cmd"]
    rec: dict[str, list] = {"t": [], "alpha_deg": [], "beta_deg": [], "gamma_deg": [],
                            "spin_rate": [], "T_mag": []}  # fmt: skip
    for k in range(n):
        ts = true_state(env)
        now = pol.with_context(dataclasses.replace(ctx, spin_rate=float(spin_cmd)))
        a, state = now.act(obs[None], state)
        obs, _, terminated, _, info = env.step(a[0])
        rec["t"].append(k * dt)
        rec["alpha_deg"].append(math.degrees(ts.euler[0, 0]))
        rec["beta_deg"].append(math.degrees(ts.euler[0, 1]))
        rec["gamma_deg"].append(math.degrees(ts.euler[0, 2] - gamma0))
        rec["spin_rate"].append(float(ts.rates[0, 2]))
        rec["T_mag"].append(model_torque(ctx, ts.euler, info["currents"][None])[0].tolist())
        spin_cmd = info["spin_rate_cmd"]
        if terminated:
            raise RuntimeError(f"Fig. 8 with {controller}: {info['termination']} at step {k}")
    env.close()
    # the steady state: the last 0.5 s (or the last half of a short run)
    w = min(round(0.5 / dt), n // 2)
    a = np.asarray(rec["alpha_deg"][-w:]) - 5.0
    b = np.asarray(rec["beta_deg"][-w:])
    gam = np.unwrap(np.radians(np.asarray(rec["gamma_deg"][-w:])))
    rec["steady"] = {  # type: ignore[assignment]
        "max_alpha_deg": float(np.abs(a).max()),
        "max_beta_deg": float(np.abs(b).max()),
        "offset_alpha_deg": float(abs(a.mean())),
        "offset_beta_deg": float(abs(b.mean())),
        "mean_spin_rpm": float((gam[-1] - gam[0]) / ((w - 1) * dt) * 30 / math.pi),
        "window_s": w * dt,
    }
    return rec


def table8_runs(episode_steps: int, control_period: float | None, names: dict[str, str]):
    """paper_fig9 through the harness for the given policies; returns (rows, traces)."""
    sc = load_scenario("paper_fig9")
    kw = dict(sc.env_kwargs)
    steps = episode_steps
    if control_period is not None:
        kw["control_period"] = control_period
        steps = round(episode_steps * 1e-3 / control_period)
    sc = dataclasses.replace(
        sc,
        env_kwargs=kw,
        episode_steps=steps,
        steady_window_s=min(sc.steady_window_s, 0.5 * steps * (control_period or 1e-3)),
    )
    pols = make_policies(list(names.values()), sc)
    res = evaluate(pols, sc, episodes=1, seed=0)
    rows = {}
    for key, name in names.items():
        m = res["policies"][name]
        rows[key] = {
            "alpha_deg": m["max_ss_alpha_deg"],
            "beta_deg": m["max_ss_beta_deg"],
            "alpha_offset_deg": m["ss_offset_alpha_deg"],
            "beta_offset_deg": m["ss_offset_beta_deg"],
            "rms_current_a": m["rms_current_a"],
            "failed": m["failure_rate"] > 0,
        }
    return rows, res["_traces"], sc


def linear_reading(params: SWMParams, duration: float = 3.0, window: float = 1.0, dt=1e-3):
    """Table 8 in the paper's own linear model (eq. 9b at alpha = 5 deg, 187.5 rpm) with unit
    inertia (q2' = f + Q: the printed state form, torque-level gains Kp = 23, Kd = 1), under
    Q = J^T [0.05, 0, 0] N m from t = 0: PD on the true state and PD on the paper's high-gain
    observer (H = [a/eps I; a/eps^2 I], y = the angles; its model has no disturbance). The
    model has no magnetic stiffness, so the open loop integrates the torque: "ol" is None.
    Max |alpha|, |beta| [deg] over the last ``window`` s of ``duration`` (the slow
    -0.02 +- 0.73j mode makes this depend on the horizon: ``peak_*`` over the whole run)."""
    from scipy.linalg import expm

    from swm_gym.physics.lagrangian import closed_loop_pd, linearize
    from swm_gym.physics.paper_numbers import PAPER_GAINS, PAPER_OPERATING_POINT

    op = PAPER_OPERATING_POINT
    x_d = np.array([[op["alpha"], op["beta"], 0.0, 0.0, 0.0, op["spin_rate"]]])
    A = linearize(x_d, params.rotor.I_a, params.rotor.I_t)[0]
    I3, Z3 = np.eye(3), np.zeros((3, 3))
    B = np.vstack([Z3, I3])
    K = np.hstack([PAPER_GAINS["kp"] * I3, PAPER_GAINS["kd"] * I3])
    a, e = PAPER_GAINS["observer_alpha"], PAPER_GAINS["observer_eps"]
    H = np.vstack([a / e * I3, a / e**2 * I3])
    C = np.hstack([I3, Z3])
    Q = np.array([0.05, 0.0, 0.0])  # J_s^T T_ext at beta = 0: [T_X, 0, 0]
    systems = {
        "pd": (closed_loop_pd(A, K[:, :3], K[:, 3:]), B @ Q),
        "pd_observer": (
            np.block([[A, -B @ K], [H @ C, A - B @ K - H @ C]]),
            np.concatenate([B @ Q, np.zeros(6)]),
        ),
    }
    out: dict[str, Any] = {"ol": None}
    n, nw = round(duration / dt), round(window / dt)
    for key, (M, f) in systems.items():
        m = M.shape[0]
        aug = np.zeros((m + 1, m + 1))
        aug[:m, :m], aug[:m, m] = M, f
        step = expm(aug * dt)
        z = np.zeros(m + 1)
        z[m] = 1.0
        traj = np.empty((n, 2))
        for k in range(n):
            z = step @ z
            traj[k] = z[:2]
        d = np.degrees(np.abs(traj))
        out[key] = {
            "alpha_deg": float(d[-nw:, 0].max()),
            "beta_deg": float(d[-nw:, 1].max()),
            "peak_alpha_deg": float(d[:, 0].max()),
            "peak_beta_deg": float(d[:, 1].max()),
            "steady_alpha_deg": math.degrees(Q[0] / PAPER_GAINS["kp"]),
        }
    out["duration_s"], out["window_s"] = duration, window
    return out


def table8_readings(fast: bool = False) -> dict[str, Any]:
    """Every reading of TABLE8_READINGS: {reading: {"ol"|"pd"|"pd_observer": row, ...}} with
    rows as in :func:`table8_runs` (max steady-state |alpha - 5 deg|, |beta| [deg]), and for
    each reading whether it orders OL >= PD >= PD + observer on both axes and its largest ratio
    to a printed value (``within_3x``: every one within a factor 3)."""
    out: dict[str, Any] = {}
    for name, rd in TABLE8_READINGS.items():
        if name == "unit_inertia_linear":
            rows = linear_reading(default(), duration=1.0 if fast else 3.0)
        else:
            cp = rd["control_period"] or 1e-3
            secs = 0.02 if fast else (1.0 if cp < 5e-5 else 2.0)
            rows, _, _ = table8_runs(round(secs / 1e-3), rd["control_period"], rd["policies"])
        out[name] = {**rows, "what": rd["what"], "control_period_s": rd["control_period"],
                     "faithful": rd["faithful"]}  # fmt: skip
        out[name].update(_reading_verdict(rows))
    return out


def _inequalities(rows: dict[str, Any]) -> dict[str, Any]:
    """Table 8's four inequalities, OL >= PD and PD >= PD + observer on alpha and beta, each
    with its margin [deg] and "holds" (by more than TABLE8_TIE_DEG), "tie" or "fails"."""
    out = {}
    for hi, lo, label in (("ol", "pd", "OL >= PD"), ("pd", "pd_observer", "PD >= PD + obs.")):
        for ax, sym in (("alpha_deg", "alpha"), ("beta_deg", "beta")):
            a, b = rows.get(hi), rows.get(lo)
            if not (isinstance(a, dict) and isinstance(b, dict)):
                out[f"{label} ({sym})"] = {"margin_deg": None, "verdict": "undefined"}
                continue
            m = a[ax] - b[ax]
            verdict = (
                "holds" if m > TABLE8_TIE_DEG else ("tie" if m >= -TABLE8_TIE_DEG else "fails")
            )
            out[f"{label} ({sym})"] = {"margin_deg": m, "verdict": verdict}
    return out


def _reading_verdict(rows: dict[str, Any]) -> dict[str, Any]:
    keys = ("ol", "pd", "pd_observer")
    ineq = _inequalities(rows)
    ok = all(isinstance(rows.get(k), dict) and rows[k].get("alpha_deg") is not None for k in keys)
    if not ok:
        return {"ordered": None, "max_ratio_to_paper": None, "within_3x": None,
                "inequalities": ineq}  # fmt: skip
    ordered = all(v["verdict"] == "holds" for v in ineq.values())
    ratios = []
    for k in keys:
        for ax in ("alpha_deg", "beta_deg"):
            ours, theirs = rows[k][ax], PAPER_TABLE8[ax][k]
            ratios.append(max(ours / theirs, theirs / ours) if ours > 0 else math.inf)
    return {
        "ordered": ordered,
        "max_ratio_to_paper": max(ratios),
        "within_3x": max(ratios) <= 3,
        "inequalities": ineq,
    }


def reproduce(out: Path, fast: bool = False, plots: bool = True) -> dict[str, Any]:
    t0 = time.perf_counter()
    out.mkdir(parents=True, exist_ok=True)
    p = default()
    g = p.geometry
    env = gym.make("SWM-v0", action_mode="current")
    ctx_cur = context_from_env(env)
    env.close()
    _log("tables, eigenvalues, torque curve")
    res: dict[str, Any] = {
        "table1": switching.table1(g),
        "table4": switching.table4(g),
        "table5": switching.table5(g, 1e-3),
        "eigenvalues": eigenvalues(p),
        "eigenvalues_paper": PAPER_EIGENVALUES,
        "torque_curve": torque_curve_table(p),
    }
    _log("Fig. 7: OL inclination currents")
    res["fig7"] = fig7_data(ctx_cur)
    _log("Fig. 8: from gamma = 30 deg at rest to alpha = 5 deg, then spun up to 187.5 rpm")
    t_rest, t_total = (0.05, 0.1) if fast else (0.2, 2.7)
    res["fig8"] = {c: fig8_run(p, c, t_rest, t_total) for c in FIG8_POLICIES}
    res["fig8_settings"] = {
        "t_rest_s": t_rest,
        "t_total_s": t_total,
        "ramp_time_s": p.timing.ramp_time,
    }
    steps = 150 if fast else 2000
    _log(f"Fig. 9 / Table 8 at the 1 ms control period ({steps} steps)")
    rows, traces, sc = table8_runs(steps, None, TABLE8_POLICIES)
    res["table8"] = {
        **rows,
        "paper": {
            k: {"alpha_deg": PAPER_TABLE8["alpha_deg"][k], "beta_deg": PAPER_TABLE8["beta_deg"][k]}
            for k in ("ol", "pd", "pd_observer")
        },
    }
    fine_steps = 100 if fast else 2000
    _log(f"Table 8 at a {FINE_PERIOD * 1e3:g} ms control period (the continuous-time limit)")
    fine_names = {k: TABLE8_POLICIES[k] for k in FINE_POLICIES}
    rows_f, traces_f, sc_f = table8_runs(fine_steps, FINE_PERIOD, fine_names)
    res["table8_fine"] = {**rows_f, "control_period_s": FINE_PERIOD}
    _log("Table 8's readings (docs/controllers.md): the 25 us one takes a few minutes")
    res["table8_readings"] = table8_readings(fast)
    res["settings"] = {
        "scenario": "paper_fig9",
        "episode_steps": sc.episode_steps,
        "steady_window_s": sc.steady_window_s,
        "fine_episode_steps": sc_f.episode_steps,
        "fast": fast,
    }
    figures: list[str] = []
    if plots:
        figures = paper_figures(out, res, traces, traces_f)
    res["figures"] = figures
    res["wall_time_s"] = time.perf_counter() - t0
    write_text(out / "paper.json", json.dumps(res, indent=1) + "\n")
    write_text(out / "paper.md", paper_markdown(res))
    _log(
        f"wrote {out / 'paper.json'}, {out / 'paper.md'} and {len(figures)} figures "
        f"in {res['wall_time_s']:.0f} s"
    )
    return res
