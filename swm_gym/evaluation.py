"""One evaluation harness for every policy (classical or RL): same seeds, same disturbance
draws, same metrics; results as JSON + Markdown (+ plots with matplotlib).

Scenarios are YAML files (``configs/scenarios/*.yaml`` or a path) with the keys of
:class:`Scenario`; unknown keys are errors. Episode i of every policy runs sub-env i of the
native vector env reset with ``seed`` (= ``gym.make(...).reset(seed=seed + i)``), or the single
env with that seed (``vector=False``): both give the same numbers.

Metrics per episode (the inclination error e = |(alpha - alpha_d, beta - beta_d)|, in deg):

- ``rms_error_deg``: RMS of e over the steady window (the last ``steady_window_s``);
- ``max_ss_error_deg``: the Table 8 metric: the largest |alpha - alpha_d| or |beta - beta_d|
  over the steady window (per axis in ``max_ss_alpha_deg``, ``max_ss_beta_deg``), the
  stepping ripple included;
- ``ss_offset_deg``: the steady-state error in the classical sense, the larger of
  |mean(alpha - alpha_d)| and |mean(beta - beta_d)| over the steady window (per axis in
  ``ss_offset_alpha_deg``, ``ss_offset_beta_deg``);
- ``settling_time_s``: the first time after which the error, with its alpha and beta parts
  averaged over one switching interval (the stepping ripple's period; a trailing moving
  average), stays within ``settle_band_deg`` to the end (None when it never does);
- ``rms_current_a``: RMS of the ten coil currents over the episode;
- ``saturation_fraction``: mean fraction of coils at +-u_sat;
- ``spin_rate_error``: mean spin rate minus the commanded rate over the episode [rad/s];
- ``failure_rate``: fraction of episodes that terminated (workspace, synchronism, non-finite).

Policy metrics are means over episodes (failed episodes count in failure_rate only).
"""

from __future__ import annotations

import dataclasses
import json
import math
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol

import gymnasium as gym
import numpy as np

import swm_gym  # noqa: F401  (registers the ids)

__all__ = [
    "Policy",
    "SB3Policy",
    "Scenario",
    "SpinOnly",
    "evaluate",
    "load_scenario",
    "make_policies",
    "policy_names",
    "pretrained_agents",
    "write_results",
]

SCENARIO_DIR = Path(__file__).resolve().parents[1] / "configs" / "scenarios"


class Policy(Protocol):
    """Batched policy: ``reset(num_envs, seed)`` at episode start, ``act(obs)`` (B, obs_dim)
    -> (B, act_dim) in [-1, 1]. An optional ``env_overrides`` dict names the env options the
    policy needs (``action_mode``, ``observation_mode``); the harness applies them on top of
    the scenario's, which changes neither the seeds nor the disturbance draws."""

    name: str

    def reset(self, num_envs: int, seed: int | None = None) -> None: ...

    def act(self, obs: np.ndarray) -> np.ndarray: ...


class SpinOnly:
    """The switching controller alone: zero inclination action (a baseline)."""

    name = "spin-only"

    def __init__(self, action_dim: int = 2):
        self.action_dim = action_dim

    def reset(self, num_envs: int, seed: int | None = None) -> None:
        return None

    def act(self, obs: np.ndarray) -> np.ndarray:
        return np.zeros((obs.shape[0], self.action_dim))


class SB3Policy:
    """Adapter: a stable-baselines3 model as a batched :class:`Policy` (deterministic)."""

    def __init__(self, model: Any, name: str = "sb3"):
        self.model = model
        self.name = name

    def reset(self, num_envs: int, seed: int | None = None) -> None:
        return None

    def act(self, obs: np.ndarray) -> np.ndarray:
        action, _ = self.model.predict(obs, deterministic=True)
        return np.asarray(action, dtype=float).reshape(obs.shape[0], -1)


@dataclass(frozen=True)
class Scenario:
    """An evaluation scenario (YAML keys)."""

    name: str
    env_id: str = "SWM-v0"
    env_kwargs: dict = field(default_factory=dict)
    external_torque: tuple[float, float, float] | None = None
    episode_steps: int = 2000
    steady_window_s: float = 1.0
    settle_band_deg: float = 0.1

    def __post_init__(self) -> None:
        if self.external_torque is not None:
            t = tuple(float(v) for v in self.external_torque)
            if len(t) != 3 or not all(math.isfinite(v) for v in t):
                raise ValueError("external_torque: must be three finite numbers [N m]")
            object.__setattr__(self, "external_torque", t)
        if not (isinstance(self.episode_steps, int) and self.episode_steps > 0):
            raise ValueError("episode_steps: must be a positive int")
        if not self.steady_window_s > 0 or not self.settle_band_deg > 0:
            raise ValueError("steady_window_s / settle_band_deg: must be > 0")


def load_scenario(name_or_path: str) -> Scenario:
    """A scenario by name (``configs/scenarios/NAME.yaml``) or by path."""
    import yaml

    p = Path(name_or_path)
    if not p.suffix:
        p = SCENARIO_DIR / f"{name_or_path}.yaml"
    if not p.exists():
        known = sorted(q.stem for q in SCENARIO_DIR.glob("*.yaml"))
        raise ValueError(f"scenario: {name_or_path!r} not found; known: {known}")
    data = yaml.safe_load(p.read_text()) or {}
    fields = {f.name for f in dataclasses.fields(Scenario)}
    unknown = set(data) - fields
    if unknown:
        raise ValueError(
            f"{p}: unknown scenario key(s) {sorted(unknown)}; allowed: {sorted(fields)}"
        )
    data.setdefault("name", p.stem)
    return Scenario(**data)


def policy_names() -> list[str]:
    """The names :func:`make_policies` accepts (besides ``sb3:PATH.zip``)."""
    from swm_gym.controllers import CONTROLLERS

    return ["spin-only", *CONTROLLERS, *pretrained_agents()]


def make_policies(spec: str | list[str], scenario: Scenario) -> list[Policy]:
    """Policies by name for ``scenario``: ``spin-only``, the controllers of
    :data:`swm_gym.controllers.CONTROLLERS` (``ol``, ``pd``, ``pd-observer``, ...), and
    ``sb3:PATH.zip``. A controller gets the nominal model and the public task options of the
    scenario's env (with its own ``env_overrides``), nothing else."""
    from swm_gym.controllers import CONTROLLERS, context_from_env

    names = [s.strip() for s in spec.split(",")] if isinstance(spec, str) else list(spec)
    names = [n for n in names if n]
    if not names:
        raise ValueError("policies: give at least one policy")
    if len(set(names)) != len(names):
        raise ValueError(f"policies: duplicate names in {names}")
    out: list[Policy] = []
    for name in names:
        if name == "spin-only":
            kw = _env_kwargs(scenario)
            env = gym.make(scenario.env_id, **kw)
            out.append(SpinOnly(env.action_space.shape[0]))
            env.close()
        elif name in CONTROLLERS:
            factory, overrides, _ = CONTROLLERS[name]
            env = gym.make(scenario.env_id, **{**_env_kwargs(scenario), **overrides})
            out.append(factory(context_from_env(env), name))
            env.close()
        elif name.startswith("sb3:"):
            out.append(load_sb3_policy(name[4:]))
        elif name.startswith("agent:") or name in pretrained_agents():
            out.append(_load_agent(name.removeprefix("agent:"), scenario))
        else:
            raise ValueError(
                f"unknown policy {name!r}; available: {', '.join(policy_names())}, "
                "sb3:PATH.zip, agent:PATH.zip"
            )
    return out


def pretrained_agents() -> list[str]:
    """Names of the shipped RL agents (``baselines/pretrained/NAME.zip`` + ``NAME.json``),
    found without importing torch."""
    import importlib.util

    spec = importlib.util.find_spec("baselines")
    if spec is None or not spec.submodule_search_locations:
        return []
    d = Path(next(iter(spec.submodule_search_locations))) / "pretrained"
    return sorted(p.stem for p in d.glob("*.json") if p.with_suffix(".zip").exists())


def _load_agent(name_or_path: str, scenario: Scenario) -> Policy:
    try:
        from baselines.agents import load_agent
    except ImportError as e:
        raise ValueError(
            f"agent {name_or_path!r}: RL agents need the train extra (torch, stable-baselines3)"
        ) from e
    return load_agent(name_or_path, scenario)


def load_sb3_policy(path: str, name: str | None = None) -> SB3Policy:
    """An SB3 PPO model file as a policy; a clear ValueError for a missing extra or bad file."""
    try:
        from stable_baselines3 import PPO
    except ImportError as e:
        raise ValueError("sb3 policies need the train extra (stable-baselines3)") from e
    if not Path(path).is_file():
        raise ValueError(f"cannot load SB3 model {path!r}: no such file")
    try:
        model = PPO.load(path, device="cpu")
    except Exception as e:  # SB3 raises many kinds (zip, pickle, key) for bad files
        raise ValueError(f"cannot load SB3 model {path!r}: {type(e).__name__}: {e}") from e
    return SB3Policy(model, name=name or Path(path).stem)


def _env_kwargs(sc: Scenario) -> dict:
    kw = dict(sc.env_kwargs)
    kw.setdefault("horizon_steps", sc.episode_steps)
    if "target_deg" in kw and kw["target_deg"] is not None:
        kw["target_deg"] = tuple(kw["target_deg"])
    return kw


def _policy_kwargs(policy: Policy, sc: Scenario) -> dict:
    kw = _env_kwargs(sc)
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
    venv = gym.make_vec(
        sc.env_id,
        num_envs=episodes,
        max_episode_steps=sc.episode_steps,
        **_policy_kwargs(policy, sc),
    )
    obs, _ = venv.reset(seed=seed)
    if sc.external_torque is not None:
        venv.unwrapped.set_external_torque(np.tile(sc.external_torque, (episodes, 1)))
    policy.reset(episodes, seed)
    task = venv.unwrapped._task
    rec = _Recorder(episodes, sc.episode_steps, venv.unwrapped.cfg)
    alive = np.ones(episodes, dtype=bool)
    for k in range(sc.episode_steps):
        a = policy.act(obs)
        obs, _, te, _, info = venv.step(np.where(alive[:, None], a, 0.0))
        rec.record(k, task.es[:, :2], task.targets(task.k * task.dt), info, alive)
        alive &= ~te
        _progress(k + 1, sc.episode_steps, policy)
    venv.close()
    return rec


def _rollout_single(policy: Policy, sc: Scenario, episodes: int, seed: int):
    rec = None
    for i in range(episodes):
        env = gym.make(sc.env_id, max_episode_steps=sc.episode_steps, **_policy_kwargs(policy, sc))
        obs, _ = env.reset(seed=seed + i)
        if sc.external_torque is not None:
            env.unwrapped.set_external_torque(np.array(sc.external_torque))
        if rec is None:
            rec = _Recorder(episodes, sc.episode_steps, env.unwrapped.cfg)
        policy.reset(1, seed + i)
        task = env.unwrapped._task
        for k in range(sc.episode_steps):
            obs, _, te, _, info = env.step(policy.act(obs[None])[0])
            info = {key: np.atleast_1d(v) for key, v in info.items() if key != "termination"}
            info["termination"] = np.array([int(te)])
            rec.record_one(i, k, task.es[0, :2], task.targets(task.k * task.dt)[0], info)
            if te:
                rec.failed[i] = True
                break
        env.close()
        _progress(i + 1, episodes, policy)
    return rec


class _Recorder:
    def __init__(self, episodes: int, steps: int, cfg):
        self.ang = np.full((steps, episodes, 2), np.nan)
        self.tgt = np.full((steps, episodes, 2), np.nan)
        self.cur2 = np.full((steps, episodes), np.nan)
        self.sat = np.full((steps, episodes), np.nan)
        self.lag = np.full((steps, episodes), np.nan)
        self.failed = np.zeros(episodes, dtype=bool)
        self.dt = cfg.params.timing.control_period
        self.ripple_steps = max(1, round(cfg.switch_interval / self.dt))

    def record(self, k, ang, tgt, info, alive):
        m = alive
        self.ang[k, m] = ang[m]
        self.tgt[k, m] = tgt[m]
        self.cur2[k, m] = np.mean(info["currents"][m] ** 2, axis=1)
        self.sat[k, m] = info["saturated_fraction"][m]
        self.lag[k, m] = info["sync_lag"][m]
        self.failed |= (info["termination"] > 0) & alive

    def record_one(self, i, k, ang, tgt, info):
        self.ang[k, i] = ang
        self.tgt[k, i] = tgt
        self.cur2[k, i] = np.mean(info["currents"] ** 2)
        self.sat[k, i] = info["saturated_fraction"][0]
        self.lag[k, i] = info["sync_lag"][0]

    def metrics(self, sc: Scenario) -> tuple[dict, dict]:
        err = np.degrees(self.ang - self.tgt)  # (T, E, 2)
        e = np.hypot(err[..., 0], err[..., 1])
        T = e.shape[0]
        w = max(1, round(sc.steady_window_s / self.dt))
        ok = ~self.failed
        per: dict[str, list] = {
            k: []
            for k in (
                "rms_error_deg",
                "max_ss_error_deg",
                "max_ss_alpha_deg",
                "max_ss_beta_deg",
                "ss_offset_deg",
                "ss_offset_alpha_deg",
                "ss_offset_beta_deg",
                "settling_time_s",
                "rms_current_a",
                "saturation_fraction",
                "spin_rate_error",
            )
        }
        for i in np.flatnonzero(ok):
            ew = e[T - w :, i]
            per["rms_error_deg"].append(float(np.sqrt(np.mean(ew**2))))
            a_max = float(np.max(np.abs(err[T - w :, i, 0])))
            b_max = float(np.max(np.abs(err[T - w :, i, 1])))
            per["max_ss_alpha_deg"].append(a_max)
            per["max_ss_beta_deg"].append(b_max)
            per["max_ss_error_deg"].append(max(a_max, b_max))
            a_off = float(abs(np.mean(err[T - w :, i, 0])))
            b_off = float(abs(np.mean(err[T - w :, i, 1])))
            per["ss_offset_alpha_deg"].append(a_off)
            per["ss_offset_beta_deg"].append(b_off)
            per["ss_offset_deg"].append(max(a_off, b_off))
            n = self.ripple_steps
            c = np.cumsum(np.concatenate([np.zeros((1, 2)), err[:, i]]), axis=0)
            lo = np.maximum(np.arange(1, T + 1) - n, 0)
            err_avg = (c[1:] - c[lo]) / (np.arange(1, T + 1) - lo)[:, None]
            outside = np.flatnonzero(np.hypot(err_avg[:, 0], err_avg[:, 1]) > sc.settle_band_deg)
            settle = (
                None
                if len(outside) and outside[-1] == T - 1
                else (float((outside[-1] + 1) * self.dt) if len(outside) else 0.0)
            )
            per["settling_time_s"].append(settle)
            per["rms_current_a"].append(float(np.sqrt(np.mean(self.cur2[:, i]))))
            per["saturation_fraction"].append(float(np.mean(self.sat[:, i])))
            per["spin_rate_error"].append(
                float((self.lag[-1, i] - self.lag[0, i]) / ((T - 1) * self.dt))
            )
        summary: dict[str, Any] = {}
        for key, vals in per.items():
            vals_num = [v for v in vals if v is not None]
            summary[key] = float(np.mean(vals_num)) if vals_num else None
        summary["failure_rate"] = float(np.mean(self.failed))
        return summary, per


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


def write_results(res: dict, out: Path) -> list[Path]:
    """Write ``results.json``, ``results.md`` and (with matplotlib) plots into ``out``."""
    out.mkdir(parents=True, exist_ok=True)
    clean = {k: v for k, v in res.items() if not k.startswith("_")}
    (out / "results.json").write_text(json.dumps(clean, indent=1))
    cols = [
        "rms_error_deg",
        "max_ss_error_deg",
        "ss_offset_deg",
        "settling_time_s",
        "rms_current_a",
        "saturation_fraction",
        "failure_rate",
    ]
    lines = [
        f"# {res['scenario']}: {res['episodes']} episodes, seed {res['seed']}",
        "",
        "| policy | " + " | ".join(cols) + " |",
        "|---" * (len(cols) + 1) + "|",
    ]
    for name, m in res["policies"].items():
        cells = ["–" if m[c] is None else f"{m[c]:.4g}" for c in cols]
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    (out / "results.md").write_text("\n".join(lines) + "\n")
    written = [out / "results.json", out / "results.md"]
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return written
    fig, ax = plt.subplots(2, 1, figsize=(8, 5), sharex=True)
    for j, (name, rec) in enumerate(res["_traces"].items()):
        t = np.arange(rec.ang.shape[0]) * rec.dt
        for i in range(2):
            ax[i].plot(t, np.degrees(rec.ang[:, 0, i]), lw=0.8, label=name)
            if j == 0:  # the same target for every policy
                ax[i].plot(t, np.degrees(rec.tgt[:, 0, i]), "k--", lw=0.8, label="target")
    ax[0].set_ylabel("alpha [deg] (episode 0)")
    ax[1].set_ylabel("beta [deg]")
    ax[1].set_xlabel("time [s]")
    ax[0].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(out / "inclination.png", dpi=110)
    plt.close(fig)
    fig, ax = plt.subplots(figsize=(6, 4))
    for name, rec in res["_traces"].items():
        err = np.degrees(rec.ang - rec.tgt)
        e = np.hypot(err[..., 0], err[..., 1])
        w = max(1, e.shape[0] // 2)
        vals = e[-w:].ravel()
        vals = vals[np.isfinite(vals)]
        if len(vals):
            lo, hi = float(vals.min()), float(vals.max())
            span = max(hi - lo, 1e-3)  # a constant error still gets a visible bar
            ax.hist(
                vals,
                bins=60,
                range=(lo - 0.05 * span, hi + 0.05 * span),
                histtype="step",
                label=name,
            )
    ax.set_xlabel("inclination error in the second half [deg]")
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(out / "error_distribution.png", dpi=110)
    plt.close(fig)
    return [*written, out / "inclination.png", out / "error_distribution.png"]
