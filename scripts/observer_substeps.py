"""What the predictive PIDs' observer prediction substeps cost and change (issue 14's evidence).

The high-gain and extended-state observers predict the next period with the nominal model
integrated by RK4. The env's substep rule gives 4 substeps per 1 ms; the four predictive PIDs
on an observer (``pid-observer``, ``pid-eso``, ``pid-eso-observer``,
``pid-scheduled-observer``) use substeps twice as long by default (2 per 1 ms:
``control.registry.PREDICTIVE_OBSERVER_PARAMS``). This script runs each of them with the env's
rule (``observer_params={"substep_scale": 1.0}``, their prediction before issue 14) and with
their default, and reports:

- the act's cost against the env step at N = 16 and N = 1024 (closed loop, as ``swm-gym
  bench`` measures it: experiments.bench_controllers);
- the RMS tilt error on the quick suite's scenarios (the same 16 seeded episodes for both
  variants, seeds from 2000000) and the paired difference;
- the prediction's own error: each prediction of a closed loop re-integrated with both
  substep counts against 64 substeps, next to what the observer corrects per period.

    python scripts/observer_substeps.py --out docs/observer_substeps.json
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import gymnasium as gym
import numpy as np

import swm_gym  # noqa: F401  (registers the ids)
from swm_gym.control.context import context_from_env
from swm_gym.control.registry import CONTROLLERS
from swm_gym.experiments.bench_controllers import _closed_loop
from swm_gym.experiments.harness import evaluate
from swm_gym.experiments.scenarios import env_kwargs
from swm_gym.experiments.suite import load_suite

NAMES = ("pid-observer", "pid-eso", "pid-eso-observer", "pid-scheduled-observer")
# the two predictions compared: the env's substep rule (before issue 14) and the default
ENV_RULE, DEFAULT = "env_substeps", "default"
VARIANTS = {ENV_RULE: {"substep_scale": 1.0}, DEFAULT: None}


def _make(name: str, ctx, params: dict | None, **opt):
    return CONTROLLERS[name].factory(ctx, name, observer_params=params, **opt)


def costs(name: str, sizes=(16, 1024), repeat: int = 5) -> dict:
    spec = CONTROLLERS[name]
    out = {}
    for N in sizes:
        row = {}
        for label, params in VARIANTS.items():
            env = gym.make_vec("SWM-v0", num_envs=N, **spec.env_overrides)
            obs, _ = env.reset(seed=0)
            pol = _make(name, context_from_env(env), params)
            t_act, t_env = _closed_loop(pol, env, obs, max(5, 4000 // N), repeat, 20)
            env.close()
            row[label] = t_act / t_env
        out[str(N)] = row
    return out


def errors(name: str, episodes: int = 16, seed: int = 2000000) -> dict:
    spec = CONTROLLERS[name]
    _, scenarios = load_suite("quick")
    out = {}
    for sc in scenarios:
        env = gym.make(sc.env_id, **{**env_kwargs(sc), **spec.env_overrides})
        ctx = context_from_env(env)
        env.close()
        a, b = _make(name, ctx, VARIANTS[ENV_RULE]), _make(name, ctx, VARIANTS[DEFAULT])
        a.name = f"{name} (env's substeps)"
        res = evaluate([a, b], sc, episodes, seed)
        ea = np.array([e["rms_error_deg"] for e in res["policies"][a.name]["episodes"]])
        eb = np.array([e["rms_error_deg"] for e in res["policies"][b.name]["episodes"]])
        d = eb - ea
        out[sc.name] = {
            "env_substeps_rms_error_deg": float(ea.mean()),
            "default_rms_error_deg": float(eb.mean()),
            "paired_difference_deg": float(d.mean()),
            "max_abs_episode_difference_deg": float(np.abs(d).max()),
        }
    return out


def prediction_error(name: str, periods: int = 400, num_envs: int = 8) -> dict:
    """How far the observer's one-period prediction moves with its substeps: a closed loop of
    ``name`` (numpy reference, default prediction) on SWM-v0 under its random torques records
    every prediction's inputs (estimate, commanded currents and torque, disturbance estimate);
    each is re-integrated with the env's substep count, the default's and 64 (the reference).
    Their largest deviations from the reference are set beside what the observer corrects each
    period (the estimate minus the prediction, RMS and max) and the rate estimate's RMS error
    against the true state (and the true rates' RMS). The second half of the run, tilt angles
    (alpha, beta) only."""
    spec = CONTROLLERS[name]
    env = gym.make_vec("SWM-v0", num_envs=num_envs, **spec.env_overrides)
    obs, _ = env.reset(seed=0)
    pol = _make(name, context_from_env(env), VARIANTS[DEFAULT], backend="numpy")
    ob = _observer_of(pol)
    calls: list[tuple] = []
    predict = ob.predict

    def recording(x1, x2, u, T, x3=None):
        calls.append((x1.copy(), x2.copy(), u.copy(), T.copy(), None if x3 is None else x3.copy()))
        return predict(x1, x2, u, T, x3)

    ob.predict = recording
    state = pol.init_state(num_envs)
    innov, est_err, rates = [], [], []
    for _ in range(periods):
        true = env.true_state()  # the instant the observation is of
        actions, state = pol.act(obs, state)
        st = state.observer if hasattr(state, "observer") else state.inner.observer
        est_err.append(st.x2[:, :2] - true.rates[:, :2])  # the estimate of that instant
        rates.append(true.rates[:, :2].copy())
        obs, *_ = env.step(actions)
    env.close()
    steady = slice(periods // 2, periods)
    env_rule = _observer_of(_make(name, pol.ctx, VARIANTS[ENV_RULE], backend="numpy")).n_sub
    variants = {ENV_RULE: env_rule, DEFAULT: ob.n_sub}
    dev = {k: [] for k in variants}
    for x1, x2, u, T, x3 in calls[steady]:
        ref = _predict_with(ob, 64, x1, x2, u, T, x3)
        for k, ns in variants.items():
            p1, p2 = _predict_with(ob, ns, x1, x2, u, T, x3)
            dev[k].append((np.abs(p1 - ref[0])[:, :2].max(), np.abs(p2 - ref[1])[:, :2].max()))
    for a, b in zip(calls[steady][1:], calls[steady][:-1], strict=False):
        p1, _ = predict(*b)
        innov.append(a[0][:, :2] - p1[:, :2])  # the estimate's correction, tilt
    out: dict = {"n_sub": variants}
    for k, d in dev.items():
        arr = np.array(d)
        out[f"{k}_angle_error_vs_64_rad"] = float(arr[:, 0].max())
        out[f"{k}_rate_error_vs_64_rad_s"] = float(arr[:, 1].max())
    corr, rate_err = np.array(innov), np.array(est_err[steady])
    out["correction_per_period_rms_rad"] = float(np.sqrt(np.mean(corr**2)))
    out["correction_per_period_max_rad"] = float(np.abs(corr).max())
    out["rate_estimate_error_rms_rad_s"] = float(np.sqrt(np.mean(rate_err**2)))
    out["rate_rms_rad_s"] = float(np.sqrt(np.mean(np.array(rates[steady]) ** 2)))
    return out


def _observer_of(pol):
    return pol.observer if hasattr(pol, "observer") else pol.inner.observer


def _predict_with(ob, n_sub: int, x1, x2, u, T, x3):
    """``ob``'s prediction with ``n_sub`` substeps: the same observer otherwise (it is
    immutable, so another one is built)."""
    other = type(ob)(ob.ctx, ob.a1, ob.a2, ob.eps, n_sub, ob.disturbance, ob.eso_bandwidth)
    return other.predict(x1, x2, u, T, x3)


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", type=Path, default=None)
    args = ap.parse_args(argv)
    res = {
        n: {"cost": costs(n), "quick_suite": errors(n), "prediction": prediction_error(n)}
        for n in NAMES
    }
    for n, r in res.items():
        c = {N: {k: round(v, 3) for k, v in row.items()} for N, row in r["cost"].items()}
        print(n, "act / env step:", c)
        for sc, e in r["quick_suite"].items():
            print(f"  {sc}: " + ", ".join(f"{k} {v:.6g}" for k, v in e.items()))
        print("  prediction:", r["prediction"])
    if args.out:
        args.out.write_text(json.dumps({"variants": VARIANTS, "controllers": res}, indent=1))
        print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
