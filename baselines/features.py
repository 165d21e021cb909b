"""The learner's observation options: what an agent sees beside the env's observation.

A feature is declared here once (:data:`FEATURES`: its entries, scale and meaning; docs/rl.md,
"Learner observation options", is the table) and computed by :class:`Features` from the env's
raw observation, the controller context and the preprocessing's own memory, so training (the
SB3 wrapper) and evaluation (:class:`swm_baselines.agents.RLPolicy`) compute it identically.
Each is scaled to O(1) at the task's typical magnitudes, since the policy's input is not
normalized online.

- ``feedforward``: the model feed-forward, the open-loop controller ``ol``'s action (the exact
  inverse torque model holding the target at this spin angle, eqs. 10-12), in action units.
  Holding a tilt takes 0.9 N m median, 2.7 N m p99 per axis at 5 deg: a from-scratch policy
  otherwise has to learn this map of the spin angle and the target.
- ``prev_action``: the action the env received last step (after the residual's sum and the
  clip), in action units; zeros at an episode's start.
- ``error_integral``: the leaky integral of the tilt error (the observed error entries), I <-
  exp(-dt / tau) I + dt e, shown as I / tau (the error's exponentially weighted mean) over
  ERROR_SCALE [rad]; ``integral_tau`` [s] sets its memory.
- ``operating_point``: the commanded spin rate over SPIN_SCALE and the control period over
  PERIOD_SCALE (constant in an episode: a mixture's parts differ in them).
- ``base_action`` (residual agents): the base controller's action at this observation.
- ``base_integrator`` (residual agents whose base has an integral): the base's error integral
  [rad s] over INTEGRAL_SCALE.

The switching phase is in every observation already (``sin_field``, ``cos_field``) and needs
no option.
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple

import numpy as np

from swm_gym.envs.layout import layout

__all__ = [
    "ERROR_SCALE",
    "FEATURES",
    "INTEGRAL_SCALE",
    "PERIOD_SCALE",
    "SPIN_SCALE",
    "Features",
    "MemoryState",
    "check_features",
    "features_dim",
    "features_table",
    "find_integral",
]

ERROR_SCALE = 0.01  # [rad]: the error integral's mean shown in units of 0.57 deg
INTEGRAL_SCALE = 0.01  # [rad s]: the base controller's integral (pid's limit: 0.05)
SPIN_SCALE = 20.0  # [rad/s]: 187.5 rpm is 19.6 rad/s (the mixture spans 9.8-39)
PERIOD_SCALE = 1e-3  # [s]

# name: (entries as a function of the action size, residual agents only, meaning)
FEATURES: dict[str, tuple[str, bool, str]] = {
    "feedforward": ("n_act", False, "the model feed-forward: `ol`'s action (eqs. 10-12)"),
    "prev_action": ("n_act", False, "the env's previous action (after the residual's sum)"),
    "error_integral": (
        "2",
        False,
        "the tilt error's leaky integral over `integral_tau`, as its mean / 0.01 rad",
    ),
    "operating_point": ("2", False, "spin command / 20 rad/s and control period / 1 ms"),
    "base_action": ("n_act", True, "the residual base controller's action"),
    "base_integrator": ("2", True, "the base controller's error integral / 0.01 rad s"),
}


def check_features(names: Any, kind: str, residual: bool) -> tuple[str, ...]:
    """The feature names as a tuple, checked: known, unique, the residual ones only for a
    residual agent (``residual``: agent ``kind`` is one). Clear ValueErrors otherwise."""
    if names is None:
        return ()
    if not isinstance(names, list | tuple) or not all(isinstance(n, str) for n in names):
        raise ValueError(f"features: must be a list of feature names, got {names!r}")
    unknown = [n for n in names if n not in FEATURES]
    if unknown:
        raise ValueError(f"features: unknown {unknown}; use some of {list(FEATURES)}")
    if len(set(names)) != len(names):
        raise ValueError(f"features: {list(names)} names one twice")
    residual_only = [n for n in names if FEATURES[n][1] and not residual]
    if residual_only:
        raise ValueError(f"features: {residual_only} need a residual agent (agent: {kind})")
    return tuple(names)


def features_dim(names: Any, n_act: int = 2) -> int:
    """The number of entries the features ``names`` add (``n_act`` actions)."""
    return sum(n_act if FEATURES[n][0] == "n_act" else 2 for n in (names or ()))


def features_table() -> str:
    """The Markdown table of the features (docs/rl.md, "Learner observation options")."""
    rows = ["| feature | entries | agents | what |", "|---|---|---|---|"]
    for name, (n, residual, what) in FEATURES.items():
        entries = "2 (one per action)" if n == "n_act" else n
        rows.append(f"| `{name}` | {entries} | {'residual' if residual else 'all'} | {what} |")
    return "\n".join(rows)


def find_integral(state: Any) -> np.ndarray | None:
    """The (B, 2) ``integral`` field of a controller state (a NamedTuple tree), or None."""
    if not isinstance(state, tuple):
        return None
    names = getattr(state, "_fields", (None,) * len(state))  # a plain tuple has no names
    for name, value in zip(names, state, strict=True):
        if name == "integral" and isinstance(value, np.ndarray) and value.ndim == 2:
            return value
        found = find_integral(value)
        if found is not None:
            return found
    return None


class MemoryState(NamedTuple):
    """The features' memory for a batch."""

    prev_action: np.ndarray  # (B, n_act) the env's last action
    integral: np.ndarray  # (B, 2) the leaky error integral [rad s]
    started: np.ndarray  # (B,) bool: the episode has had an action (prev_action is one)


class Features:
    """The declared features of one agent (module doc), batched and immutable: the memory is
    passed in and returned (:class:`MemoryState`)."""

    def __init__(
        self,
        names: tuple[str, ...],
        ctx: Any,
        n_act: int,
        integral_tau: float = 0.05,
        base: Any = None,
    ):
        if not (isinstance(integral_tau, int | float) and 0 < integral_tau < math.inf):
            raise ValueError(f"integral_tau: must be a number > 0 [s], got {integral_tau!r}")
        self.names = tuple(names)
        self.n_act = int(n_act)
        self.dt = float(ctx.dt)
        self.tau = float(integral_tau)
        self.leak = math.exp(-self.dt / self.tau)
        lay = layout(ctx.observation_mode)
        names_in = lay.names
        err = (
            ("alpha_error", "beta_error")
            if "alpha_error" in names_in
            else ("alpha_meas_error", "beta_meas_error")
        )
        self.err_idx = [names_in.index(n) for n in err]
        self.op = np.array([ctx.spin_rate / SPIN_SCALE, ctx.dt / PERIOD_SCALE])
        self.ff = None
        if "feedforward" in self.names:
            from swm_gym.control.registry import make_controller

            self.ff = make_controller("ol", ctx)
        self.base = base
        if "base_integrator" in self.names:
            if base is None or find_integral(base.init_state(1)) is None:
                raise ValueError(
                    "features: base_integrator needs a residual base controller with an "
                    "integral (pid, pid-scheduled ...)"
                )

    @property
    def dim(self) -> int:
        """The number of feature entries."""
        return features_dim(self.names, self.n_act)

    def init_state(self, num_envs: int) -> MemoryState:
        n = num_envs
        return MemoryState(np.zeros((n, self.n_act)), np.zeros((n, 2)), np.zeros(n, dtype=bool))

    def restart(self, mem: MemoryState, idx: np.ndarray) -> MemoryState:
        pa, it, st = mem.prev_action.copy(), mem.integral.copy(), mem.started.copy()
        pa[idx] = 0.0
        it[idx] = 0.0
        st[idx] = False
        return MemoryState(pa, it, st)

    def observe(self, raw: np.ndarray, mem: MemoryState) -> MemoryState:
        """The memory after observation raw (B, d): the error integral includes it."""
        if "error_integral" not in self.names:
            return mem
        e = raw[:, self.err_idx]
        return mem._replace(integral=self.leak * mem.integral + self.dt * e)

    def acted(self, action: np.ndarray, mem: MemoryState) -> MemoryState:
        """The memory after the env's action (B, n_act)."""
        a = np.asarray(action, dtype=np.float64).copy()
        return mem._replace(prev_action=a, started=np.ones(a.shape[0], dtype=bool))

    def compute(
        self, raw: np.ndarray, mem: MemoryState, base_state: Any = None, base_a: Any = None
    ) -> np.ndarray:
        """The features (B, dim) at observation raw (B, d) with memory ``mem`` (after
        :meth:`observe`), the residual base's state before it acts on raw and, for
        ``base_action``, the action it gives there (``base_a``)."""
        B = raw.shape[0]
        cols: list[np.ndarray] = []
        for n in self.names:
            if n == "feedforward":
                assert self.ff is not None
                cols.append(np.asarray(self.ff.act(raw, ())[0], dtype=np.float64))
            elif n == "prev_action":
                cols.append(mem.prev_action)
            elif n == "error_integral":
                cols.append(mem.integral / (self.tau * ERROR_SCALE))
            elif n == "operating_point":
                cols.append(np.broadcast_to(self.op, (B, 2)))
            elif n == "base_action":
                assert base_a is not None, "base_action: pass the base's action"
                cols.append(np.asarray(base_a, dtype=np.float64))
            elif n == "base_integrator":
                integral = find_integral(base_state)
                assert integral is not None
                cols.append(integral / INTEGRAL_SCALE)
        if not cols:
            return np.zeros((B, 0))
        return np.concatenate(cols, axis=1)
