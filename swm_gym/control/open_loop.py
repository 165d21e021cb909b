"""The open-loop (OL) inclination law (eqs. 10-14): the exact-inverse variant and the paper's
fitted Fourier-series closed form.

- :class:`OpenLoop`: at every period, the feed-forward torque (context.feedforward_torque) for
  the current switching row (torque actions; the env's allocation is the inverse model 12b).
- :class:`OpenLoopFourier`: u = sat[u_gamma (1 + u_ab)] (eq. 10) with u_ab from the fitted
  Fourier law (eq. 14) at the target's ZYZ angles; current actions. Coefficients are package
  data (``swm_gym/data/ol_fourier.json``, scripts/fit_inclination_law.py).

Both are stateless: their state is the empty tuple. ``backend="compiled"`` (default) runs the
act in one compiled call (control.open_loop_nb); ``backend="numpy"`` is the reference.
"""

from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

from swm_gym.control.context import (
    ControllerContext,
    check_backend,
    feedforward_torque,
    nominal_torque_matrix,
    require_modes,
    to_action,
    torque_for_moments,
    unpack_obs,
)
from swm_gym.control.open_loop_nb import FourierKernel, OpenLoopKernel
from swm_gym.physics import switching
from swm_gym.physics.geometry import xyz_to_zyz
from swm_gym.physics.lagrangian import generalized_force
from swm_gym.physics.torque import forward_torque

__all__ = ["FourierLaw", "OpenLoop", "OpenLoopFourier", "load_fourier_law", "push_pull_inclination"]


class _Stateless:
    """State handling of a controller without memory (state = ())."""

    def init_state(self, num_envs: int) -> tuple:
        return ()

    def restart(self, state: tuple, idx: np.ndarray) -> tuple:
        return state

    def with_context(self, ctx: ControllerContext):
        """The same controller with another context (e.g. the drive's spin command now)."""
        return dataclasses.replace(self, ctx=ctx)  # type: ignore[type-var]


@dataclass(frozen=True)
class OpenLoop(_Stateless):
    """OL controller, exact-inverse variant: the feed-forward torque at every period, for the
    current switching row (torque actions; the env's allocation is the inverse model 12b)."""

    ctx: ControllerContext
    name: str = "ol"
    backend: str = "compiled"
    num_threads: int | str | None = None
    _kernel: Any = dataclasses.field(default=None, init=False, repr=False, compare=False)
    env_overrides: ClassVar[dict] = {"action_mode": "torque"}

    def __post_init__(self) -> None:
        require_modes(self.ctx, "torque", None)
        if check_backend(self.backend) == "compiled":
            object.__setattr__(self, "_kernel", OpenLoopKernel(self.ctx, self.num_threads))

    def act(self, obs: np.ndarray, state: tuple) -> tuple[np.ndarray, tuple]:
        if self._kernel is not None:
            return self._kernel.act(obs), state
        o = unpack_obs(obs, self.ctx.observation_mode)
        return to_action(self.ctx, feedforward_torque(self.ctx, o.target, o.gamma, o.theta)), state


def push_pull_inclination(ctx: ControllerContext, target: np.ndarray) -> np.ndarray:
    """The paper's OL inclination currents u_ab,j (B, 5) of eq. 10 for XYZ targets (B, 2).

    Computed as the paper does, at gamma = 0 (the rotor in the detent of row 1, |u_m| = 1): the
    torque the row's currents exert at the target pose is cancelled (T_Z = 0) by eq. 10's
    push-pull increments u_gamma,j u_ab,j (pairs 6-10 the opposite of 1-5), the minimum-norm
    solution of the 3 x 5 system (12b).
    """
    g = ctx.params.geometry
    sym = ctx.sym
    rows = switching.switching_rows(g)
    u_g = ctx.params.coils.u_spin * rows[0]
    gamma0 = switching.row_detent_angles(g)[0]
    B = target.shape[0]
    ang = np.stack([target[:, 0], target[:, 1], np.full(B, gamma0)], axis=1)
    K = nominal_torque_matrix(ctx, ang)
    Q = generalized_force(ang, forward_torque(K, np.broadcast_to(u_g, (B, g.m_s))))
    T_d = torque_for_moments(-Q[:, :2], target[:, 0])
    ind = sym.independent
    E = np.zeros((ind, g.m_s))
    E[np.arange(ind), np.arange(ind)] = 1.0
    E[np.arange(ind), ind + np.arange(ind)] = -1.0
    A = K * u_g[None, None, :]  # (B, 3, m_s): d T / d u_ab of u = u_g (1 + u_ab)
    A5 = A @ E.T  # (B, 3, 5)
    y = np.linalg.solve(A5 @ np.swapaxes(A5, 1, 2), T_d[..., None])[..., 0]
    return np.einsum("bji,bj->bi", A5, y)


@dataclass(frozen=True)
class FourierLaw:
    """Eq. 14: u_ab,j = f_j1(alpha_bar) f_j2(beta_bar), per independent pair j, with
    f_j1 = sum_{i=1,2} a_ji cos(i a) + b_ji sin(i a) and
    f_j2 = c_j0 + sum_{i=1..3} d_ji cos(i b) + e_ji sin(i b) (ZYZ angles, eq. 13)."""

    a: np.ndarray  # (5, 2)
    b: np.ndarray  # (5, 2)
    c0: np.ndarray  # (5,)
    d: np.ndarray  # (5, 3)
    e: np.ndarray  # (5, 3)
    beta_max_deg: float

    def __call__(self, alpha_bar: np.ndarray, beta_bar: np.ndarray) -> np.ndarray:
        ab = np.asarray(alpha_bar, dtype=float)[:, None, None]
        bb = np.asarray(beta_bar, dtype=float)[:, None, None]
        i2 = np.arange(1, 3)[None, None, :]
        i3 = np.arange(1, 4)[None, None, :]
        f1 = np.sum(self.a * np.cos(i2 * ab) + self.b * np.sin(i2 * ab), axis=-1)
        f2 = self.c0 + np.sum(self.d * np.cos(i3 * bb) + self.e * np.sin(i3 * bb), axis=-1)
        return f1 * f2

    def to_dict(self) -> dict:
        return {
            "a": self.a.tolist(),
            "b": self.b.tolist(),
            "c0": self.c0.tolist(),
            "d": self.d.tolist(),
            "e": self.e.tolist(),
            "beta_max_deg": self.beta_max_deg,
        }

    @classmethod
    def from_dict(cls, d: dict) -> FourierLaw:
        keys = {"a", "b", "c0", "d", "e", "beta_max_deg"}
        extra = set(d) - keys - {"comment", "command", "rms_fit_error", "preset"}
        if extra or not keys <= set(d):
            raise ValueError(f"Fourier law: expected keys {sorted(keys)}, got {sorted(d)}")
        arr = {k: np.asarray(d[k], dtype=float) for k in ("a", "b", "c0", "d", "e")}
        shapes = {"a": (5, 2), "b": (5, 2), "c0": (5,), "d": (5, 3), "e": (5, 3)}
        for k, s in shapes.items():
            if arr[k].shape != s or not np.all(np.isfinite(arr[k])):
                raise ValueError(f"Fourier law: {k} must be finite with shape {s}")
        return cls(beta_max_deg=float(d["beta_max_deg"]), **arr)


def load_fourier_law(path: str | Path | None = None) -> FourierLaw:
    """The shipped coefficients (swm_gym/data/ol_fourier.json, scripts/fit_inclination_law.py)
    or a file's."""
    if path is None:
        text = resources.files("swm_gym").joinpath("data/ol_fourier.json").read_text()
    else:
        text = Path(path).read_text()
    return FourierLaw.from_dict(json.loads(text))


@dataclass(frozen=True)
class OpenLoopFourier(_Stateless):
    """OL controller, the paper's closed form: u = sat[u_gamma (1 + u_ab)] (eq. 10) with
    u_ab from the fitted Fourier law (eq. 14) at the target's ZYZ angles; current actions."""

    ctx: ControllerContext
    law: FourierLaw = dataclasses.field(default_factory=lambda: load_fourier_law())
    name: str = "ol-fourier"
    backend: str = "compiled"
    num_threads: int | str | None = None
    _kernel: Any = dataclasses.field(default=None, init=False, repr=False, compare=False)
    env_overrides: ClassVar[dict] = {"action_mode": "current"}

    def __post_init__(self) -> None:
        require_modes(self.ctx, "current", None)
        if check_backend(self.backend) == "compiled":
            kernel = FourierKernel(self.ctx, self.law, self.num_threads)
            object.__setattr__(self, "_kernel", kernel)

    def act(self, obs: np.ndarray, state: tuple) -> tuple[np.ndarray, tuple]:
        if self._kernel is not None:
            return self._kernel.act(obs), state
        target = unpack_obs(obs, self.ctx.observation_mode).target
        zyz = xyz_to_zyz(np.concatenate([target, np.zeros((target.shape[0], 1))], axis=1))
        u_ab = self.law(zyz[:, 0], zyz[:, 1])
        return np.clip(u_ab / 2.0, -1.0, 1.0), state  # the env's current mode: u_ab,j = 2 a_j
