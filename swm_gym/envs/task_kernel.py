"""The SWM task step, compiled: spin schedule, action mapping, physics, observation, reward
and termination for B envs in one call (swm_gym.envs.task holds the Python side: resets,
random draws, blocks). Everything here transcribes formulas that have a numpy reference
elsewhere (switching, torque.inverse_torque, dynamics, geometry, envs.layout); tests check the
fused step against them.

Inputs and outputs are NamedTuples of arrays and scalars (numba passes them to ``njit`` code
unchanged): :class:`TaskConsts` (fixed per batch), :class:`TaskState`,
:class:`Plant`, :class:`Target` (per env, updated in place), :class:`Drive` (this step's
disturbance and noise blocks) and :class:`StepOut` (what a step returns, read by name).
"""

from __future__ import annotations

import functools
import math
from typing import Any, NamedTuple

import numba
import numpy as np
from numba import njit, types
from numba.experimental import structref

from swm_gym.envs.layout import SIGNAL_INDEX, SIGNALS
from swm_gym.physics.allocation import bvls_one, redistribute_one
from swm_gym.physics.kernel import (
    FASTMATH,
    _euler6,
    _rk4_one,
    _rk4_one_el,
    _rot,
    _torque_matrix,
    _torque_matrix2,
)
from swm_gym.physics.threads import ThreadPolicy, run_in_ranges

__all__ = [
    "Drive",
    "Plant",
    "StepOut",
    "Target",
    "TaskConsts",
    "TaskState",
    "compiled_entry",
    "kernel_entry",
    "task_observe",
]

N_SIGNALS = len(SIGNALS)
# signal slots (compile-time constants, derived from the declared layout)
_ALPHA, _BETA = SIGNAL_INDEX["alpha"], SIGNAL_INDEX["beta"]
_ADOT, _BDOT, _SPIN = SIGNAL_INDEX["alpha_dot"], SIGNAL_INDEX["beta_dot"], SIGNAL_INDEX["spin_rate"]
_SG, _CG = SIGNAL_INDEX["sin_gamma"], SIGNAL_INDEX["cos_gamma"]
_AT, _BT = SIGNAL_INDEX["alpha_target"], SIGNAL_INDEX["beta_target"]
_AE, _BE = SIGNAL_INDEX["alpha_error"], SIGNAL_INDEX["beta_error"]
_SF, _CF = SIGNAL_INDEX["sin_field"], SIGNAL_INDEX["cos_field"]
_AM, _BM = SIGNAL_INDEX["alpha_meas"], SIGNAL_INDEX["beta_meas"]
_SGM, _CGM = SIGNAL_INDEX["sin_gamma_meas"], SIGNAL_INDEX["cos_gamma_meas"]
_AME, _BME = SIGNAL_INDEX["alpha_meas_error"], SIGNAL_INDEX["beta_meas_error"]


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
    el: np.ndarray  # (5,) electrical parameters (physics.kernel.electrical_params_array)
    obs_src: np.ndarray  # (nobs,) int64 signal index of each observation entry (layout)
    obs_high: np.ndarray  # (nobs,) clip bounds (layout)
    expand: np.ndarray  # (n_act, m_s) current-mode expansion (push-pull)
    rows: np.ndarray  # (n_rows, m_s) switching currents per row [A]
    ramp_rows: np.ndarray  # (n_ramp,) int64 row at each tick of the start-up ramp
    stator_cols: np.ndarray  # (3, m_s): the stator axes by column (what the torque matrix reads)
    rotor_axes: np.ndarray  # (m_r, 3)
    table: np.ndarray  # (cells, 4) spline of g (physics.kernel.g_table)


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
    refused: np.ndarray  # (1,) int64: 1 + the env whose action was not finite (step refused)


@njit(cache=True, inline="always")
def _rot_xyz(a, b, g, R):
    # R = Rx(a) Ry(b) Rz(g) (geometry.euler_xyz_to_matrix)
    ca, sa, cb, sb, cg, sg = (
        math.cos(a),
        math.sin(a),
        math.cos(b),
        math.sin(b),
        math.cos(g),
        math.sin(g),
    )
    R[0, 0] = cb * cg
    R[0, 1] = -cb * sg
    R[0, 2] = sb
    R[1, 0] = sa * sb * cg + ca * sg
    R[1, 1] = -sa * sb * sg + ca * cg
    R[1, 2] = -sa * cb
    R[2, 0] = -ca * sb * cg + sa * sg
    R[2, 1] = ca * sb * sg + sa * cg
    R[2, 2] = ca * cb


@njit(cache=True, inline="always")
def _row(c, st, b, k):
    # switching row at tick k: row 1 before the ramp, the ramp's rows, then n rows per dt_s
    # (switching.spin_currents; a warm start has k_spin = k_steady = 0)
    if k >= st.k_steady[b]:
        return (st.row0[b] + c.level * ((k - st.k_steady[b]) // c.sps)) % c.rows.shape[0]
    if k < st.k_spin[b]:
        return 0
    return c.ramp_rows[k - st.k_spin[b]]


@njit(cache=True, inline="always")
def _commanded(c, st, b, k):
    # (commanded spin angle since gamma_start, commanded spin rate) at tick k
    # (switching.commanded_angle of the start-up ramp)
    ks, kq = st.k_spin[b], st.k_steady[b]
    if k >= kq:
        base = 0.0
        if kq > ks:
            base = c.spin_cmd * ((kq - ks) * c.dt - 0.5 * c.ramp_time)
        return base + c.spin_cmd * ((k - kq) * c.dt), c.spin_cmd
    ts = (k - ks) * c.dt
    if ts < 0.0:
        return 0.0, 0.0
    if ts < c.ramp_time:
        return c.spin_cmd * ts * ts / (2.0 * c.ramp_time), c.spin_cmd * ts / c.ramp_time
    return c.spin_cmd * (ts - 0.5 * c.ramp_time), c.spin_cmd


@njit(cache=True, inline="always")
def _observe(c, es, target, noise, field, sig, obs, q):
    # the signal vector (envs.layout.signals), then the mode's entries gathered and clipped
    sig[_ALPHA] = es[0]
    sig[_BETA] = es[1]
    sig[_ADOT] = es[3]
    sig[_BDOT] = es[4]
    sig[_SPIN] = es[5]
    sig[_SG] = math.sin(es[2])
    sig[_CG] = math.cos(es[2])
    sig[_AT] = target[0]
    sig[_BT] = target[1]
    sig[_AE] = es[0] - target[0]
    sig[_BE] = es[1] - target[1]
    sig[_SF] = math.sin(field)
    sig[_CF] = math.cos(field)
    a = _quant(es[0] + noise[0], q)
    b = _quant(es[1] + noise[1], q)
    g = _quant(es[2] + noise[2], q)
    sig[_AM] = a
    sig[_BM] = b
    sig[_SGM] = math.sin(g)
    sig[_CGM] = math.cos(g)
    sig[_AME] = a - target[0]
    sig[_BME] = b - target[1]
    high = c.obs_high
    n = c.obs_src.shape[0]
    for i in range(n):
        v = sig[c.obs_src[i]]
        if not math.isfinite(v):  # a non-finite state (it terminates): a finite, in-space obs
            v = 0.0
        obs[i] = min(max(v, -high[i]), high[i])


@njit(cache=True, inline="always")
def _observe_currents(c, cur, obs):
    # the coil currents after the signals (layout: the ``coil_current_j`` entries)
    n = c.obs_src.shape[0]
    high = c.obs_high
    for j in range(cur.shape[0]):
        v = cur[j]
        if not math.isfinite(v):
            v = 0.0
        obs[n + j] = min(max(v, -high[n + j]), high[n + j])


@njit(cache=True, inline="always")
def _quant(x, q):
    # an encoder of resolution q reads the nearest multiple of q (q = 0: exact)
    if q > 0.0:
        return q * math.floor(x / q + 0.5)
    return x


@njit(cache=True, inline="always")
def _measure(c, st, b, es, noise, update, init, m):
    """The sensor model (docs/envs.md, "Sensors"): m[:3] the measured angles (true + noise,
    quantized), m[3:] the rates, the first-order low-pass of the measured angles' difference
    (gamma's wrapped to one turn); ``update`` advances the filter one tick, ``init`` starts
    it at the true rates (the filter has settled during the spin-up)."""
    for i in range(3):
        m[i] = _quant(es[i] + noise[i], c.enc_q)
    if init:
        for i in range(3):
            st.sens_prev[b, i] = m[i]
            st.sens_rate[b, i] = es[3 + i]
    elif update:
        for i in range(3):
            d = m[i] - st.sens_prev[b, i]
            if i == 2:
                d = (d + math.pi) % (2.0 * math.pi) - math.pi
            st.sens_rate[b, i] += c.rate_alpha * (d / c.dt - st.sens_rate[b, i])
            st.sens_prev[b, i] = m[i]
    for i in range(3):
        m[3 + i] = st.sens_rate[b, i]
        noise[i] = 0.0


@njit(cache=True, inline="always")
def _emit_obs(c, st, b, k, fresh, obs):
    # with sensing latency the policy gets the observation of tick k - sense_delay (the ring
    # holds the reset observation before that); ``fresh`` is this tick's
    D = c.sense_delay + 1
    slot = st.obs_hist[b, k % D]
    for i in range(obs.shape[0]):
        slot[i] = fresh[i]
    old = st.obs_hist[b, (k + 1) % D]
    for i in range(obs.shape[0]):
        obs[i] = old[i]


@njit(cache=True, inline="always")
def _target(tg, b, t, out):
    for i in range(2):
        out[i] = tg.amp[b, i] * math.sin(2.0 * math.pi * tg.freq[b, i] * t + tg.phase[b, i])


@njit(cache=True)
def _observe_all(c, st, plant, tg, drive, obs_out, spin_cmd_out, idx, init):
    R = np.empty((3, 3))
    target = np.empty(2)
    noise = np.empty(3)
    m = np.empty(6)
    sig = np.empty(N_SIGNALS)
    n_rows = c.rows.shape[0]
    for b in idx:
        _euler6(st.quat[b], st.omega[b], R, st.euler[b])
        k = st.k[b]
        _target(tg, b, k * c.dt, target)
        j = k - st.block_start[b]
        for i in range(3):
            noise[i] = drive.noise_block[b, j, i] * plant.noise_sd[b]
        row = _row(c, st, b, k) % n_rows
        field = c.theta1 + row * c.estep
        if c.measured_state:
            _measure(c, st, b, st.euler[b], noise, False, init, m)
            _observe(c, m, target, noise, field, sig, obs_out[b], 0.0)
        else:
            _observe(c, st.euler[b], target, noise, field, sig, obs_out[b], c.enc_q)
        if c.obs_currents:
            _observe_currents(c, st.coil_i[b], obs_out[b])
        spin_cmd_out[b] = _commanded(c, st, b, k)[1]


@njit(cache=True, fastmath=FASTMATH)
def _task_one(b, actions, active, c, st, plant, tg, drive, out, scratch):
    """The task step of env b (scratch arrays passed in)."""
    R, r, K, A, buf, Td, y, a, target, noise, du_acc, free, res, sig, vec, fresh = scratch[:16]
    iwork, awork, asmall, K0, meas, u0 = scratch[16:]
    # the allocation's torque matrix at the true pose is also RK4's first stage (reused)
    reuse_k0 = False
    cmd, lo_a, hi_a = vec[0], vec[1], vec[2]
    m_s = c.stator_cols.shape[1]
    rows = c.rows
    h = c.dt / c.n_sub
    cur = out.currents[b]
    t_ext = out.external_torque[b]
    n_clip = 0
    effort = 0.0
    for i in range(a.shape[0]):
        v = actions[b, i]
        cl = min(max(v, -1.0), 1.0)
        if cl != v:
            n_clip += 1
        a[i] = cl
        effort += cl * cl
    out.action_clipped[b] = n_clip
    k = st.k[b]
    if c.act_delay > 0:
        # actuation latency: the action sent act_delay ticks ago (zeros before that)
        D = c.act_delay + 1
        hist = st.act_hist[b]
        for i in range(a.shape[0]):
            hist[k % D, i] = a[i]
        for i in range(a.shape[0]):
            a[i] = hist[(k + 1) % D, i]
    row = _row(c, st, b, k)
    if c.voltage_mode:
        # terminal voltages (the coil currents follow from the electrical model)
        for j in range(m_s):
            cmd[j] = c.supply_voltage * a[j]
    elif c.torque_mode:
        # inclination torque (config.torque_from_action) -> the allocation of the increments
        # du in the bounds -u_sat - u_spin, u_sat - u_spin (exact or redistributed), then
        # u = u_spin + du
        Td[0] = c.torque_scale * a[0]
        Td[1] = c.torque_scale * a[1]
        Td[2] = 0.0
        if c.sensed_allocation:
            # the driver allocates at the sensed pose, as a real one does: the measurement the
            # policy saw (true Euler angles of this tick plus this tick's sensor noise)
            jb0 = k - st.block_start[b]
            es0 = st.euler[b]
            _rot_xyz(
                _quant(es0[0] + drive.noise_block[b, jb0, 0] * plant.noise_sd[b], c.enc_q),
                _quant(es0[1] + drive.noise_block[b, jb0, 1] * plant.noise_sd[b], c.enc_q),
                _quant(es0[2] + drive.noise_block[b, jb0, 2] * plant.noise_sd[b], c.enc_q),
                R,
            )
            _torque_matrix(R, c.stator_cols, c.rotor_axes, c.table, 1.0, r, K)
        else:
            # the nominal K (the driver's, unit scale) and the plant's (RK4's first stage)
            _rot(st.quat[b], R)
            _torque_matrix2(R, c.stator_cols, c.rotor_axes, c.table, plant.curve_scale[b], r, K, K0)
            reuse_k0 = True
        if c.exact_allocation:
            # min |K du - Td|^2 + lam^2 |du|^2 in the bounds (torque.inverse_torque("exact"))
            for j in range(m_s):
                lo_a[j] = -c.u_sat - rows[row, j]
                hi_a[j] = c.u_sat - rows[row, j]
            bvls_one(K, Td, lo_a, hi_a, c.alloc_lam, c.alloc_iter, du_acc, iwork, awork, asmall)
        else:
            # the redistributed pseudo-inverse (torque.inverse_torque("redistribute")): clip,
            # fix the currents at a bound, solve again with the free ones
            for j in range(m_s):
                lo_a[j] = -c.u_sat - rows[row, j]
                hi_a[j] = c.u_sat - rows[row, j]
            redistribute_one(K, Td, lo_a, hi_a, c.sigma_min, c.damping, du_acc, free, res, A, y)
        for j in range(m_s):
            cmd[j] = min(max(rows[row, j] + du_acc[j], -c.u_sat), c.u_sat)
    else:
        for j in range(m_s):
            uab = 0.0
            for i in range(a.shape[0]):
                uab += a[i] * c.expand[i, j]
            cmd[j] = min(max(rows[row, j] * (1.0 + 2.0 * uab), -c.u_sat), c.u_sat)
            if not c.delay_spin:
                du_acc[j] = 2.0 * uab  # the inclination part (the latency rule's, below)
    nsat = 0
    for j in range(m_s):
        if c.voltage_mode:
            if abs(cmd[j]) >= c.supply_voltage * (1.0 - 1e-12):
                nsat += 1
        elif abs(cmd[j]) >= c.u_sat - 1e-12:
            nsat += 1
    jb = k - st.block_start[b]
    use_external = drive.use_external[0] != 0
    for i in range(3):
        t_ext[i] = drive.external[b, i] if use_external else drive.dist_block[b, jb, i]
    if active[b]:
        # the command takes effect act_frac_sub substeps into the period (fractional latency)
        n1 = c.act_frac_sub
        prev = st.cmd_prev[b]
        if n1 > 0 and not c.delay_spin and not c.voltage_mode:
            # v1's rule: the spin currents of this period's row from its start, with the last
            # period's inclination part until the command takes effect
            for j in range(m_s):
                if c.torque_mode:
                    u0[j] = min(max(rows[row, j] + st.inc_prev[b, j], -c.u_sat), c.u_sat)
                else:
                    u0[j] = min(max(rows[row, j] * (1.0 + st.inc_prev[b, j]), -c.u_sat), c.u_sat)
            prev = u0
        for seg in range(0 if n1 > 0 else 1, 2):
            ns = n1 if seg == 0 else c.n_sub - n1
            u = prev if seg == 0 else cmd
            if c.coil_dynamics:
                _rk4_one_el(
                    st.quat[b],
                    st.omega[b],
                    st.coil_i[b],
                    st.coil_z[b],
                    u,
                    t_ext,
                    plant.inertia[b],
                    plant.friction[b],
                    c.el,
                    c.stator_cols,
                    c.rotor_axes,
                    c.table,
                    plant.curve_scale[b],
                    ns,
                    h,
                    R,
                    r,
                    K,
                    buf,
                    K0,
                    reuse_k0,
                )
            else:
                _rk4_one(
                    st.quat[b],
                    st.omega[b],
                    u,
                    t_ext,
                    plant.inertia[b],
                    plant.friction[b],
                    c.stator_cols,
                    c.rotor_axes,
                    c.table,
                    plant.curve_scale[b],
                    ns,
                    h,
                    R,
                    r,
                    K,
                    buf,
                    K0,
                    reuse_k0,
                )
            reuse_k0 = False  # (the second segment starts elsewhere)
        for j in range(m_s):
            st.cmd_prev[b, j] = cmd[j]
        if not c.delay_spin and not c.voltage_mode:
            # what v1's latency rule holds for the next period (v0 and the voltage mode: unused)
            for j in range(m_s):
                st.inc_prev[b, j] = du_acc[j]
        k += 1
        st.k[b] = k
    # the coil currents: the integrated ones, or the ideal drive's command
    inc2 = 0.0
    for j in range(m_s):
        cur[j] = st.coil_i[b, j] if c.coil_dynamics else cmd[j]
        d = cur[j] - rows[row, j]
        inc2 += d * d
    out.inclination_current_a[b] = math.sqrt(inc2 / m_s)
    es = st.euler[b]
    _euler6(st.quat[b], st.omega[b], R, es)
    dg = (es[2] - st.gamma_prev[b] + math.pi) % (2.0 * math.pi) - math.pi
    st.gamma_unw[b] += dg
    st.gamma_prev[b] = es[2]
    t = k * c.dt
    _target(tg, b, t, target)
    ea = es[0] - target[0]
    eb = es[1] - target[1]
    e = math.degrees(math.sqrt(ea * ea + eb * eb))
    rt = 1.0 / (1.0 + (e / c.error_scale_deg) ** 2)
    re = -c.effort_weight * effort / a.shape[0]
    cmd_angle, cmd_rate = _commanded(c, st, b, k)
    lag = st.gamma_unw[b] - st.gamma_start[b] - cmd_angle
    finite = True
    for i in range(4):
        if not math.isfinite(st.quat[b, i]):
            finite = False
    for i in range(3):
        if not math.isfinite(st.omega[b, i]):
            finite = False
    if not finite:
        code = 3
    elif abs(es[0]) > c.workspace or abs(es[1]) > c.workspace:
        code = 1
    elif abs(lag) > c.half_period:
        code = 2
    else:
        code = 0
    out.termination[b] = code
    out.reward[b] = -1.0 if code > 0 else rt + re
    out.tilt_error_deg[b] = e
    out.sync_lag[b] = lag
    out.reward_tracking[b] = rt
    out.reward_effort[b] = re
    out.saturated_fraction[b] = nsat / m_s
    out.spin_rate_cmd[b] = cmd_rate
    jn = k - st.block_start[b]
    for i in range(3):
        noise[i] = drive.noise_block[b, jn, i] * plant.noise_sd[b]
    row_next = _row(c, st, b, k)
    # without sensing latency straight into the output, else through the ring (_emit_obs)
    dest = out.obs[b] if c.sense_delay == 0 else fresh
    field = c.theta1 + row_next * c.estep
    if c.measured_state:
        _measure(c, st, b, es, noise, active[b], False, meas)
        _observe(c, meas, target, noise, field, sig, dest, 0.0)
    else:
        _observe(c, es, target, noise, field, sig, dest, c.enc_q)
    if c.obs_currents:
        _observe_currents(c, cur, dest)
    if c.sense_delay > 0:
        _emit_obs(c, st, b, k, fresh, out.obs[b])


@njit(cache=True, inline="always")
def _take(fb, o, n0, n1):
    # an (n0, n1) view of fb at offset o (the scratch of _task_chunk is one allocation)
    return fb[o : o + n0 * n1].reshape((n0, n1)), o + n0 * n1


@njit(cache=True)
def _task_scratch(m_s, m_r, n_act, nobs):
    """(fb, scratch): the scratch arrays of the task step, views into three allocations (one
    per dtype; 20 separate ones cost ~0.4 us per call). fb is the float part, which
    _task_rows zeroes before its envs (so it is not zeroed here)."""
    fb = np.empty(
        9
        + m_r * (3 + m_s)
        + 3 * m_s
        + 9
        + 6 * (7 + 2 * m_s)
        + 3
        + 3
        + n_act
        + 2
        + 3
        + m_s
        + 3
        + N_SIGNALS
        + 3 * m_s
        + nobs
        + 5 * m_s
        + 48
        + 3 * m_s
        + 6
        + m_s
    )
    o = 0
    R, o = _take(fb, o, 3, 3)
    r, o = _take(fb, o, m_r, 3 + m_s)
    K, o = _take(fb, o, 3, m_s)
    A, o = _take(fb, o, 3, 3)
    buf, o = _take(fb, o, 6, 7 + 2 * m_s)
    Td, o = _take(fb, o, 1, 3)
    y, o = _take(fb, o, 1, 3)
    a, o = _take(fb, o, 1, n_act)
    target, o = _take(fb, o, 1, 2)
    noise, o = _take(fb, o, 1, 3)
    du_acc, o = _take(fb, o, 1, m_s)
    res, o = _take(fb, o, 1, 3)
    sig, o = _take(fb, o, 1, N_SIGNALS)
    vec, o = _take(fb, o, 3, m_s)
    fresh, o = _take(fb, o, 1, nobs)
    awork, o = _take(fb, o, m_s, 5)
    asmall, o = _take(fb, o, 6, 8)
    K0, o = _take(fb, o, 3, m_s)
    meas, o = _take(fb, o, 1, 6)
    u0, o = _take(fb, o, 1, m_s)
    scratch = (
        R,
        r,
        K,
        A,
        buf,
        Td[0],
        y[0],
        a[0],
        target[0],
        noise[0],
        du_acc[0],
        np.empty(m_s, dtype=np.bool_),
        res[0],
        sig[0],
        vec,
        fresh[0],
        np.empty((2, m_s), dtype=np.int64),
        awork,
        asmall,
        K0,
        meas[0],
        u0[0],
    )
    return fb, scratch


@njit(cache=True, inline="always")
def _task_rows(lo, hi, actions, active, c, st, plant, tg, drive, out, fb, scratch):
    # envs lo..hi-1 on the scratch of _task_scratch; its float part starts at zero on every
    # call, as a fresh allocation would (the bool and int parts are written before read)
    fb[:] = 0.0
    for b in range(lo, hi):
        _task_one(b, actions, active, c, st, plant, tg, drive, out, scratch)


@njit(cache=True)
def _task_chunk(lo, hi, actions, active, c, st, plant, tg, drive, out):
    # envs lo..hi-1 with scratch of their own (the threaded build: one range per thread)
    fb, scratch = _task_scratch(
        c.stator_cols.shape[1], c.rotor_axes.shape[0], actions.shape[1], out.obs.shape[1]
    )
    _task_rows(lo, hi, actions, active, c, st, plant, tg, drive, out, fb, scratch)


@njit(cache=True)
def _refuse_non_finite(actions, refused):
    # the step is refused (nothing is changed) if an action is not finite: refused[0] = 1 +
    # the first such env (0: accepted); the caller raises. The serial entry calls it inside
    # the kernel, the threaded one (_ThreadedEntry) from Python before its ranges: one check
    refused[0] = 0
    for b in range(actions.shape[0]):
        for i in range(actions.shape[1]):
            if not math.isfinite(actions[b, i]):
                refused[0] = 1 + b
                return True
    return False


# The threaded ranges and the observation take the NamedTuples' fields flat (``*args``) and
# rebuild the NamedTuples inside: numba's dispatcher types flat arrays in C (~0.05 us each) but
# a NamedTuple argument in Python (~20 us for these five). The serial step takes one StepArgs
# (below), cheaper still. The slice bounds are module constants derived from the NamedTuples'
# fields (numba needs them static).
_I0 = 2  # args[0], args[1]: actions, active
_I1 = _I0 + len(TaskConsts._fields)
_I2 = _I1 + len(TaskState._fields)
_I3 = _I2 + len(Plant._fields)
_I4 = _I3 + len(Target._fields)
_I5 = _I4 + len(Drive._fields)
_I6 = _I5 + len(StepOut._fields)
_R0, _R1, _R2, _R3, _R4, _R5, _R6 = (i + 2 for i in (_I0, _I1, _I2, _I3, _I4, _I5, _I6))
# (_task_step_range: the same after lo, hi)
_J1 = len(TaskConsts._fields)  # task_observe: consts, state, plant, target, drive, obs, cmd
_J2 = _J1 + len(TaskState._fields)
_J3 = _J2 + len(Plant._fields)
_J4 = _J3 + len(Target._fields)
_J5 = _J4 + len(Drive._fields)
_J6 = _J5 + 1
_J7 = _J6 + 1
_J8 = _J7 + 1


@njit(cache=True)
def _observe_flat(*args):
    _observe_all(
        TaskConsts(*args[0:_J1]),
        TaskState(*args[_J1:_J2]),
        Plant(*args[_J2:_J3]),
        Target(*args[_J3:_J4]),
        Drive(*args[_J4:_J5]),
        args[_J5],
        args[_J6],
        args[_J7],
        args[_J8],
    )


def task_observe(c, st, plant, tg, drive, obs_out, spin_cmd_out, idx, init=False) -> None:
    """Observations of the envs ``idx`` (int64 array) of the current state into the rows
    ``idx`` of ``obs_out`` (B, nobs), their Euler state into ``st.euler`` and their commanded
    spin rate into ``spin_cmd_out`` (B,); ``init`` (at a reset) starts the sensor model's rate
    filter of those envs."""
    _observe_flat(*c, *st, *plant, *tg, *drive, obs_out, spin_cmd_out, idx, bool(init))


# The serial step takes one argument, a StructRef of the batch's NamedTuples and its scratch
# (built once per batch: SWMBatch updates the arrays in place): numba unboxes it as one
# pointer, where the 82 flat arguments it replaced cost ~2.6 us and a fresh scratch ~2 us per
# call, a third of a single env's kernel call (measured: 14.6 -> 9.8 us per single-env call,
# the same steps bit for bit). The field names must not shadow the names of numba's generated
# constructor.
@structref.register
class StepArgsType(types.StructRef):
    def preprocess_fields(self, fields):
        return tuple((name, types.unliteral(t)) for name, t in fields)


class StepArgs(structref.StructRefProxy):
    """The serial step's arguments (:func:`kernel_entry`): held by the batch, opaque here."""


structref.define_proxy(
    StepArgs,
    StepArgsType,
    ["actions", "active", "consts", "state", "plant", "target", "drive", "out", "fb", "scratch"],
)


@njit(cache=True)
def _new_step_args(actions, active, consts, state, plant, target, drive, out):
    fb, scratch = _task_scratch(
        consts.stator_cols.shape[1], consts.rotor_axes.shape[0], actions.shape[1], out.obs.shape[1]
    )
    return StepArgs(actions, active, consts, state, plant, target, drive, out, fb, scratch)


# Two entry points (numba's cache keys on the function, not on ``parallel``, so one Python
# function compiled both ways would share a cache entry).
@njit(cache=True)
def _task_step_serial(*args):
    ws = args[0]
    out = ws.out
    actions = ws.actions
    if _refuse_non_finite(actions, out.refused):
        return
    st = ws.state
    _task_rows(
        0,
        st.quat.shape[0],
        actions,
        ws.active,
        ws.consts,
        st,
        ws.plant,
        ws.target,
        ws.drive,
        out,
        ws.fb,
        ws.scratch,
    )


@njit(cache=True, nogil=True)
def _task_step_range(*args):
    # envs args[0]..args[1]-1 of the step, the GIL released: the threaded build runs these
    # ranges on Python threads (_ThreadedEntry). The same _task_chunk as the serial build, so
    # the results are identical, and no parallel=True build to compile (that took ~2.5 min).
    _task_chunk(
        args[0],
        args[1],
        args[2],
        args[3],
        TaskConsts(*args[_R0:_R1]),
        TaskState(*args[_R1:_R2]),
        Plant(*args[_R2:_R3]),
        Target(*args[_R3:_R4]),
        Drive(*args[_R4:_R5]),
        StepOut(*args[_R5:_R6]),
    )


def compiled_entry(dispatcher, args: tuple):
    """The compiled entry point of the ``*args`` function ``dispatcher`` for the argument tuple
    ``args``, called as ``fn(args)``; compiled (or loaded from numba's cache) without running.
    It skips numba's dispatcher, which types every argument on every call (~2 us per call for
    the 81 flat arguments of a threaded range); the arguments must keep their types (SWMBatch
    updates its arrays in place). Falls back to the dispatcher if numba's API differs."""
    sig = (numba.typeof(args),)
    try:
        dispatcher.compile(sig)
        return dispatcher.overloads[sig].entry_point
    except (AttributeError, KeyError, TypeError):  # pragma: no cover (another numba)
        return lambda a: dispatcher(*a)


class _ThreadedEntry:
    """The threaded step: the non-finite check, then _task_step_range over ranges of the batch
    on threads (physics.threads.run_in_ranges; the GIL released), on the flat arguments
    ``(actions, active, *consts, *state, *plant, *target, *drive, *out)`` (81 of them: their
    unboxing is per range, small next to a range's envs). Its entry is compiled on first call
    (only if the policy uses it)."""

    def __init__(self, args: tuple):
        self.fn: Any = None
        self.args = args
        self.B = args[0].shape[0]
        self.refused = args[_I6 - 1]  # StepOut.refused

    def __call__(self) -> None:
        a = self.args
        if _refuse_non_finite(a[0], self.refused):  # before anything changes, as serially
            return
        if self.fn is None:
            self.fn = compiled_entry(_task_step_range, (0, self.B, *a))
        fn = self.fn
        run_in_ranges(lambda lo, hi: fn((lo, hi, *a)), self.B)


def kernel_entry(
    actions: np.ndarray,
    active: np.ndarray,
    c: TaskConsts,
    st: TaskState,
    plant: Plant,
    tg: Target,
    drive: Drive,
    out: StepOut,
    num_threads: int | str | None = None,
) -> ThreadPolicy:
    """The compiled step of a batch, called with no arguments: the serial or the threaded
    build by the threading policy (physics.threads; identical results either way). Both hold
    the arrays given, which must be updated in place from then on (SWMBatch does)."""
    ws = _new_step_args(actions, active, c, st, plant, tg, drive, out)
    serial = functools.partial(compiled_entry(_task_step_serial, (ws,)), (ws,))
    flat = (actions, active, *c, *st, *plant, *tg, *drive, *out)
    return ThreadPolicy(serial, _ThreadedEntry(flat), actions.shape[0], num_threads)
