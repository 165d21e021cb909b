"""Compiled twin of :mod:`swm_gym.envs.task`: the SWM task step of B envs in one call (spin
schedule, actuation, physics, observation, reward and termination); envs.task holds the Python
side (resets, random draws, blocks) and calls :func:`kernel_entry` (and layout_nb.task_observe).

The step is composed of the other twins' building blocks, each tested against its numpy
reference: the actuation (here: its reference is envs.actuation), the rotor (physics.dynamics_nb,
physics.electrical_nb), the observation and the sensor model (envs.layout_nb), the reward and
termination (envs.reward_nb). Its arrays are the NamedTuples of envs.task_arrays (numba passes
them to ``njit`` code unchanged); tests check the fused step against the references.
"""

from __future__ import annotations

import functools
import math
from typing import Any

import numpy as np
from numba import njit, types
from numba.experimental import structref

from swm_gym.envs import reward_nb
from swm_gym.envs.layout_nb import (
    emit_delayed_obs,
    measure_one,
    observe_currents,
    observe_one,
    quantize,
    target_at,
)
from swm_gym.envs.reward import Termination
from swm_gym.envs.spin_schedule_nb import commanded_at, row_at
from swm_gym.envs.task_arrays import (
    Drive,
    Plant,
    StepOut,
    Target,
    TaskConsts,
    TaskState,
)
from swm_gym.envs.task_arrays_nb import task_scratch
from swm_gym.physics.allocation_nb import bvls_one, redistribute_one
from swm_gym.physics.binding import (
    FASTMATH,
    ThreadPolicy,
    compiled_entry,
    flat_bounds,
    run_in_ranges,
)
from swm_gym.physics.dynamics_nb import rk4_one
from swm_gym.physics.electrical_nb import rk4_one_el
from swm_gym.physics.geometry_nb import euler6, euler_xyz_matrix, quat_matrix
from swm_gym.physics.thermal_nb import heat_pairs
from swm_gym.physics.torque_nb import torque_matrix_one, torque_matrix_pair

__all__ = ["kernel_entry", "task_scratch"]

OVER_TEMPERATURE = int(Termination.OVER_TEMPERATURE)


@njit(cache=True, fastmath=FASTMATH)
def _task_one(b, actions, active, c, st, plant, tg, drive, out, sc):
    """The task step of env b (its scratch ``sc``: a TaskScratch)."""
    R, r, K, K0, buf, a, target, noise = sc.R, sc.r, sc.K, sc.K0, sc.buf, sc.a, sc.target, sc.noise
    cmd, du_acc, sig, fresh, meas, u0 = sc.cmd, sc.du_acc, sc.sig, sc.fresh, sc.meas, sc.u0
    lo_a, hi_a, Td, i2 = sc.lo, sc.hi, sc.Td, sc.i2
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
    row = row_at(c, st, b, k)
    # the commands (envs.actuation, the reference): voltages, or currents on the row
    reuse_k0 = False
    if c.voltage_mode:
        # terminal voltages (the coil currents follow from the electrical model)
        for j in range(m_s):
            cmd[j] = c.supply_voltage * a[j]
    elif c.torque_mode:
        # inclination torque (actuation.torque_from_action) -> the allocation of the
        # increments du in the bounds -u_sat - u_spin, u_sat - u_spin (exact or
        # redistributed), then u = u_spin + du
        Td[0] = c.torque_scale * a[0]
        Td[1] = c.torque_scale * a[1]
        Td[2] = 0.0
        if c.sensed_allocation:
            # the driver allocates at the sensed pose, as a real one does: the measurement the
            # policy saw (true Euler angles of this tick plus this tick's sensor noise)
            jb0 = k - st.block_start[b]
            es0 = st.euler[b]
            euler_xyz_matrix(
                quantize(es0[0] + drive.noise_block[b, jb0, 0] * plant.noise_sd[b], c.enc_q),
                quantize(es0[1] + drive.noise_block[b, jb0, 1] * plant.noise_sd[b], c.enc_q),
                quantize(es0[2] + drive.noise_block[b, jb0, 2] * plant.noise_sd[b], c.enc_q),
                R,
            )
            torque_matrix_one(R, c.stator_cols, c.rotor_axes, c.table, 1.0, r, K)
        else:
            # the nominal K (the driver's, unit scale) and the plant's (RK4's first stage)
            quat_matrix(st.quat[b], R)
            torque_matrix_pair(
                R, c.stator_cols, c.rotor_axes, c.table, plant.curve_scale[b], r, K, K0
            )
            reuse_k0 = True
        if c.exact_allocation:
            # min |K du - Td|^2 + lam^2 |du|^2 in the bounds (torque.inverse_torque("exact"))
            for j in range(m_s):
                lo_a[j] = -c.u_sat - rows[row, j]
                hi_a[j] = c.u_sat - rows[row, j]
            bvls_one(
                K, Td, lo_a, hi_a, c.alloc_lam, c.alloc_iter, du_acc, sc.iwork, sc.awork, sc.asmall
            )
        else:
            # the redistributed pseudo-inverse (torque.inverse_torque("redistribute")): clip,
            # fix the currents at a bound, solve again with the free ones
            for j in range(m_s):
                lo_a[j] = -c.u_sat - rows[row, j]
                hi_a[j] = c.u_sat - rows[row, j]
            redistribute_one(
                K, Td, lo_a, hi_a, c.sigma_min, c.damping, du_acc, sc.free, sc.res, sc.A, sc.y
            )
        for j in range(m_s):
            cmd[j] = min(max(rows[row, j] + du_acc[j], -c.u_sat), c.u_sat)
    else:
        for j in range(m_s):
            uab = 0.0
            for i in range(a.shape[0]):
                uab += a[i] * c.expand[i, j]
            cmd[j] = min(max(rows[row, j] * (1.0 + 2.0 * uab), -c.u_sat), c.u_sat)
            if not c.delay_spin:
                du_acc[j] = 2.0 * uab  # the inclination part (the latency rule's)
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
        if c.thermal:
            for j in range(m_s):
                i2[j] = st.coil_i[b, j] * st.coil_i[b, j]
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
        if c.cur_noise > 0.0 and not c.voltage_mode:
            # the current loop regulates the measured current i + n: the same as the true one
            # toward the reference less n (the noise held over the period)
            for j in range(m_s):
                nj = c.cur_noise * drive.cur_noise_block[b, jb, j]
                sc.un[j] = cmd[j] - nj
                sc.pn[j] = prev[j] - nj
            cmd_i, prev_i = sc.un, sc.pn
        else:
            cmd_i, prev_i = cmd, prev
        for seg in range(0 if n1 > 0 else 1, 2):
            ns = n1 if seg == 0 else c.n_sub - n1
            u = prev_i if seg == 0 else cmd_i
            if c.coil_dynamics:
                rk4_one_el(
                    st.quat[b], st.omega[b], st.coil_i[b], st.coil_z[b], u, t_ext,
                    plant.inertia[b], plant.friction[b], c.el, st.coil_r[b],
                    c.stator_cols, c.rotor_axes, c.table, plant.curve_scale[b],
                    ns, h, R, r, K, buf, K0, reuse_k0,
                )  # fmt: skip
            else:
                rk4_one(
                    st.quat[b], st.omega[b], u, t_ext, plant.inertia[b], plant.friction[b],
                    c.stator_cols, c.rotor_axes, c.table, plant.curve_scale[b],
                    ns, h, R, r, K, buf, K0, reuse_k0,
                )  # fmt: skip
            reuse_k0 = False  # (the second segment starts elsewhere)
        if c.thermal:
            heat_pairs(st.coil_temp[b], st.coil_r[b], st.coil_i[b], i2, c.th, c.dt)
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
    euler6(st.quat[b], st.omega[b], R, es)
    dg = (es[2] - st.gamma_prev[b] + math.pi) % (2.0 * math.pi) - math.pi
    st.gamma_unw[b] += dg
    st.gamma_prev[b] = es[2]
    t = k * c.dt
    target_at(tg, b, t, target)
    # reward and termination, stage by stage (envs.reward)
    cmd_angle, cmd_rate = commanded_at(c, st, b, k)
    lag = st.gamma_unw[b] - st.gamma_start[b] - cmd_angle
    e, rt, re, code, reward = reward_nb.score(
        es[0], es[1], target[0], target[1], effort, a.shape[0], st.quat, st.omega, b, lag,
        c.error_scale_deg, c.effort_weight, c.workspace, c.half_period,
    )  # fmt: skip
    if c.thermal:
        hot = st.coil_temp[b, 0]
        for j in range(1, m_s):
            hot = max(hot, st.coil_temp[b, j])
        out.coil_temperature_rise_k[b] = hot - c.th[2]
        if code == 0 and hot > c.th[3]:
            code = OVER_TEMPERATURE
            reward = reward_nb.step_reward(rt, re, code)
    out.termination[b] = code
    out.reward[b] = reward
    out.tilt_error_deg[b] = e
    out.sync_lag[b] = lag
    out.reward_tracking[b] = rt
    out.reward_effort[b] = re
    out.saturated_fraction[b] = nsat / m_s
    out.spin_rate_cmd[b] = cmd_rate
    jn = k - st.block_start[b]
    for i in range(3):
        noise[i] = drive.noise_block[b, jn, i] * plant.noise_sd[b]
    row_next = row_at(c, st, b, k)
    # without sensing latency straight into the output, else through the ring (emit_delayed_obs)
    dest = out.obs[b] if c.sense_delay == 0 else fresh
    field = c.theta1 + row_next * c.estep
    if c.measured_state:
        measure_one(c, st, b, es, noise, active[b], False, meas)
        observe_one(c, meas, target, noise, field, sig, dest, 0.0)
    else:
        observe_one(c, es, target, noise, field, sig, dest, c.enc_q)
    if c.obs_currents:
        if c.cur_noise > 0.0:
            # the voltage mode's observed currents: the sensor's (this tick's noise)
            for j in range(m_s):
                sc.un[j] = cur[j] + c.cur_noise * drive.cur_noise_block[b, jb, j]
            observe_currents(c, sc.un, dest)
        else:
            observe_currents(c, cur, dest)
    if c.sense_delay > 0:
        emit_delayed_obs(c, st, b, k, fresh, out.obs[b])


# Inlined into its two entries: called, it cost a single env's step ~10 % (physics.binding,
# "Compile time")
@njit(cache=True, inline="always")
def _task_rows(lo, hi, actions, active, c, st, plant, tg, drive, out, sc):
    # envs lo..hi-1 on the scratch of task_scratch; its float part starts at zero on every
    # call, as a fresh allocation would (the bool and int parts are written before read)
    sc.floats[:] = 0.0
    for b in range(lo, hi):
        _task_one(b, actions, active, c, st, plant, tg, drive, out, sc)


@njit(cache=True)
def _task_chunk(lo, hi, actions, active, c, st, plant, tg, drive, out):
    # envs lo..hi-1 with scratch of their own (the threaded build: one range per thread)
    sc = task_scratch(
        c.stator_cols.shape[1], c.rotor_axes.shape[0], actions.shape[1], out.obs.shape[1]
    )
    _task_rows(lo, hi, actions, active, c, st, plant, tg, drive, out, sc)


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
_STEP = (TaskConsts, TaskState, Plant, Target, Drive, StepOut)
_I0, _I1, _I2, _I3, _I4, _I5, _I6 = flat_bounds(2, *_STEP)  # after actions, active
_R0, _R1, _R2, _R3, _R4, _R5, _R6 = flat_bounds(4, *_STEP)  # _task_step_range: after lo, hi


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
    ["actions", "active", "consts", "state", "plant", "target", "drive", "out", "scratch"],
)


@njit(cache=True)
def _new_step_args(actions, active, consts, state, plant, target, drive, out):
    sc = task_scratch(
        consts.stator_cols.shape[1], consts.rotor_axes.shape[0], actions.shape[1], out.obs.shape[1]
    )
    return StepArgs(actions, active, consts, state, plant, target, drive, out, sc)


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
        0, st.quat.shape[0], actions, ws.active, ws.consts, st, ws.plant, ws.target, ws.drive,
        out, ws.scratch,
    )  # fmt: skip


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


class _ThreadedEntry:
    """The threaded step: the non-finite check, then _task_step_range over ranges of the batch
    on threads (physics.binding.run_in_ranges; the GIL released), on the flat arguments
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
    build by the threading policy (physics.binding; identical results either way). Both hold
    the arrays given, which must be updated in place from then on (SWMBatch does)."""
    ws = _new_step_args(actions, active, c, st, plant, tg, drive, out)
    serial = functools.partial(compiled_entry(_task_step_serial, (ws,)), (ws,))
    flat = (actions, active, *c, *st, *plant, *tg, *drive, *out)
    return ThreadPolicy(serial, _ThreadedEntry(flat), actions.shape[0], num_threads)
