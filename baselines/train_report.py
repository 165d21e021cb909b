"""What a training run records besides its model: the periodic validation through the harness
(:class:`Validation`), the versions and hardware in every model's metadata, and the learning
curves (learning_curve.png)."""

from __future__ import annotations

import dataclasses
import os
import platform
from pathlib import Path

import numpy as np

from swm_baselines.logs import read_rows
from swm_gym.envs.seeding import spawn_seeds
from swm_gym.files.atomic import save_figure, use_file_backend

__all__ = ["Validation", "hardware", "plot_learning_curves", "versions"]


def hardware() -> str:
    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return f"{cpu}, {os.cpu_count()} logical CPUs, {platform.system()} {platform.release()}"


def versions() -> dict[str, str]:
    """The versions of what decides a run's numbers (saved in every model's metadata)."""
    from importlib.metadata import PackageNotFoundError, version

    out = {"python": platform.python_version()}
    for pkg in ("swm-gym", "stable-baselines3", "torch", "numpy", "numba", "gymnasium", "scipy"):
        try:
            out[pkg] = version(pkg)
        except PackageNotFoundError:
            out[pkg] = "not installed"
    return out


class Validation:
    """The periodic (and final) evaluation of an agent through the harness: one scenario
    (``eval_scenario``) or a suite's scenarios of the training env id (``eval_suite``,
    ``eval_suite_only``), ``eval_episodes`` episodes from ``eval_seed`` each. Calling it
    returns ``{"mean": {metric: mean over scenarios}, "scenarios": {name: harness
    summary}}``; the metrics are the harness's (``rms_error_penalized_deg`` counts
    failures)."""

    METRICS = (
        "rms_error_penalized_deg",
        "rms_error_deg",
        "max_ss_error_deg",
        "rms_feedback_torque_nm",
        "rms_torque_rate_nm",
        "rms_current_a",
        "failure_rate",
    )

    def __init__(self, scenarios: list, kind: str, episodes: int, seed: int):
        from swm_baselines.agents import scenario_context

        self.scenarios = scenarios
        self.contexts = [scenario_context(sc, kind)[0] for sc in scenarios]
        self.episodes, self.seed = episodes, seed
        # the episodes' own streams (the same for every training seed: paired across seeds)
        self.seeds = spawn_seeds(seed, episodes, "train_eval")

    @classmethod
    def from_config(cls, env_id: str, cfg: dict) -> Validation:
        from swm_gym.experiments.harness import load_scenario
        from swm_gym.experiments.suite import load_suite

        if cfg["eval_suite"] is not None:
            _, scs = load_suite(cfg["eval_suite"], cfg["eval_suite_only"])
            scs = [s for s in scs if s.env_id == env_id]
        else:
            sc = load_scenario(cfg["eval_scenario"])
            if sc.env_id in ("SWM-v0", "SWM-v1") and env_id != sc.env_id:  # the training task
                sc = dataclasses.replace(sc, env_id=env_id)
            scs = [sc]
        return cls(scs, cfg["agent"], cfg["eval_episodes"], cfg["eval_seed"])

    def __call__(self, model, meta: dict) -> dict:
        from swm_baselines.agents import RLPolicy
        from swm_gym.experiments.harness import evaluate

        per: dict[str, dict] = {}
        for sc, ctx in zip(self.scenarios, self.contexts, strict=True):
            pol = RLPolicy(model, meta, ctx, name="agent")
            per[sc.name] = evaluate([pol], sc, self.episodes, self.seeds)["policies"]["agent"]
        mean = {}
        for k in self.METRICS:
            vals = [m.get(k) for m in per.values()]
            mean[k] = float(np.mean(vals)) if vals and None not in vals else None
        return {"mean": mean, "scenarios": per}


def plot_learning_curves(out: Path, validation: str = "validation") -> None:
    """The run's learning curves (``out/learning_curve.png``): the training return, and the
    periodic evaluation's errors on ``validation`` (its scenario or suite, named on the axis)."""
    try:
        import matplotlib

        use_file_backend(matplotlib)
        import matplotlib.pyplot as plt
    except ImportError:
        return
    ev = out / "evaluations.csv"
    prog = out / "progress.csv"
    fig, ax = plt.subplots(1, 2, figsize=(10, 3.5))
    if prog.exists():
        rows = read_rows(prog)
        x = [float(r["time/total_timesteps"]) for r in rows if r.get("rollout/ep_rew_mean")]
        y = [float(r["rollout/ep_rew_mean"]) for r in rows if r.get("rollout/ep_rew_mean")]
        ax[0].plot(x, y)
    ax[0].set_xlabel("timesteps")
    ax[0].set_ylabel("training episode return")
    if ev.exists():
        rows = read_rows(ev)
        x = [int(r["timesteps"]) for r in rows]
        ax[1].plot(x, [float(r["rms_error_deg"] or np.nan) for r in rows], "o-", label="RMS")
        ax[1].plot(x, [float(r["max_ss_error_deg"] or np.nan) for r in rows], "s-", label="max ss")
        ax[1].set_yscale("log")
        ax[1].legend()
    ax[1].set_xlabel("timesteps")
    ax[1].set_ylabel(f"eval error [deg] ({validation})")
    fig.tight_layout()
    save_figure(fig, out / "learning_curve.png")
    plt.close(fig)
