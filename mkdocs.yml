site_name: swm-gym
site_description: The spherical wheel motor (Son & Lee, IMECE2007-42347) as a Gymnasium environment suite
docs_dir: docs
site_dir: out/site
extra_css: [stylesheets/extra.css]
theme:
  name: material
  features: [navigation.sections, content.code.copy]
nav:
  - Quickstart: index.md
  - Environments: envs.md
  - Physics model: model.md
  - Controllers: controllers.md
  - Benchmark: benchmark.md
  - Leaderboard: leaderboard.md
  - RL: rl.md
  - Architecture: architecture.md
  - Reproduce the paper: results.md
  - API reference: api.md
  - Tutorials:
      - "1. The paper's controllers": notebooks/01_paper_controllers.ipynb
      - "2. Your controller on the leaderboard": notebooks/02_your_controller.ipynb
      - "3. A PPO agent that beats the open loop": notebooks/03_train_ppo.ipynb
  - More:
      - Evaluation harness: evaluation.md
      - Parameters: parameters.md
      - Torque curve: torque_curve.md
      - Spin map: spin_map.md
      - Rotor build: rotor_build.md
      - Reliability: reliability.md
      - Speed: speed.md
      - "Leaderboard: stress (SWM-v1)": bench_stress_leaderboard.md
      - "Leaderboard: stress, the MPC (SWM-v1)": bench_stress_mpc_leaderboard.md
      - "Leaderboard: stress, the adaptive MPC (SWM-v1)": bench_stress_adaptive_leaderboard.md
      - "Leaderboard: stress, the jump-aware MPC (SWM-v1)": bench_stress_jump_leaderboard.md
      - "Leaderboard: physical (SWMPhysical-v1)": bench_physical_v1_leaderboard.md
      - "Leaderboard: physical, the adaptive MPC (SWMPhysical-v1)": bench_physical_v1_adaptive_leaderboard.md
      - "Leaderboard: standard (SWM-v1)": bench_standard_v1_leaderboard.md
      - "Leaderboard: quick (SWM-v1)": bench_quick_v1_leaderboard.md
      - "Leaderboard: quick (SWM-v0)": bench_quick_leaderboard.md
      - "Leaderboard: standard (SWM-v0)": bench_standard_leaderboard.md
      - "Leaderboard: standard, paper + pid (SWM-v0)": bench_standard_paper_pid_leaderboard.md
      - "Leaderboard: standard, physical (SWM-v0)": bench_standard_physical_leaderboard.md
      - "Leaderboard: standard, v1 generalists and controllers": bench_standard_v1_generalists_leaderboard.md
      - "RL goals on SWM-v1: full state": rl_goals_v1_full.md
      - "RL goals on SWM-v1: residual": rl_goals_v1_residual.md
      - "RL goals on SWM-v1: orientation only": rl_goals_v1_orientation.md
      - "RL goals on SWM-v1: orientation-only residual": rl_goals_v1_residual_orientation.md
      - "RL runs: learners at equal CPU time": rl_runs/algorithms/algorithms.md
      - "RL runs: sweep, v1 generalist": rl_runs/sweep_v1_generalist/sweep.md
      - "RL runs: sweep, v1 generalist residual": rl_runs/sweep_v1_generalist_residual/sweep.md
      - "RL runs: sweep, v1 generalist orientation": rl_runs/sweep_v1_generalist_orientation/sweep.md
      - "RL runs: sweep, v1 orientation residual": rl_runs/sweep_v1_generalist_residual_orientation/sweep.md
hooks:
  - scripts/mkdocs_hooks.py
markdown_extensions:
  - tables
  - admonition
  - toc: {permalink: true}
  - pymdownx.superfences
plugins:
  - search
  # the tutorials as pages with their outputs (committed executed: scripts/make_notebooks.py
  # --execute; the test suite runs them again with nbmake)
  - mkdocs-jupyter:
      execute: false
      include: ["notebooks/*.ipynb"]
      include_source: true
  - mkdocstrings:
      handlers:
        python:
          paths: [.]
          options:
            show_source: false
            docstring_style: google
            show_root_heading: true
validation:
  links:
    not_found: warn
    absolute_links: warn
    unrecognized_links: warn
