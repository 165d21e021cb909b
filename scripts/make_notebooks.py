"""Write the tutorial notebooks (docs/notebooks/*.ipynb) from the cells below and, with
``--execute``, run them and keep their outputs: the docs site shows them with their outputs
(mkdocs-jupyter, not executing), and the test suite runs them again (nbmake), so what they
show is what the code did when they were written, and the suite checks it still runs.

    python scripts/make_notebooks.py --execute
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import nbformat as nbf

OUT = Path(__file__).resolve().parents[1] / "docs" / "notebooks"


def md(text: str):
    return nbf.v4.new_markdown_cell(text.strip())


def code(text: str):
    return nbf.v4.new_code_cell(text.strip())


PAPER = [
    md("""
# 1. The paper's controllers on its own scenario

Son & Lee (IMECE2007-42347) hold the spinning shaft of the spherical wheel motor at a tilt
with three controllers: the open loop (eqs. 10-12), PD (eq. 15) and PD on a high-gain
observer (eqs. 17-20). This notebook runs them through the evaluation harness on the
paper's Fig. 9 scenario (a 5 deg target, a step torque disturbance), every controller on
the same seeded episodes, and plots the tilt.
"""),
    code("""
import matplotlib.pyplot as plt
import numpy as np

from swm_gym.experiments.harness import evaluate, load_scenario, make_policies

scenario = load_scenario("paper_fig9")
scenario"""),
    md("""
`make_policies` builds each controller from the scenario's env: the nominal model and the
public task options, nothing else. `pd-observer` sees only the measured angles (the
orientation-only observation) and estimates the rates.
"""),
    code("""
policies = make_policies("ol,pd,pd-observer,pid", scenario)
res = evaluate(policies, scenario, episodes=4, seed=2_000_000)
for name, m in res["policies"].items():
    # the geometric mean over episodes and its 95 % interval; this case repeats one
    # episode (a constant torque, a fixed target, no noise), so it is marked deterministic
    g, ci = m["rms_error_deg_gmean"], m["rms_error_deg_gmean_ci95"]
    spread = "deterministic" if m["rms_error_deg_deterministic"] else f"[{ci[0]:.4f}, {ci[1]:.4f}]"
    print(f"{name:12s} RMS error {g:.4f} deg  {spread}  failures {m['failure_rate']:.0%}")"""),
    code("""
fig, ax = plt.subplots(figsize=(7, 3.5))
for name, rec in res["_traces"].items():
    t = np.arange(rec.ang.shape[0]) * rec.dt
    ax.plot(t, np.degrees(rec.ang[:, 0, 0]), label=name)
ax.plot(t, np.degrees(rec.tgt[:, 0, 0]), "k--", lw=0.8, label="target")
ax.set_xlabel("time [s]")
ax.set_ylabel("alpha [deg], episode 0")
ax.legend()
assert all(m["failure_rate"] == 0 for m in res["policies"].values())"""),
]

YOURS = [
    md("""
# 2. Write your own controller and put it on the leaderboard

A policy is any object with a `name`, `init_state(num_envs)` and a batched
`act(obs, state) -> (actions, state)`. Here: a PD on the tilt error with the gyroscopic
terms ignored, in the env's torque mode (actions are torques / `torque_scale`).
"""),
    code("""
from typing import ClassVar

import gymnasium as gym
import numpy as np

from swm_gym.control.context import context_from_env, unpack_obs
from swm_gym.experiments.scenarios import env_kwargs
from swm_gym.experiments.suite import run_benchmark, write_leaderboard


class MyPD:
    env_overrides: ClassVar[dict] = {"action_mode": "torque", "observation_mode": "full"}

    def __init__(self, ctx, kp=40.0, kd=0.6, name="my-pd"):
        self.ctx, self.kp, self.kd, self.name = ctx, kp, kd, name

    def init_state(self, num_envs):
        return ()

    def act(self, obs, state):
        o = unpack_obs(obs, self.ctx.observation_mode)
        torque = self.kp * (o.target - o.angles) - self.kd * o.rates  # [N m]
        return np.clip(torque / self.ctx.torque_scale, -1, 1), state


def my_pd(scenario):
    # built per scenario, from what the scenario's env makes public (as the shipped ones)
    env = gym.make(scenario.env_id, **{**env_kwargs(scenario), **MyPD.env_overrides})
    ctx = context_from_env(env)
    env.close()
    return MyPD(ctx)"""),
    md("""
`run_benchmark` takes it beside the shipped controllers (by name); the quick suite's
scenarios, 4 seeded episodes each, two of them here to keep the notebook short.
"""),
    code("""
board = run_benchmark(["pid", "pd", my_pd], "quick", episodes=4, seed=2_000_000,
                      only="amp_0.5,spin_375rpm")
for name, o in sorted(board["overall"].items(), key=lambda kv: kv[1]["mean_rank"]):
    print(f"{name:8s} mean rank {o['mean_rank']:.2f}")
for sc, entry in board["scenarios"].items():
    m = entry["policies"]["my-pd"]
    print(f"{sc}: my-pd {m['rms_error_penalized_deg']:.3f} deg, rank {m['rank']}")
assert "my-pd" in board["overall"]"""),
    code("""
import tempfile
from pathlib import Path

paths = write_leaderboard(board, Path(tempfile.mkdtemp()) / "leaderboard")
print(paths[1].read_text()[:1500])"""),
]

PPO = [
    md("""
# 3. Train a PPO agent that beats the open loop

Stable-Baselines3 PPO on `SWM-v1` (every observation measured: noisy, quantized angles and
filtered-difference rates) against random external torques, trained by `swm-gym train` on
the shipped tutorial config, then evaluated through the same harness as the controllers, on
test episodes (seeds from 2,000,000) that training and validation never touch.

From scratch a policy must learn the model's feed-forward (holding 5 deg takes about 1 N m,
varying with the spin angle) before it can reject anything. The config adds it to the
observation, with the previous action (`features: [feedforward, prev_action]`; docs/rl.md,
"Learner observation options", has the ablation that chose them). 300,000 steps take about
a minute on one core.
"""),
    code("""
import tempfile
import time
from pathlib import Path

from swm_baselines.train import train

# the checkout's config (this notebook runs in docs/notebooks/)
here = Path.cwd()
config = next(p / "configs" / "ppo_tutorial.yaml" for p in (here, *here.parents)
              if (p / "configs" / "ppo_tutorial.yaml").is_file())
print(config.read_text())
out = Path(tempfile.mkdtemp()) / "tutorial"
t0, c0 = time.perf_counter(), time.process_time()
info = train(config, out, quiet=True)
print(f"trained {info['timesteps']:,} steps in {time.perf_counter() - t0:.0f} s "
      f"({time.process_time() - c0:.0f} CPU-s)")"""),
    md("""
The agent (`out/model.pt` with its metadata `model.json`, the safe format) is a policy like
any controller: `agent:PATH` in `make_policies`. The comparison is paired: every policy runs
the same 16 episodes, and the ratio of the agent's steady RMS error to the open loop's, with
its 95 % interval, says whether it is better (an interval wholly below 1).
"""),
    code("""
from swm_gym.experiments.harness import evaluate, load_scenario, make_policies
from swm_gym.experiments.stats import entry_scores, paired_ratio

scenario = load_scenario("random_torques_v1")
policies = make_policies(f"agent:{out / 'model.pt'},ol,spin-only", scenario)
policies[0].name = "ppo-tutorial"  # (an agent is named after its file: model)
res = evaluate(policies, scenario, episodes=16, seed=2_000_000)
for name, m in res["policies"].items():
    print(f"{name:10s} steady RMS error {m['rms_error_penalized_deg_gmean']:.3f} deg, "
          f"failures {m['failure_rate']:.0%}")
pols = res["policies"]
r = paired_ratio(entry_scores(pols["ppo-tutorial"]), entry_scores(pols["ol"]))
print(f"agent / ol: {r['ratio']:.2f} [{r['ci95'][0]:.2f}, {r['ci95'][1]:.2f}]")
assert r["ci95"][1] < 1, "the tutorial agent does not beat the open loop"
"""),
    code("""
import matplotlib.pyplot as plt
import numpy as np

fig, axes = plt.subplots(2, 1, figsize=(7, 4.5), sharex=True)
for name, rec in res["_traces"].items():
    t = np.arange(rec.ang.shape[0]) * rec.dt
    for k, ax in enumerate(axes):
        ax.plot(t, np.degrees(rec.ang[:, 0, k]), lw=0.9, label=name)
for k, (ax, angle) in enumerate(zip(axes, ("alpha", "beta"), strict=True)):
    ax.plot(t, np.degrees(rec.tgt[:, 0, k]), "k--", lw=0.8, label="target")
    ax.set_ylabel(f"{angle} [deg]")
axes[0].legend(ncol=4, fontsize=8)
axes[1].set_xlabel("time [s]")
fig.suptitle("random_torques_v1, episode 0 (seed 2,000,000)")
fig.tight_layout()
plt.show()"""),
]


def execute(path: Path) -> None:
    """Run a notebook in place with a fresh kernel (nbclient), keeping its outputs."""
    from nbclient import NotebookClient

    nb = nbf.read(path, as_version=4)
    NotebookClient(nb, timeout=1800, kernel_name="python3", resources={
        "metadata": {"path": str(path.parent)}}).execute()  # fmt: skip
    nbf.write(nb, path)


def main() -> None:
    import argparse
    import time

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--execute", action="store_true", help="run them and keep the outputs")
    args = ap.parse_args()
    OUT.mkdir(exist_ok=True)
    for name, cells in (
        ("01_paper_controllers", PAPER),
        ("02_your_controller", YOURS),
        ("03_train_ppo", PPO),
    ):
        nb = nbf.v4.new_notebook(cells=cells)
        nb.metadata["kernelspec"] = {"name": "python3", "display_name": "Python 3",
                                     "language": "python"}  # fmt: skip
        nbf.write(nb, OUT / f"{name}.ipynb")
        print(OUT / f"{name}.ipynb")
    # the cells in the project's format (ruff formats notebooks; lint checks them)
    subprocess.run([sys.executable, "-m", "ruff", "format", "-q", str(OUT)], check=True)
    if args.execute:
        t0 = time.perf_counter()
        paths = sorted(OUT.glob("0*.ipynb"))
        for k, path in enumerate(paths, 1):
            execute(path)
            took = time.perf_counter() - t0
            print(f"executed {k}/{len(paths)} {path.name}; elapsed {took:.0f} s", flush=True)


if __name__ == "__main__":
    main()
