"""Compiled twin of :mod:`swm_gym.envs.actuation`: the coil commands of one env's action, an
``inline="always"`` building block of the task step (envs.task_nb). tests/test_env.py checks
it against ``actuation.command_currents``."""

from __future__ import annotations

from numba import njit

from swm_gym.envs.layout_nb import quantize
from swm_gym.physics.allocation_nb import bvls_one, redistribute_one
from swm_gym.physics.geometry_nb import euler_xyz_matrix, quat_matrix
from swm_gym.physics.torque_nb import torque_matrix_one, torque_matrix_pair

__all__ = ["command_one"]


@njit(cache=True, inline="always")
def command_one(c, st, plant, drive, b, k, row, a, sc):
    """The commands of env b at tick k into ``sc.cmd`` (the switching row ``row``, the
    clipped, delayed action ``a``), the inclination part into ``sc.du_acc`` (torque and
    current modes). True when the torque matrix at the true pose, with the plant's curve
    scale, is in ``sc.K0`` (RK4's first stage reuses it)."""
    m_s = c.stator_cols.shape[1]
    rows = c.rows
    cmd, lo_a, hi_a, du_acc, R, K = sc.cmd, sc.lo, sc.hi, sc.du_acc, sc.R, sc.K
    reuse_k0 = False
    if c.voltage_mode:
        # terminal voltages (the coil currents follow from the electrical model)
        for j in range(m_s):
            cmd[j] = c.supply_voltage * a[j]
    elif c.torque_mode:
        # inclination torque (actuation.torque_from_action) -> the allocation of the
        # increments du in the bounds -u_sat - u_spin, u_sat - u_spin (exact or
        # redistributed), then u = u_spin + du
        Td = sc.Td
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
            torque_matrix_one(R, c.stator_cols, c.rotor_axes, c.table, 1.0, sc.r, K)
        else:
            # the nominal K (the driver's, unit scale) and the plant's (RK4's first stage)
            quat_matrix(st.quat[b], R)
            torque_matrix_pair(
                R, c.stator_cols, c.rotor_axes, c.table, plant.curve_scale[b], sc.r, K, sc.K0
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
    return reuse_k0
