"""One evaluation harness for every policy (classical or RL): same seeds, same disturbance
draws, same metrics (experiments.metrics); results as JSON + Markdown + plots
(experiments.report).

Episode i of every policy runs sub-env i of the native vector env reset with ``seed``
(= ``gym.make(...).reset(seed=seed + i)``), or the single env with that seed
(``vector=False``): both give the same numbers. The true state for the metrics comes from the
env's documented accessor (:func:`swm_gym.envs.true_state`), never from its internals.
"""

from __future__ import annotations

import dataclasses
import os
import platform
import subprocess
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

import swm_gym  # (registers the ids)
from swm_gym.control.context import context_from_env
from swm_gym.envs import true_state
from swm_gym.envs.seeding import check_seed
from swm_gym.experiments.metrics import Recorder, paired, summarize
from swm_gym.experiments.policies import (
    Policy,
    SB3Policy,
    SpinOnly,
    load_sb3_policy,
    make_policies,
    policy_names,
    pretrained_agents,
)
from swm_gym.experiments.progress import inner
from swm_gym.experiments.report import write_results
from swm_gym.experiments.scenarios import Scenario, env_kwargs, load_scenario, named_env_ids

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


def _rollout_vector(policy: Policy, sc: Scenario, episodes: int, seeds: list[int]):
    venv: Any = gym.make_vec(
        sc.env_id,
        num_envs=episodes,
        max_episode_steps=sc.episode_steps,
        **_policy_kwargs(policy, sc),
    )
    obs, _ = venv.reset(seed=list(seeds))
    if sc.external_torque is not None:
        venv.unwrapped.set_external_torque(np.tile(sc.external_torque, (episodes, 1)))
    state = policy.init_state(episodes)
    rec = Recorder(episodes, sc.episode_steps, venv.unwrapped.cfg, context_from_env(venv))
    alive = np.ones(episodes, dtype=bool)
    idx = np.arange(episodes)
    for k in range(sc.episode_steps):
        before = true_state(venv)
        a, state = policy.act(obs, state)
        a = np.where(alive[:, None], a, 0.0)
        obs_before = obs
        obs, _, te, _, info = venv.step(a)
        rec.record(idx, k, true_state(venv), before, obs_before, a, info, alive)
        alive &= ~te
        _progress(k + 1, sc.episode_steps, policy)
    venv.close()
    return rec


def _rollout_single(policy: Policy, sc: Scenario, episodes: int, seeds: list[int]):
    rec = None
    for i in range(episodes):
        env: Any = gym.make(
            sc.env_id, max_episode_steps=sc.episode_steps, **_policy_kwargs(policy, sc)
        )
        obs, _ = env.reset(seed=seeds[i])
        if sc.external_torque is not None:
            env.unwrapped.set_external_torque(np.array(sc.external_torque))
        if rec is None:
            rec = Recorder(episodes, sc.episode_steps, env.unwrapped.cfg, context_from_env(env))
        state = policy.init_state(1)
        one = np.ones(1, dtype=bool)
        for k in range(sc.episode_steps):
            before = true_state(env)
            a, state = policy.act(obs[None], state)
            obs_before = obs[None]
            obs, _, te, _, info = env.step(a[0])
            info = {key: np.atleast_1d(v)[None] if key == "currents" else np.atleast_1d(v)
                    for key, v in info.items()}  # fmt: skip
            rec.record(np.array([i]), k, true_state(env), before, obs_before, a, info, one)
            if te:
                break
        env.close()
        _progress(i + 1, episodes, policy)
    return rec


def _progress(done: int, total: int, policy: Policy) -> None:
    inner(policy.name, done, total)


def clean_scenario(sc: Scenario) -> Scenario:
    """The same scenario with the disturbance switched off (drawn or constant): the seeds,
    targets, plants and noise stay the same, so the error it leaves is the policy's own."""
    kw = {**sc.env_kwargs, "disturbance": None}
    return dataclasses.replace(sc, env_kwargs=kw, external_torque=None)


def provenance() -> dict[str, Any]:
    """What produced a result: the package version, the git commit (if run from a checkout)
    and the machine."""
    commit = None
    try:
        r = subprocess.run(
            ["git", "rev-parse", "HEAD"],
            capture_output=True,
            text=True,
            cwd=Path(__file__).resolve().parent,
            timeout=5,
        )
        commit = r.stdout.strip() or None if r.returncode == 0 else None
    except (OSError, subprocess.SubprocessError):
        pass
    return {
        "version": swm_gym.__version__,
        "commit": commit,
        "machine": {
            "python": platform.python_version(),
            "platform": platform.platform(),
            "cpus": os.cpu_count(),
            "numpy": np.__version__,
        },
    }


# the recorder's floats per episode step (metrics.Recorder) and the most one run may hold
RECORD_BYTES = 14 * 8
MAX_RECORD_BYTES = 1 << 30


def evaluate(
    policies: list[Policy],
    scenario: Scenario,
    episodes: int,
    seed: int | list[int],
    vector: bool = True,
    clean: bool = False,
    progress: Any = None,
) -> dict:
    """Run every policy on the same ``episodes`` seeded episodes (episode i: seed + i, or
    ``seed[i]`` for a list of per-episode seeds, e.g. ``envs.seeding.spawn_seeds``); returns
    the results dict ``{"scenario", "episodes", "seed", "seeds", "policies": {name: metrics},
    "paired": ..., "version", "commit", "machine"}`` (plus traces for plots under the private
    key ``_traces``). ``clean``: also run every policy on the same episodes with the
    disturbance off, adding ``clean_rms_error_deg`` and the disturbance-attributable error
    sqrt(e^2 - e_clean^2) (``disturbance_rms_error_deg``) per episode and in the summary.
    ``progress``: an experiments.progress.Progress advanced once per finished policy.

    Examples:
        >>> import dataclasses
        >>> sc = load_scenario("clean_step_to_5deg")
        >>> sc = dataclasses.replace(sc, episode_steps=300, steady_window_s=0.1)
        >>> res = evaluate(make_policies("spin-only,pid-scheduled", sc), sc, episodes=2, seed=7)
        >>> sorted(res["policies"]), res["seeds"]
        (['pid-scheduled', 'spin-only'], [7, 8])
    """
    if isinstance(episodes, bool) or not isinstance(episodes, int) or episodes < 1:
        raise ValueError(f"episodes: must be an integer >= 1, got {episodes!r}")
    need = episodes * scenario.episode_steps * RECORD_BYTES
    if need > MAX_RECORD_BYTES:
        raise ValueError(
            f"episodes x episode_steps = {episodes} x {scenario.episode_steps} would record "
            f"{need / 2**30:.1f} GiB per policy (at most {MAX_RECORD_BYTES / 2**30:.0f} GiB): "
            "run fewer or shorter episodes"
        )
    if isinstance(seed, list | tuple):
        seeds = [int(check_seed(s) or 0) if s is not None else -1 for s in seed]
        if -1 in seeds:
            raise ValueError("seed: every episode needs a seed")
        if len(seeds) != episodes:
            raise ValueError(f"seed: {len(seeds)} per-episode seeds for {episodes} episodes")
    else:
        s0 = check_seed(seed)
        if s0 is None:
            raise ValueError("seed: an evaluation needs a seed")
        seeds = [s0 + i for i in range(episodes)]
    out: dict[str, Any] = {
        "scenario": scenario.name,
        "episodes": episodes,
        "seed": seeds[0] if not isinstance(seed, list | tuple) else None,
        "seeds": seeds,
        "env": "vector" if vector else "single",
        **provenance(),
        "policies": {},
        "_traces": {},
    }
    rollout = _rollout_vector if vector else _rollout_single
    for k, pol in enumerate(policies):
        try:
            with named_env_ids():
                rec = rollout(pol, scenario, episodes, seeds)
            summary, _ = rec.metrics(scenario)
            if clean:
                with named_env_ids():
                    clean_rec = rollout(pol, clean_scenario(scenario), episodes, seeds)
                _add_clean(summary, clean_rec.metrics(scenario)[0])
        except KeyboardInterrupt:  # the finished policies are kept, marked partial
            out["partial"] = (
                f"interrupted during policy {pol.name!r}: {k} of {len(policies)} policies "
                "finished; the others are not in these results"
            )
            out["paired"] = {"rms_error_penalized_deg": paired(out)}
            raise Interrupted(out) from None
        out["policies"][pol.name] = summary
        out["_traces"][pol.name] = rec
        if progress is not None:
            progress.advance(f"policy {k + 1}/{len(policies)} {pol.name!r} done")
    out["paired"] = {"rms_error_penalized_deg": paired(out)}
    return out


class Interrupted(KeyboardInterrupt):
    """An interrupted :func:`evaluate` (SIGINT): ``results`` holds the finished policies,
    with ``results["partial"]`` saying what is missing."""

    def __init__(self, results: dict):
        super().__init__(results.get("partial", "interrupted"))
        self.results = results


def _add_clean(summary: dict, clean: dict) -> None:
    dist = []
    for ep, ce in zip(summary["episodes"], clean["episodes"], strict=True):
        e, c = ep["rms_error_deg"], ce["rms_error_deg"]
        ep["clean_rms_error_deg"] = c
        ep["disturbance_rms_error_deg"] = (
            None if e is None or c is None else float(np.sqrt(max(e * e - c * c, 0.0)))
        )
        dist.append(ep["disturbance_rms_error_deg"])
    for key in ("rms_error_deg", "rms_error_deg_gmean", "rms_error_deg_gmean_ci95",
                "rms_error_deg_deterministic"):  # fmt: skip
        summary["clean_" + key] = clean[key]
    summarize(summary, "disturbance_rms_error_deg", dist)
    summary["clean_failure_rate"] = clean["failure_rate"]
