"""RL baselines for swm-gym (needs the ``train`` extra: torch and stable-baselines3).

``baselines.agents``: the agent kinds, their preprocessing and the evaluation policy;
``baselines.train``: ``swm-gym train``; ``baselines/pretrained/``: the shipped agents.
"""
