"""``swm-gym bench``: the env, the controllers and the harness as ratios measured in one run.

Writes ``DIR/bench.json`` (docs/speed.md reads it):

- ``single_ratio_to_pendulum``: SWM-v0 against Pendulum-v1, both through ``gymnasium.make``
  with its default wrappers, random actions, timed alternately (target >= 0.85);
- ``single_ratio_ceiling_kernel_only``: the compiled kernel's calls alone against Pendulum-v1,
  the most the line above can reach at this fidelity;
- ``vector_ratio_to_anchor``: the native vector env (random torque actions, autoresets) against
  the limit anchor (experiments.limit_anchor: the env step's physics and nothing else) at
  N = 16 and N = 1024, both under the threading policy (targets >= 0.8 and >= 1.0);
- ``threading``: the policy ("auto") against serial and threaded at N = 64 and 1024;
- ``fidelity_fast``: ``fidelity="fast"`` (half the RK4 substeps) against the default;
- ``controllers``: every classical controller's act against the env step at N = 16, 64 and
  1024 (experiments.bench_controllers; targets at N = 64: <= 1 for a controller that does not
  optimize, <= 5 for an optimizing MPC, registry.ControllerSpec.optimizing; ``over_target``
  names those above theirs), and ``evaluate --policies pid`` against ``spin-only`` on the same
  episodes (target <= 1.5);
- ``variants_vector_64``: the plant / driver options against the default (N = 64);
- ``breakdown``: where a single-env step spends its time.

Best of ``repeat`` timed runs each; the two sides of a ratio are timed alternately so that
both see the same machine load (this machine is shared: compare ratios, not rates).
"""

from __future__ import annotations

import json
import os
import platform
import time
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

import swm_gym  # noqa: F401  (registers the ids)
from swm_gym.files.atomic import write_text


def _best(fn, repeat: int) -> float:
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def _single_runner(env_id: str, steps: int):
    env = gym.make(env_id)
    env.reset(seed=0)
    shape = env.action_space.shape or ()
    acts = np.random.default_rng(0).uniform(-1, 1, (steps, *shape))
    acts = acts.astype(env.action_space.dtype)

    def run():
        for a in acts:
            _, _, te, tr, _ = env.step(a)
            if te or tr:
                env.reset()

    run()  # warm-up (numba compilation, caches)
    return run


def _single_rates(steps: int, repeat: int) -> tuple[float, float, float]:
    """SWM-v0, Pendulum-v1 and SWM-v0's compiled kernel alone (no Python shell, no wrappers:
    the ceiling of the env's rate at this fidelity), steps/s, timed alternately (so that all
    three see the same machine load), best of ``repeat`` each."""
    swm, pend = _single_runner("SWM-v0", steps), _single_runner("Pendulum-v1", steps)
    _, kernel_only = _kernel_only_runner(steps)
    t_swm = t_pend = t_k = float("inf")
    for _ in range(repeat):
        t_swm = min(t_swm, _best(swm, 1))
        t_pend = min(t_pend, _best(pend, 1))
        t_k = min(t_k, _best(kernel_only, 1))
    return steps / t_swm, steps / t_pend, steps / t_k


def _vector_runner(num_envs: int, steps: int, env_id: str = "SWM-v0", **kwargs):
    venv = gym.make_vec(env_id, num_envs=num_envs, **kwargs)
    venv.reset(seed=0)
    shape = venv.action_space.shape[1:]  # type: ignore[index]
    acts = np.random.default_rng(0).uniform(-1, 1, (steps, num_envs, *shape))

    def run():
        for a in acts:
            venv.step(a)

    run()  # warm-up (compilation, the threading policy's first probe)
    return run


def _vector_rate(num_envs: int, steps: int, repeat: int, env_id: str = "SWM-v0", **kwargs) -> float:
    return num_envs * steps / _best(_vector_runner(num_envs, steps, env_id, **kwargs), repeat)


def _anchor_runner(num_envs: int, steps: int, num_threads=None):
    from swm_gym.experiments.limit_anchor import LimitAnchor
    from swm_gym.physics.binding import ThreadPolicy
    from swm_gym.physics.params import default

    anchor = LimitAnchor(default(), num_envs)
    acts = np.random.default_rng(0).uniform(-1, 1, (steps, num_envs, 2))
    policy = ThreadPolicy(
        lambda a: anchor.step(a, False), lambda a: anchor.step(a, True), num_envs, num_threads
    )

    def run():
        for a in acts:
            policy(a)

    run()
    return run


def _ratio(a, b, repeat: int) -> tuple[float, float]:
    """Best times of the runners a and b, timed alternately."""
    ta = tb = float("inf")
    for _ in range(repeat):
        ta = min(ta, _best(a, 1))
        tb = min(tb, _best(b, 1))
    return ta, tb


def _vector_vs_anchor(sizes, steps: int, repeat: int) -> dict:
    out = {}
    for n in sizes:
        k = max(10, steps // n)
        t_env, t_anchor = _ratio(_vector_runner(n, k), _anchor_runner(n, k), repeat)
        out[str(n)] = {
            "env_steps_per_s": n * k / t_env,
            "anchor_steps_per_s": n * k / t_anchor,
            "ratio": t_anchor / t_env,
        }
    return out


def _threading(sizes, steps: int, repeat: int) -> dict:
    out = {}
    for n in sizes:
        k = max(10, steps // n)
        runs = {m: _vector_runner(n, k, num_threads=m) for m in ("auto", 1, 2)}
        best = dict.fromkeys(runs, float("inf"))
        for _ in range(repeat):
            for m, r in runs.items():
                best[m] = min(best[m], _best(r, 1))
        out[str(n)] = {
            "auto_steps_per_s": n * k / best["auto"],
            "serial_steps_per_s": n * k / best[1],
            "threaded_steps_per_s": n * k / best[2],
            "auto_over_serial": best[1] / best["auto"],
            "auto_over_threaded": best[2] / best["auto"],
        }
    return out


def _fidelity(steps: int, repeat: int) -> dict:
    out = {}
    for n in (1, 64):
        k = max(10, steps // n)
        t_fast, t_def = _ratio(_vector_runner(n, k, fidelity="fast"), _vector_runner(n, k), repeat)
        out[str(n)] = {"speedup": t_def / t_fast}
    return out


def _kernel_only_runner(steps: int):
    """(the env, a run of ``steps`` calls of its compiled task kernel alone: the env's own
    entry and arguments, random actions, no shell, no wrappers, no resets)."""
    env = gym.make("SWM-v0")
    env.reset(seed=0)
    t = env.unwrapped._task  # type: ignore[attr-defined]  # the bench times the kernel call alone: it reaches inside
    kernel = t._kernel  # the env's own call: the compiled entry, bound to its arrays
    acts = np.random.default_rng(1).uniform(-1, 1, (steps, 2))

    def kernel_only():
        for a in acts:
            t.state.k[0] = 0
            t.actions[0] = a
            kernel()

    kernel_only()  # warm-up
    return env, kernel_only


def _kernel_share(steps: int, repeat: int) -> dict[str, float]:
    """Microseconds per single-env step: whole step vs the compiled task kernel alone."""
    env, kernel_only = _kernel_only_runner(steps)
    t = env.unwrapped._task
    acts = np.random.default_rng(1).uniform(-1, 1, (steps, 2))

    def whole():
        for a in acts:
            env.step(a)
            if t.state.k[0] >= 1990:
                env.reset()

    whole()
    k_us = _best(kernel_only, repeat) / steps * 1e6
    w_us = _best(whole, repeat) / steps * 1e6
    return {
        "single_step_us": w_us,
        "task_kernel_us": k_us,
        "python_and_wrappers_us": w_us - k_us,
        "substeps_per_period": int(t.consts.n_sub),
    }


# plant and driver options timed against the default on the vector env (N = 64, random
# torque actions: most allocations saturate), as ratios of one run (docs/speed.md)
VARIANTS: dict[str, tuple[str, dict[str, Any]]] = {
    "default (exact allocator)": ("SWM-v0", {}),
    "allocator='redistribute'": ("SWM-v0", {"allocator": "redistribute"}),
    "coil_dynamics=True": ("SWM-v0", {"coil_dynamics": True}),
    "latency 1.5 + 1, encoder": (
        "SWM-v0",
        {"actuation_delay": 1.5, "sensing_delay": 1, "encoder_resolution_deg": 0.01},
    ),
    "SWMPhysical-v0": ("SWMPhysical-v0", {}),
}


def _variants(steps: int, repeat: int) -> dict[str, dict[str, float]]:
    rates = {k: _vector_rate(64, steps, repeat, eid, **kw) for k, (eid, kw) in VARIANTS.items()}
    base = rates["default (exact allocator)"]
    return {k: {"steps_per_s": v, "ratio_to_default": v / base} for k, v in rates.items()}


COST_N = 64  # the batch of the controllers' cost targets
COST_TARGET = {False: 1.0, True: 5.0}  # act / env step: controllers that do not / do optimize


def _cost_targets(costs: dict) -> dict[bool, float]:
    """The worst act / env-step ratio at N = COST_N of the controllers that do not optimize
    (False) and of the optimizing MPCs (True)."""
    from swm_gym.control.registry import CONTROLLERS

    worst: dict[bool, float] = {}
    for name, per in costs.items():
        kind = CONTROLLERS[name].optimizing
        worst[kind] = max(worst.get(kind, 0.0), per[COST_N]["ratio"])
    return worst


def _over_target(costs: dict) -> dict[str, list]:
    """{name: [ratio at N = COST_N, target]} of the controllers above their cost target."""
    from swm_gym.control.registry import CONTROLLERS

    out = {}
    for name, per in costs.items():
        target = COST_TARGET[CONTROLLERS[name].optimizing]
        if per[COST_N]["ratio"] > target:
            out[name] = [per[COST_N]["ratio"], target]
    return out


def run_bench(out: Path, steps: int = 5000, repeat: int = 7, controllers: bool = True) -> dict:
    res: dict = {
        "machine": platform.machine(),
        "cpus": os.cpu_count(),
        "python": platform.python_version(),
        "numpy": np.__version__,
        "command": f"swm-gym bench --out {out}",
    }
    swm, pend, kernel = _single_rates(steps, repeat)
    res["swm_single_steps_per_s"], res["pendulum_single_steps_per_s"] = swm, pend
    res["single_ratio_to_pendulum"] = swm / pend
    # a ceiling below a target means no work on the shell can meet it: only a cheaper kernel
    res["single_ratio_ceiling_kernel_only"] = kernel / pend
    res["vector_ratio_to_anchor"] = _vector_vs_anchor((16, 1024), 4 * steps, repeat)
    res["threading"] = _threading((64, 1024), 4 * steps, max(3, repeat // 2))
    res["fidelity_fast"] = _fidelity(steps, repeat)
    res["breakdown"] = _kernel_share(steps, repeat)
    res["variants_vector_64"] = _variants(max(20, steps // 64), repeat)
    if controllers:
        from swm_gym.experiments.bench_controllers import controller_costs, evaluate_ratio

        res["controllers"] = controller_costs(sizes=(16, COST_N, 1024), repeat=max(3, repeat // 2))
        res["evaluate_pid_over_spin_only"] = evaluate_ratio()
    worst = _cost_targets(res["controllers"]["controllers"]) if controllers else {}
    va = res["vector_ratio_to_anchor"]
    res["targets"] = {
        "single_ratio_to_pendulum": [res["single_ratio_to_pendulum"], ">= 0.85"],
        # the kernel alone against Pendulum-v1: the ceiling of the line above
        "single_ratio_ceiling_kernel_only": [res["single_ratio_ceiling_kernel_only"], ">= 0.85"],
        "vector_16_ratio_to_anchor": [va["16"]["ratio"], ">= 0.8"],
        "vector_1024_ratio_to_anchor": [va["1024"]["ratio"], ">= 1.0"],
        "threading_auto_over_serial_min": [
            min(v["auto_over_serial"] for v in res["threading"].values()),
            ">= 1.0 (within the noise)",
        ],
        "worst_controller_act_over_env_step_64": [worst.get(False), f"<= {COST_TARGET[False]}"],
        "worst_optimizing_mpc_act_over_env_step_64": [worst.get(True), f"<= {COST_TARGET[True]}"],
        "evaluate_pid_over_spin_only": [
            res.get("evaluate_pid_over_spin_only", {}).get("ratio"),
            "<= 1.5",
        ],
    }
    if controllers:
        res["controllers"]["over_target"] = _over_target(res["controllers"]["controllers"])
    out.mkdir(parents=True, exist_ok=True)
    write_text(out / "bench.json", json.dumps(res, indent=1))
    return res
