"""Experiments on top of the envs and controllers: scenarios, the one evaluation harness,
metrics, reports, ``swm-gym reproduce`` and ``swm-gym bench``.

- :mod:`~swm_gym.experiments.scenarios`: evaluation scenarios (package data, YAML)
- :mod:`~swm_gym.experiments.policies`: the policy protocol, ``spin-only``, SB3 models, the
  registry the RL package fills
- :mod:`~swm_gym.experiments.harness`: seeded rollouts of every policy on the same episodes
- :mod:`~swm_gym.experiments.metrics`: per-episode metrics and their summary
- :mod:`~swm_gym.experiments.report`: results.json / results.md / plots
- :mod:`~swm_gym.experiments.reproduce`: the paper's tables and figures
- :mod:`~swm_gym.experiments.bench`: throughput against Pendulum-v1
"""
