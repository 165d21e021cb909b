"""Controllers by name (the names ``swm-gym evaluate --policies`` accepts).

Each entry: a factory ``(ctx, name, **options) -> controller``, the env options the controller
needs (``action_mode``, ``observation_mode``; the harness applies them) and a one-line
description. Every factory takes the options ``backend`` ("compiled", the default, or "numpy",
the reference: control.*_nb) and ``num_threads`` (physics.binding). A new controller is one
entry here (and its module).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, NamedTuple

from swm_gym.control.adaptive import Adaptive
from swm_gym.control.context import ControllerContext
from swm_gym.control.feedback import PD, PID_GAINS, TUNED_GAINS
from swm_gym.control.jumps import JUMP_QZ, JUMP_RHO
from swm_gym.control.lqr import LQR
from swm_gym.control.mpc import MPC, rotor_kalman_time
from swm_gym.control.observer import KALMAN_CONSTANT_TIME
from swm_gym.control.open_loop import OpenLoop, OpenLoopFourier
from swm_gym.control.predictor import Predicted
from swm_gym.control.scheduled import ROBUST_W_DT, ROBUST_ZETA, ScheduledPID
from swm_gym.control.voltage import SpinDrive

__all__ = ["CONTROLLERS", "PREDICTIVE_OBSERVER_PARAMS", "ControllerSpec", "make_controller"]


class ControllerSpec(NamedTuple):
    factory: Callable[..., Any]
    env_overrides: dict
    description: str
    # solves an optimization per act (the MPCs): its cost target is 5x the env step, not 1x
    # (experiments.bench)
    optimizing: bool = False


_FULL = {"action_mode": "torque", "observation_mode": "full"}
_ORIENT = {"action_mode": "torque", "observation_mode": "orientation"}


# The predictive PIDs on an observer (pid-observer, pid-eso, pid-eso-observer,
# pid-scheduled-observer) predict with RK4 substeps of <= 2x the preset's substep: 2 per 1 ms
# period instead of the plant's 4, which keeps their act within the env step's cost at a
# change of the prediction far below the observer's own error (docs/controllers.md, "The
# observer's prediction"). A user's ``observer_params`` override it key by key.
PREDICTIVE_OBSERVER_PARAMS: dict[str, Any] = {"substep_scale": 2.0}


def _predictive_observer(observer_params: dict | None) -> dict:
    return {**PREDICTIVE_OBSERVER_PARAMS, **(observer_params or {})}


def _pd(**kw: Any) -> Callable[..., PD]:
    return lambda ctx, name, **opt: PD(ctx, name=name, **kw, **opt)


def _pid_observed(**kw: Any) -> Callable[..., PD]:
    gains: dict[str, Any] = {**PID_GAINS, **kw}

    def make(ctx: ControllerContext, name: str, observer_params: dict | None = None, **opt: Any):
        op = _predictive_observer(observer_params)
        return PD(ctx, name=name, observer_params=op, predictive=True, **gains, **opt)

    return make


def _scheduled_observed(
    ctx: ControllerContext, name: str, observer_params: dict | None = None, **opt: Any
) -> ScheduledPID:
    op = _predictive_observer(observer_params)
    return ScheduledPID(ctx, name, observer=True, observer_params=op, **opt)


ROBUST = {"w_dt": ROBUST_W_DT, "zeta": ROBUST_ZETA}


def _kalman(mode: str, **design: Any) -> Callable[..., ScheduledPID]:
    def make(ctx: ControllerContext, name: str, observer_params: dict | None = None, **opt: Any):
        op = _predictive_observer({"kalman": True, **design, **(observer_params or {})})
        kw = {"eso": True, "ripple": True, "estimated_error": True, **ROBUST, **opt}
        return ScheduledPID(
            ctx, name, observer=True, observation_mode=mode, observer_params=op, **kw
        )

    return make


def _predicted(ctx: ControllerContext, name: str, inner: str = "pid-scheduled", **opt: Any):
    spec = CONTROLLERS.get(inner)
    if spec is None or spec.env_overrides != _FULL:
        raise ValueError(f"inner: {inner!r} is not a full-state torque-mode controller")
    return Predicted(ctx, make_controller, name, inner, **opt)


def _adaptive(
    ctx: ControllerContext,
    name: str,
    base: str,
    inner: str | None = None,
    inner_options: dict | None = None,
    **opt: Any,
):
    """The adaptive bank on ``inner`` (default ``base``, or its ``-predicted`` form where the
    context declares latency: the predictor is built on the same scaled model). The MPC
    members' Kalman design time is the rotor's (mpc.rotor_kalman_time) unless
    ``inner_options`` are given."""
    if inner is None:
        latency = ctx.actuation_delay > 0 or ctx.sensing_delay > 0
        inner = _LATENCY_FORM.get(base, base) if latency else base
    spec = CONTROLLERS.get(inner)
    if spec is None or spec.env_overrides["action_mode"] != "torque":
        raise ValueError(f"inner: {inner!r} is not a torque-mode controller of the registry")
    if spec.env_overrides["observation_mode"] != ctx.observation_mode:
        raise ValueError(f"inner: {inner!r} needs observation_mode="
                         f"{spec.env_overrides['observation_mode']!r}, the env has "
                         f"{ctx.observation_mode!r}")  # fmt: skip
    if inner_options is None and inner in (*_LATENCY_FORM, *_LATENCY_FORM.values()):
        design = {"observer_params": {"kalman_time": rotor_kalman_time(ctx)}}
        # a predictor member's own observer keeps its design; its inner MPC gets the rotor's
        predicted = inner in _LATENCY_FORM.values()
        inner_options = {"inner_options": design} if predicted else design
    return Adaptive(ctx, make_controller, name, inner, inner_options=inner_options, **opt)


# the member an adaptive bank uses where the task declares latency (the predictor in front of
# the MPC)
_LATENCY_FORM = {"mpc": "mpc-predicted", "mpc-observer": "mpc-predicted-observer"}


def _mpc_jump(mode: str):
    def make(ctx: ControllerContext, name: str, **opt: Any) -> MPC:
        return MPC(
            ctx,
            name,
            observation_mode=mode,
            **{"jumps": True, "qz": JUMP_QZ, "rho": JUMP_RHO, **opt},
        )

    return make


CONTROLLERS: dict[str, ControllerSpec] = {
    "ol": ControllerSpec(
        lambda ctx, name, **opt: OpenLoop(ctx, name, **opt),
        OpenLoop.env_overrides,
        "open loop, exact inverse torque model at the target pose (eqs. 10-12)",
    ),
    "ol-fourier": ControllerSpec(
        lambda ctx, name, **opt: OpenLoopFourier(ctx, name=name, **opt),
        OpenLoopFourier.env_overrides,
        "open loop, the paper's fitted Fourier-series law (eqs. 13-14)",
    ),
    "pd": ControllerSpec(_pd(), _FULL, "OL + PD with the paper's gains Kp = 23, Kd = 1 (eq. 15)"),
    "pd-observer": ControllerSpec(
        _pd(observer=True),
        _ORIENT,
        "OL + PD (paper's gains) on the high-gain observer's rates (eqs. 17-20)",
    ),
    "pd-tuned": ControllerSpec(
        _pd(**TUNED_GAINS), _FULL, "OL + PD with tuned gains Kp = 1.44e6, Kd = 1680"
    ),
    "pd-tuned-observer": ControllerSpec(
        _pd(observer=True, **TUNED_GAINS),
        _ORIENT,
        "OL + tuned PD on the high-gain observer's rates",
    ),
    "pid": ControllerSpec(
        _pd(predictive=True, **PID_GAINS), _FULL, "tuned PID, predictive torque (beyond the paper)"
    ),
    "pid-observer": ControllerSpec(
        _pid_observed(observer=True),
        _ORIENT,
        "tuned PID, predictive torque, on the high-gain observer (orientation only)",
    ),
    "pd-torque-level": ControllerSpec(
        lambda ctx, name, **opt: PD(
            ctx, kp=23.0 / ctx.params.rotor.I_t, kd=1.0 / ctx.params.rotor.I_t, name=name, **opt
        ),
        _FULL,
        "OL + PD with the paper's gains read at torque level (23 N m/rad, 1 N m s/rad; needs "
        "a control period <= 50 us: Table 8's readings)",
    ),
    "pd-torque-level-observer": ControllerSpec(
        lambda ctx, name, **opt: PD(
            ctx,
            kp=23.0 / ctx.params.rotor.I_t,
            kd=1.0 / ctx.params.rotor.I_t,
            observer=True,
            name=name,
            **opt,
        ),
        _ORIENT,
        "the torque-level PD on the paper's high-gain observer",
    ),
    "lqr": ControllerSpec(
        lambda ctx, name, **opt: LQR(ctx, name, **opt),
        _FULL,
        "LQI from the linearization (gyroscopic coupling, actuation lag; python-control), "
        "predictive torque, shaped reference",
    ),
    "pd-eso": ControllerSpec(
        _pd(eso=True),
        _FULL,
        "OL + PD (paper's gains) cancelling an extended-state observer's disturbance estimate",
    ),
    "pd-eso-observer": ControllerSpec(
        _pd(observer=True, eso=True),
        _ORIENT,
        "OL + PD (paper's gains) on an extended-state observer: rates and disturbance",
    ),
    "pid-eso": ControllerSpec(
        _pid_observed(eso=True),
        _FULL,
        "tuned PID, predictive torque, cancelling the extended-state observer's disturbance",
    ),
    "pid-eso-observer": ControllerSpec(
        _pid_observed(observer=True, eso=True),
        _ORIENT,
        "tuned PID on the extended-state observer (orientation only)",
    ),
    "pid-scheduled": ControllerSpec(
        lambda ctx, name, **opt: ScheduledPID(ctx, name, **opt),
        _FULL,
        "predictive PID, gains scheduled from the model and options, shaped reference, anti-windup",
    ),
    "pid-scheduled-observer": ControllerSpec(
        _scheduled_observed,
        _ORIENT,
        "pid-scheduled on the high-gain observer (orientation only)",
    ),
    "pid-kalman": ControllerSpec(
        _kalman("full"),
        _FULL,
        "pid-scheduled on a Kalman extended-state observer of the measured angles (angles, "
        "rates, disturbance cancelled) with the period-matched torque (ripple cancellation)",
    ),
    "pid-kalman-observer": ControllerSpec(
        _kalman("orientation"),
        _ORIENT,
        "pid-kalman on orientation-only observations",
    ),
    "pid-kalman-observer-constant": ControllerSpec(
        _kalman("orientation", kalman_time=KALMAN_CONSTANT_TIME),
        _ORIENT,
        "pid-kalman-observer with the observer designed for a constant torque (the paper's "
        "Table 8 case): a slower, less noisy disturbance estimate",
    ),
    "pid-predicted": ControllerSpec(
        lambda ctx, name, **opt: _predicted(ctx, name, **opt),
        _FULL,
        "a delay predictor (Kalman observer, the model over the declared latency) in front of "
        "pid-scheduled (or any full-state controller: inner=NAME)",
    ),
    "pid-predicted-observer": ControllerSpec(
        lambda ctx, name, **opt: _predicted(ctx, name, **opt),
        _ORIENT,
        "pid-predicted on orientation-only observations",
    ),
    "mpc": ControllerSpec(
        lambda ctx, name, **opt: MPC(ctx, name, observation_mode="full", **opt),
        _FULL,
        "constrained offset-free MPC (Kalman ESO, integral, torque box; DAQP where the box "
        "binds) with the period-matched torque",
        optimizing=True,
    ),
    "mpc-observer": ControllerSpec(
        lambda ctx, name, **opt: MPC(ctx, name, observation_mode="orientation", **opt),
        _ORIENT,
        "mpc on orientation-only observations",
        optimizing=True,
    ),
    "mpc-predicted": ControllerSpec(
        lambda ctx, name, **opt: _predicted(ctx, name, **{"inner": "mpc", **opt}),
        _FULL,
        "the delay predictor in front of mpc",
        optimizing=True,
    ),
    "mpc-predicted-observer": ControllerSpec(
        lambda ctx, name, **opt: _predicted(ctx, name, **{"inner": "mpc", **opt}),
        _ORIENT,
        "mpc-predicted on orientation-only observations",
        optimizing=True,
    ),
    "mpc-jump": ControllerSpec(
        _mpc_jump("full"),
        _FULL,
        "mpc with the jump-aware estimate: a bank of Kalman ESO designs, the slowest that the "
        "innovations allow, and a likelihood-ratio test for torque jumps",
        optimizing=True,
    ),
    "mpc-jump-observer": ControllerSpec(
        _mpc_jump("orientation"),
        _ORIENT,
        "mpc-jump on orientation-only observations",
        optimizing=True,
    ),
    "mpc-adaptive": ControllerSpec(
        lambda ctx, name, **opt: _adaptive(ctx, name, "mpc", **opt),
        _FULL,
        "an online estimate of the plant gain (Kalman, during moves) and a bank of mpc designs "
        "for it (mpc-predicted where the task declares latency)",
        optimizing=True,
    ),
    "mpc-adaptive-observer": ControllerSpec(
        lambda ctx, name, **opt: _adaptive(ctx, name, "mpc-observer", **opt),
        _ORIENT,
        "mpc-adaptive on orientation-only observations",
        optimizing=True,
    ),
    "spin-drive-voltage": ControllerSpec(
        lambda ctx, name, **opt: SpinDrive(ctx, name, **opt),
        SpinDrive.env_overrides,
        "voltage mode: digital PI current loop on the spin currents, no inclination",
    ),
}


def make_controller(
    name: str,
    ctx: ControllerContext,
    backend: str = "compiled",
    num_threads: int | str | None = None,
    **options: Any,
) -> Any:
    """A controller by name (see :data:`CONTROLLERS`); ``backend`` "compiled" (default) or
    "numpy" (the reference), ``num_threads`` the compiled build's threading (physics.binding);
    ``options`` go to its factory (e.g. ``observer_params={"substep_scale": 1.0}`` for a
    controller with an observer).

    Examples:
        >>> import gymnasium as gym
        >>> import swm_gym
        >>> from swm_gym.control.context import context_from_env
        >>> env = gym.make("SWM-v1")
        >>> ctrl = make_controller("pid-scheduled", context_from_env(env))
        >>> obs, _ = env.reset(seed=0)
        >>> state = ctrl.init_state(1)  # one env
        >>> action, state = ctrl.act(obs[None], state)
        >>> action.shape
        (1, 2)
    """
    if name not in CONTROLLERS:
        raise ValueError(f"unknown controller {name!r}; known: {', '.join(CONTROLLERS)}")
    return CONTROLLERS[name].factory(ctx, name, backend=backend, num_threads=num_threads, **options)
