"""swm_baselines: RL agents for SWM-v0 (stable-baselines3 PPO), installed from the
``baselines/`` folder under this name of its own.

``swm_baselines.agents``: the agent kinds, their preprocessing and the evaluation policy;
``swm_baselines.train``: ``swm-gym train``; ``swm_baselines.registry``: the agent provider
registered with the harness (entry-point group ``swm_gym.agents``); ``pretrained/``: the
shipped agents. Needs the ``train`` extra (torch, stable-baselines3); the registry does not.
"""
