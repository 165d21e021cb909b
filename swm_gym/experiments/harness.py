"""One evaluation harness for every policy (classical or RL): same seeds, same disturbance
draws, same metrics (experiments.metrics); results as JSON + Markdown + plots
(experiments.report).

Episode i of every policy runs sub-env i of the native vector env reset with ``seed``
(= ``gym.make(...).reset(seed=seed + i)``), or the single env with that seed
(``vector=False``): both give the same numbers. The true state for the metrics comes from the
env's documented accessor (:func:`swm_gym.envs.true_state`), never from its internals.
"""

from __future__ import annotations

import sys
from typing import Any

import gymnasium as gym
import numpy as np

import swm_gym  # noqa: F401  (registers the ids)
from swm_gym.envs import true_state
from swm_gym.experiments.metrics import Recorder
from swm_gym.experiments.policies import (
    Policy,
    SB3Policy,
    SpinOnly,
    load_sb3_policy,
    make_policies,
    policy_names,
    pretrained_agents,
)
from swm_gym.experiments.report import write_results
from swm_gym.experiments.scenarios import Scenario, env_kwargs, load_scenario

__all__ = [
    "Policy",
    "SB3Policy",
    "Scenario",
    "SpinOnly",
    "evaluate",
    "load_sb3_policy",
    "load_scenario",
    "make_policies",
    "policy_names",
    "pretrained_agents",
    "write_results",
]


def _policy_kwargs(policy: Policy, sc: Scenario) -> dict:
    kw = env_kwargs(sc)
    overrides = dict(getattr(policy, "env_overrides", None) or {})
    allowed = {"action_mode", "observation_mode"}
    if set(overrides) - allowed:
        raise ValueError(
            f"policy {policy.name!r}: env_overrides may set only {sorted(allowed)}, "
            f"got {sorted(overrides)}"
        )
    kw.update(overrides)
    return kw


def _rollout_vector(policy: Policy, sc: Scenario, episodes: int, seed: int):
    venv: Any = gym.make_vec(
        sc.env_id,
        num_envs=episodes,
        max_episode_steps=sc.episode_steps,
        **_policy_kwargs(policy, sc),
    )
    obs, _ = venv.reset(seed=seed)
    if sc.external_torque is not None:
        venv.unwrapped.set_external_torque(np.tile(sc.external_torque, (episodes, 1)))
    state = policy.init_state(episodes)
    rec = Recorder(episodes, sc.episode_steps, venv.unwrapped.cfg)
    alive = np.ones(episodes, dtype=bool)
    for k in range(sc.episode_steps):
        a, state = policy.act(obs, state)
        obs, _, te, _, info = venv.step(np.where(alive[:, None], a, 0.0))
        ts = true_state(venv)
        rec.record(k, ts.euler[:, :2], ts.target, info, alive)
        alive &= ~te
        _progress(k + 1, sc.episode_steps, policy)
    venv.close()
    return rec


def _rollout_single(policy: Policy, sc: Scenario, episodes: int, seed: int):
    rec = None
    for i in range(episodes):
        env: Any = gym.make(
            sc.env_id, max_episode_steps=sc.episode_steps, **_policy_kwargs(policy, sc)
        )
        obs, _ = env.reset(seed=seed + i)
        if sc.external_torque is not None:
            env.unwrapped.set_external_torque(np.array(sc.external_torque))
        if rec is None:
            rec = Recorder(episodes, sc.episode_steps, env.unwrapped.cfg)
        state = policy.init_state(1)
        for k in range(sc.episode_steps):
            a, state = policy.act(obs[None], state)
            obs, _, te, _, info = env.step(a[0])
            info = {key: np.atleast_1d(v) for key, v in info.items()}
            ts = true_state(env)
            rec.record_one(i, k, ts.euler[0, :2], ts.target[0], info)
            if te:
                rec.failed[i] = True
                break
        env.close()
        _progress(i + 1, episodes, policy)
    return rec


def _progress(done: int, total: int, policy: Policy) -> None:
    if sys.stderr.isatty() and (done == total or done % max(1, total // 50) == 0):
        bar = "#" * (30 * done // total)
        print(f"\r{policy.name:>14} [{bar:<30}] {done}/{total}", end="", file=sys.stderr)
        if done == total:
            print(file=sys.stderr)


def evaluate(
    policies: list[Policy], scenario: Scenario, episodes: int, seed: int, vector: bool = True
) -> dict:
    """Run every policy on the same ``episodes`` seeded episodes; returns the results dict
    ``{"scenario", "episodes", "seed", "policies": {name: metrics}}`` (plus traces for plots
    under the private key ``_traces``)."""
    if episodes < 1:
        raise ValueError("episodes: must be >= 1")
    out: dict[str, Any] = {
        "scenario": scenario.name,
        "episodes": episodes,
        "seed": seed,
        "env": "vector" if vector else "single",
        "policies": {},
        "_traces": {},
    }
    for pol in policies:
        rec = (_rollout_vector if vector else _rollout_single)(pol, scenario, episodes, seed)
        summary, _ = rec.metrics(scenario)
        out["policies"][pol.name] = summary
        out["_traces"][pol.name] = rec
    return out
