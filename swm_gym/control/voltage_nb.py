"""Compiled twin of :mod:`swm_gym.control.voltage`: the voltage-mode spin drive (a PI current loop
on the switching row's spin currents) for B envs in one call; :class:`SpinDriveKernel` is its
binding. tests/test_controllers_compiled.py checks it against the numpy reference.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numba import njit

from swm_gym.control.context_nb import Model, model_consts, spin_row
from swm_gym.envs.layout import layout
from swm_gym.physics.binding import FASTMATH, RangeKernel

_c = np.ascontiguousarray


@njit(cache=True, fastmath=FASTMATH)
def _spin_drive_one(b, obs, m, i0, sf, cf, kp, ki, res, vs, z_in, z_out, actions):
    """SpinDrive.act for env b: the PI current loop on the row's spin currents."""
    theta = math.atan2(float(obs[b, sf]), float(obs[b, cf]))
    row = spin_row(m, theta)
    for j in range(m.rows.shape[1]):
        ref = m.rows[row, j]
        err = ref - float(obs[b, i0 + j])
        z = min(max(z_in[b, j] + ki * err, -vs), vs)
        z_out[b, j] = z
        actions[b, j] = min(max(res * ref + kp * err + z, -vs), vs) / vs


@njit(cache=True)
def _spin_drive_chunk(lo, hi, obs, m, i0, sf, cf, kp, ki, res, vs, z_in, z_out, actions):
    for b in range(lo, hi):
        _spin_drive_one(b, obs, m, i0, sf, cf, kp, ki, res, vs, z_in, z_out, actions)


_SD1 = 3 + len(Model._fields)  # args: lo, hi, obs, Model, i0, sf, cf, kp, ki, res, vs, z_in,


@njit(cache=True, nogil=True)
def _spin_drive_range(*args):
    _spin_drive_chunk(args[0], args[1], args[2], Model(*args[3:_SD1]), *args[_SD1:])


class SpinDriveKernel:
    """The compiled act of a :class:`swm_gym.control.voltage.SpinDrive`."""

    def __init__(self, drive: Any, num_threads: int | str | None = None):
        ctx = drive.ctx
        m_s = ctx.params.geometry.m_s
        lay = layout(ctx.observation_mode, m_s)
        self.model = model_consts(ctx)
        ep = ctx.params.electrical
        kp, ki = drive.gains
        self.args = (
            lay.index("coil_current_0"),
            lay.index("sin_field"),
            lay.index("cos_field"),
            float(kp),
            float(ki),
            float(ep.resistance),
            float(ep.supply_voltage),
        )
        self._fn = RangeKernel(_spin_drive_range, num_threads)

    def act(self, obs: np.ndarray, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        o = np.ascontiguousarray(obs, dtype=np.float64)
        B, m_s = o.shape[0], self.model.rows.shape[1]
        z_out, actions = np.empty((B, m_s)), np.empty((B, m_s))
        self._fn.get(B)(o, *self.model, *self.args, _c(z), z_out, actions)
        return actions, z_out
