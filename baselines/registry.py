"""The agent provider this package registers with the harness (entry-point group
``swm_gym.agents``, see pyproject.toml): the shipped agents' names, found without importing
torch, and a loader that imports the RL stack only when an agent is loaded. swm_gym never
imports this package; it asks the registry (swm_gym.experiments.policies).
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path
from typing import Any

__all__ = ["PRETRAINED", "PROVIDER", "Provider", "pretrained_names"]

PRETRAINED = Path(str(resources.files("swm_baselines").joinpath("pretrained")))


def pretrained_names() -> list[str]:
    """Shipped agents: ``pretrained/NAME.pt`` (weights, safe format) with its ``NAME.json``."""
    return sorted(p.stem for p in PRETRAINED.glob("*.json") if p.with_suffix(".pt").exists())


class Provider:
    """swm_gym.experiments.policies.AgentProvider for the shipped PPO agents."""

    def names(self) -> list[str]:
        return pretrained_names()

    def load(self, name_or_path: str, scenario: Any = None, trust_pickle: bool = False) -> Any:
        try:
            from swm_baselines.agents import load_agent
        except ImportError as e:
            raise ValueError(
                f"agent {name_or_path!r}: RL agents need the train extra (torch, "
                f"stable-baselines3): {e}"
            ) from e
        return load_agent(name_or_path, scenario, trust_pickle=trust_pickle)


PROVIDER = Provider()
