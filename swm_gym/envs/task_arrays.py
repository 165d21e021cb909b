"""The arrays the compiled task step (envs.task_nb) reads and writes, declared once: fixed per
batch (:class:`TaskConsts`), per env and advanced in place (:class:`TaskState`,
:class:`Plant`, :class:`Target`), this step's drive (:class:`Drive`), what a step returns
(:class:`StepOut`, read by name) and its scratch (:class:`TaskScratch`), and how a batch's
are built from its TaskConfig (:func:`task_consts`, :func:`batch_arrays`). numba passes
NamedTuples of arrays to ``njit`` code unchanged.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from swm_gym.envs.config import TaskConfig
from swm_gym.physics import switching
from swm_gym.physics.allocation import default_max_iter
from swm_gym.physics.electrical_nb import electrical_params_array
from swm_gym.physics.torque import ALLOC_DAMPING, DAMPING, SIGMA_MIN
from swm_gym.physics.torque_nb import kernel_params

__all__ = [
    "BLOCK",
    "Drive",
    "Plant",
    "StepOut",
    "Target",
    "TaskConsts",
    "TaskScratch",
    "TaskState",
    "batch_arrays",
    "task_consts",
]

BLOCK = 256  # disturbance / sensor-noise samples evaluated per refill


class TaskConsts(NamedTuple):
    """Fixed per batch (built once by SWMBatch from TaskConfig)."""

    torque_mode: bool  # torque actions (else current actions)
    sensed_allocation: bool  # torque mode: allocate at the sensed pose (orientation mode)
    level: int  # spin level n
    sps: int  # control periods per switching interval
    n_sub: int  # RK4 substeps per control period
    torque_scale: float  # [N m] per unit torque action
    dt: float  # control period [s]
    u_sat: float  # current limit [A]
    spin_cmd: float  # commanded steady spin rate [rad/s]
    half_period: float  # sync-loss threshold pi/p [rad]
    error_scale_deg: float  # reward's error scale [deg]
    effort_weight: float
    workspace: float  # tilt bound [rad]
    theta1: float  # electrical angle of row 1 [rad]
    estep: float  # electrical step per row [rad]
    ramp_time: float  # start-up ramp of the step rate [s]
    sigma_min: float  # inverse torque damping threshold [N m/A] (torque.SIGMA_MIN)
    damping: float  # inverse torque damping at a singular K [N m/A] (torque.DAMPING)
    exact_allocation: bool  # the exact bounded allocator (else the redistributed inverse)
    alloc_lam: float  # its damping [N m/A] (torque.ALLOC_DAMPING)
    alloc_iter: int  # its iteration cap (allocation.default_max_iter)
    coil_dynamics: bool  # integrate the coil currents (physics.electrical); else ideal currents
    voltage_mode: bool  # actions are the terminal voltages (needs coil_dynamics)
    supply_voltage: float  # [V] per unit voltage action
    act_delay: int  # actuation latency, whole control periods
    act_frac_sub: int  # + this many substeps of the period with the previous command
    sense_delay: int  # sensing latency, whole control periods
    enc_q: float  # encoder resolution of the measured angles [rad] (0: none)
    measured_state: bool  # every observation from the sensor (angles, filtered-difference rates)
    rate_alpha: float  # the rate filter's gain per period (TaskConfig.rate_alpha)
    delay_spin: bool  # the fractional actuation delay also delays the spin currents (v0)
    obs_currents: bool  # the observation ends with the coil currents
    el: (
        np.ndarray
    )  # electrical (and iron) parameters (physics.electrical_nb.electrical_params_array)
    thermal: bool  # integrate the coil temperatures (physics.thermal)
    th: np.ndarray  # (6,) capacity, resistance, ambient, limit, alpha, R_20 (thermal_array)
    cur_noise: float  # the current sensor's RMS noise [A] (0: exact)
    obs_src: np.ndarray  # (nobs,) int64 signal index of each observation entry (layout)
    obs_high: np.ndarray  # (nobs,) clip bounds (layout)
    expand: np.ndarray  # (n_act, m_s) current-mode expansion (push-pull)
    rows: np.ndarray  # (n_rows, m_s) switching currents per row [A]
    ramp_rows: np.ndarray  # (n_ramp,) int64 row at each tick of the start-up ramp
    stator_cols: np.ndarray  # (3, m_s): the stator axes by column (what the torque matrix reads)
    rotor_axes: np.ndarray  # (m_r, 3)
    table: np.ndarray  # (cells, 4) spline of g (physics.torque_nb.g_table)


class TaskState(NamedTuple):
    """Per env, advanced in place by the kernel."""

    quat: np.ndarray  # (B, 4) rotor attitude
    omega: np.ndarray  # (B, 3) body angular velocity [rad/s]
    k: np.ndarray  # (B,) int64 ticks since reset
    row0: np.ndarray  # (B,) int64 switching row at tick k_steady
    block_start: np.ndarray  # (B,) int64 tick of block sample 0
    k_spin: np.ndarray  # (B,) int64 tick at which the start-up ramp begins
    k_steady: np.ndarray  # (B,) int64 tick from which rows step every sps ticks
    gamma_prev: np.ndarray  # (B,) spin angle of the last step [rad]
    gamma_unw: np.ndarray  # (B,) unwrapped spin angle [rad]
    gamma_start: np.ndarray  # (B,) origin of the commanded spin angle [rad]
    euler: np.ndarray  # (B, 6) alpha, beta, gamma and rates of the current state
    coil_i: np.ndarray  # (B, m_s) coil currents [A] (coil dynamics)
    coil_z: np.ndarray  # (B, m_s) current-loop integrators [V] (coil dynamics)
    cmd_prev: np.ndarray  # (B, m_s) last period's command (currents, references or voltages)
    act_hist: np.ndarray  # (B, act_delay + 1, n_act) ring of the last actions
    obs_hist: np.ndarray  # (B, sense_delay + 1, nobs) ring of the last observations
    sens_prev: np.ndarray  # (B, 3) the measured angles of the last tick [rad]
    sens_rate: np.ndarray  # (B, 3) the rate filter's output [rad/s]
    inc_prev: np.ndarray  # (B, m_s) last period's inclination part (latency_rule inclination_only)
    coil_temp: np.ndarray  # (B, m_s) coil-pair temperatures [C] (thermal model)
    coil_r: np.ndarray  # (B, m_s) the pairs' resistances [ohm] (R(T); R_20 without the model)


class Plant(NamedTuple):
    """Per env: the (possibly randomized) true plant."""

    inertia: np.ndarray  # (B, 3) I_t, I_t, I_a [kg m^2]
    friction: np.ndarray  # (B, 3) body-axis viscous coefficients [N m s/rad]
    curve_scale: np.ndarray  # (B,)
    noise_sd: np.ndarray  # (B,) sensor noise std [rad]


class Target(NamedTuple):
    """Per env: target alpha_d, beta_d = amp sin(2 pi freq t + phase)."""

    amp: np.ndarray  # (B, 2) [rad]
    freq: np.ndarray  # (B, 2) [Hz]
    phase: np.ndarray  # (B, 2) [rad]


class Drive(NamedTuple):
    """What drives the step besides the actions (refilled by SWMBatch)."""

    dist_block: np.ndarray  # (B, BLOCK, 3) disturbance samples [N m]
    external: np.ndarray  # (B, 3) external torque override [N m]
    use_external: np.ndarray  # (1,) int64: 1 = apply ``external`` instead of the block
    noise_block: np.ndarray  # (B, BLOCK, 3) unit sensor-noise samples
    cur_noise_block: np.ndarray  # (B, BLOCK, m_s) unit current-sensor noise (zeros: none)


class StepOut(NamedTuple):
    """What one step returns per env (info is built from these by name, envs.layout)."""

    obs: np.ndarray  # (B, nobs)
    reward: np.ndarray  # (B,)
    tilt_error_deg: np.ndarray  # (B,)
    sync_lag: np.ndarray  # (B,) [rad]
    reward_tracking: np.ndarray  # (B,)
    reward_effort: np.ndarray  # (B,)
    saturated_fraction: np.ndarray  # (B,)
    spin_rate_cmd: np.ndarray  # (B,) [rad/s]
    inclination_current_a: np.ndarray  # (B,) RMS over the pairs of u - u_spin [A]
    currents: np.ndarray  # (B, m_s) [A]
    external_torque: np.ndarray  # (B, 3) [N m]
    termination: np.ndarray  # (B,) int64 code (layout.TERMINATION_NAMES)
    action_clipped: np.ndarray  # (B,) int64
    coil_temperature_rise_k: np.ndarray  # (B,) the hottest pair above the ambient [K]
    refused: np.ndarray  # (1,) int64: 1 + the env whose action was not finite (step refused)


class TaskScratch(NamedTuple):
    """The task step's scratch arrays, one set per serial batch or per thread range (built by
    envs.task_arrays_nb.task_scratch; the float ones are views into ``floats``). m_s coils, m_r
    rotor magnets, n_act action entries, nobs observation entries."""

    floats: np.ndarray  # the one float allocation, zeroed before each call's envs
    R: np.ndarray  # (3, 3) rotation matrix
    r: np.ndarray  # (m_r, 3 + m_s) the torque matrix's rotated axes and table coordinates
    K: np.ndarray  # (3, m_s) the driver's torque matrix (nominal curve)
    K0: np.ndarray  # (3, m_s) the plant's torque matrix at the true pose (RK4's first stage)
    A: np.ndarray  # (3, 3) the redistributed inverse's normal matrix
    buf: np.ndarray  # (6, 7 + 2 m_s) RK4 stages
    Td: np.ndarray  # (3,) demanded inclination torque [N m]
    y: np.ndarray  # (3,) the redistributed inverse's solve
    a: np.ndarray  # (n_act,) the clipped, delayed action
    target: np.ndarray  # (2,) the target angles [rad]
    noise: np.ndarray  # (3,) this tick's sensor noise [rad]
    du_acc: np.ndarray  # (m_s,) the command's inclination part
    res: np.ndarray  # (3,) the redistributed inverse's residual
    sig: np.ndarray  # (N_SIGNALS,) the signal vector (envs.layout.SIGNALS)
    cmd: np.ndarray  # (m_s,) the command: currents [A] or voltages [V]
    lo: np.ndarray  # (m_s,) the allocation's lower bounds [A]
    hi: np.ndarray  # (m_s,) the allocation's upper bounds [A]
    fresh: np.ndarray  # (nobs,) this tick's observation (sensing latency: into the ring)
    awork: np.ndarray  # (m_s, 5) the exact allocator's work array
    asmall: np.ndarray  # (6, 8) the exact allocator's small work array
    meas: np.ndarray  # (6,) the sensor model's angles and rates
    u0: np.ndarray  # (m_s,) the latency rule's command before the new one takes effect
    i2: np.ndarray  # (m_s,) the squared coil currents at the period's start (thermal model)
    un: np.ndarray  # (m_s,) the current loop's reference as the noisy sensor makes it
    pn: np.ndarray  # (m_s,) the same for the previous command (fractional latency)
    free: np.ndarray  # (m_s,) bool: the redistributed inverse's free currents
    iwork: np.ndarray  # (2, m_s) int64: the exact allocator's index arrays


def thermal_array(p) -> np.ndarray:
    """(capacity, resistance, ambient, limit, alpha, R_20) of p.thermal, the kernel's ``th``."""
    t = p.thermal
    return np.array(
        [t.capacity, t.resistance, t.ambient_c, t.limit_c, t.alpha, p.electrical.resistance]
    )


def task_consts(c: TaskConfig, ramp: np.ndarray) -> TaskConsts:
    """The :class:`TaskConsts` of a task config; ``ramp`` the switching row at each tick of
    the start-up ramp (envs.spin_schedule.ramp_rows)."""
    p = c.params
    g = p.geometry
    sym = switching.symmetry(g)
    dt = p.timing.control_period
    lay = c.layout
    kp = kernel_params(p)
    # current-mode expansion: independent pairs -> all pairs (push-pull, docs/envs.md)
    ind = sym.independent
    expand = np.zeros((ind, g.m_s))
    for grp in range(sym.n_sym):
        sign = 1.0 if grp == 0 else -float(sym.group_sign)
        expand[np.arange(ind), grp * ind + np.arange(ind)] = sign
    privileged = c.sensor_model == "privileged"
    return TaskConsts(
        torque_mode=c.action_mode == "torque",
        sensed_allocation=c.noisy_modes and not c.privileged_allocation,
        level=int(c.spin_level),
        sps=round(c.switch_interval / dt),
        n_sub=c.n_sub,
        torque_scale=float(c.torque_scale),
        dt=float(dt),
        u_sat=float(p.coils.u_sat),
        spin_cmd=float(c.spin_rate_cmd),
        half_period=math.pi / sym.p,
        error_scale_deg=float(c.error_scale_deg),
        effort_weight=float(c.effort_weight),
        workspace=math.radians(c.workspace_deg),
        theta1=switching.row_theta(sym, 0),
        estep=float(sym.electrical_step),
        ramp_time=float(p.timing.ramp_time),
        sigma_min=SIGMA_MIN,
        damping=DAMPING,
        exact_allocation=c.allocator == "exact",
        alloc_lam=ALLOC_DAMPING,
        alloc_iter=default_max_iter(g.m_s),
        coil_dynamics=bool(c.coil_dynamics),
        voltage_mode=c.action_mode == "voltage",
        supply_voltage=float(p.electrical.supply_voltage),
        act_delay=int(c.actuation_split[0]),
        act_frac_sub=int(c.actuation_split[1]),
        sense_delay=int(c.sensing_delay),
        enc_q=0.0 if privileged else math.radians(c.encoder_resolution_deg),
        measured_state=c.measured_state,
        rate_alpha=float(c.rate_alpha),
        delay_spin=c.latency_rule == "whole_command",
        obs_currents=bool(c.observe_currents),
        el=electrical_params_array(p, c.action_mode == "voltage"),
        thermal=bool(p.thermal.enabled),
        th=thermal_array(p),
        cur_noise=float(p.electrical.current_noise) if c.coil_dynamics else 0.0,
        obs_src=lay.sources,
        obs_high=lay.high,
        expand=expand,
        rows=p.coils.u_spin * switching.switching_rows(g),
        ramp_rows=ramp,
        stator_cols=kp.stator_cols,
        rotor_axes=kp.rotor_axes,
        table=kp.table,
    )


def batch_arrays(
    c: TaskConfig, B: int, noise_sd: float
) -> tuple[TaskState, Plant, Target, Drive, StepOut]:
    """The per-env arrays of a batch of B envs of config ``c``, zeroed (a reset fills them);
    ``noise_sd`` the nominal sensor noise [rad]."""
    p = c.params
    g = p.geometry
    lay = c.layout
    i64 = np.int64
    quat = np.zeros((B, 4))
    quat[:, 0] = 1.0
    state = TaskState(
        quat=quat,
        omega=np.zeros((B, 3)),
        k=np.zeros(B, dtype=i64),
        row0=np.zeros(B, dtype=i64),
        block_start=np.zeros(B, dtype=i64),
        k_spin=np.zeros(B, dtype=i64),
        k_steady=np.zeros(B, dtype=i64),
        gamma_prev=np.zeros(B),
        gamma_unw=np.zeros(B),
        gamma_start=np.zeros(B),
        euler=np.zeros((B, 6)),
        coil_i=np.zeros((B, g.m_s)),
        coil_z=np.zeros((B, g.m_s)),
        cmd_prev=np.zeros((B, g.m_s)),
        act_hist=np.zeros((B, int(c.actuation_split[0]) + 1, c.action_dim)),
        obs_hist=np.zeros((B, c.sensing_delay + 1, lay.dim)),
        sens_prev=np.zeros((B, 3)),
        sens_rate=np.zeros((B, 3)),
        inc_prev=np.zeros((B, g.m_s)),
        coil_temp=np.full((B, g.m_s), p.thermal.ambient_c),
        coil_r=np.full((B, g.m_s), p.electrical.resistance),
    )
    plant = Plant(
        inertia=np.tile(p.rotor.inertia * c.plant_factor("inertia"), (B, 1)),
        friction=np.tile(p.rotor.friction_axes * c.plant_factor("friction"), (B, 1)),
        curve_scale=np.full(B, c.plant_factor("curve_scale")),
        noise_sd=np.full(B, noise_sd),
    )
    target = Target(np.zeros((B, 2)), np.zeros((B, 2)), np.zeros((B, 2)))
    drive = Drive(
        dist_block=np.zeros((B, BLOCK, 3)),
        external=np.zeros((B, 3)),
        use_external=np.zeros(1, dtype=i64),
        noise_block=np.zeros((B, BLOCK, 3)),
        cur_noise_block=np.zeros((B, BLOCK, g.m_s)),
    )
    out = StepOut(
        obs=np.zeros((B, lay.dim)),
        reward=np.zeros(B),
        tilt_error_deg=np.zeros(B),
        sync_lag=np.zeros(B),
        reward_tracking=np.zeros(B),
        reward_effort=np.zeros(B),
        saturated_fraction=np.zeros(B),
        spin_rate_cmd=np.zeros(B),
        inclination_current_a=np.zeros(B),
        currents=np.zeros((B, g.m_s)),
        external_torque=np.zeros((B, 3)),
        termination=np.zeros(B, dtype=i64),
        action_clipped=np.zeros(B, dtype=i64),
        coil_temperature_rise_k=np.zeros(B),
        refused=np.zeros(1, dtype=i64),
    )
    return state, plant, target, drive, out
