"""Agents in a format that cannot run code on load: policy weights (``NAME.pt``, a torch
state_dict read with ``torch.load(weights_only=True)``) plus JSON metadata (``NAME.json``)
from which the policy network is rebuilt.

An SB3 ``.zip`` unpickles its ``:serialized:`` entries (cloudpickle) on load, so a crafted
zip runs arbitrary code; this package loads a zip only when asked explicitly
(``trust_pickle=True``, ``--trust-pickle``; docs/reliability.md). The ``policy`` entry of the
metadata is what the rebuild needs: the policy class (SB3's ActorCriticPolicy, or
sb3-contrib's RecurrentActorCriticPolicy with its ``lstm`` arguments), the observation bounds,
the action size, the network and its activation, the initial log std and ortho_init (ignored
once the weights are loaded).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

__all__ = [
    "FORMAT",
    "LSTM_DEFAULTS",
    "POLICY_CLASSES",
    "load_checkpoint_state",
    "load_policy",
    "policy_spec",
    "save_checkpoint_state",
    "save_policy",
]

FORMAT = "swm-agent-v1"
ACTIVATIONS = ("tanh", "relu")


def _activation(name: str):
    import torch

    if name not in ACTIVATIONS:
        raise ValueError(f"policy.activation_fn: must be one of {ACTIVATIONS}, got {name!r}")
    return {"tanh": torch.nn.Tanh, "relu": torch.nn.ReLU}[name]


POLICY_CLASSES = ("ActorCriticPolicy", "RecurrentActorCriticPolicy")
# sb3-contrib's RecurrentActorCriticPolicy: its LSTM's arguments and their defaults
LSTM_DEFAULTS = {
    "lstm_hidden_size": 256,
    "n_lstm_layers": 1,
    "shared_lstm": False,
    "enable_critic_lstm": True,
}


def policy_spec(model: Any, policy_kwargs: dict) -> dict:
    """The metadata entry that rebuilds ``model.policy`` (an SB3 ActorCriticPolicy, or
    sb3-contrib's RecurrentActorCriticPolicy with its LSTM's arguments)."""
    obs = model.observation_space
    cls = type(model.policy).__name__
    spec = {
        "class": "RecurrentActorCriticPolicy" if "Recurrent" in cls else "ActorCriticPolicy",
        "observation_high": np.asarray(obs.high, dtype=float).tolist(),
        "action_dim": int(model.action_space.shape[0]),
        "net_arch": list(policy_kwargs.get("net_arch", [64, 64])),
        "activation_fn": str(policy_kwargs.get("activation_fn", "tanh")),
        "log_std_init": float(policy_kwargs.get("log_std_init", 0.0)),
        "ortho_init": bool(policy_kwargs.get("ortho_init", True)),
    }
    if spec["class"] == "RecurrentActorCriticPolicy":
        spec["lstm"] = {k: policy_kwargs.get(k, v) for k, v in LSTM_DEFAULTS.items()}
    return spec


def save_policy(model: Any, stem: Path, meta: dict, policy_kwargs: dict) -> list[Path]:
    """Write ``stem.pt`` (weights) and ``stem.json`` (metadata with the policy spec)."""
    import torch

    stem = Path(stem)
    torch.save(model.policy.state_dict(), stem.with_suffix(".pt"))
    full = {**meta, "format": FORMAT, "policy": policy_spec(model, policy_kwargs)}
    stem.with_suffix(".json").write_text(json.dumps(full, indent=1, default=str) + "\n")
    return [stem.with_suffix(".pt"), stem.with_suffix(".json")]


def load_policy(weights: Path, meta: dict, where: str):
    """The SB3 policy of ``weights`` rebuilt from ``meta["policy"]``; ValueError naming the
    problem (missing or malformed spec, weights that do not fit it, a corrupt file)."""
    import gymnasium as gym
    import torch
    from stable_baselines3.common.policies import ActorCriticPolicy

    spec = meta.get("policy")
    if meta.get("format") != FORMAT or not isinstance(spec, dict):
        raise ValueError(f"{where}: metadata is not in the {FORMAT} format (no 'policy' entry)")
    cls_name = spec.get("class", "ActorCriticPolicy")
    if cls_name not in POLICY_CLASSES:
        raise ValueError(f"{where}: policy class must be one of {POLICY_CLASSES}, got {cls_name!r}")
    cls: Any = ActorCriticPolicy
    extra: dict[str, Any] = {}
    if cls_name == "RecurrentActorCriticPolicy":
        try:
            from sb3_contrib.common.recurrent.policies import RecurrentActorCriticPolicy
        except ImportError:
            raise ValueError(
                f"{where}: a recurrent agent needs sb3-contrib (in the train extra)"
            ) from None
        cls = RecurrentActorCriticPolicy
        lstm = spec.get("lstm")
        if not isinstance(lstm, dict) or set(lstm) != set(LSTM_DEFAULTS):
            raise ValueError(
                f"{where}: malformed policy spec: 'lstm' needs {sorted(LSTM_DEFAULTS)}"
            )
        extra = {k: type(v)(lstm[k]) for k, v in LSTM_DEFAULTS.items()}  # int or bool
    try:
        high = np.asarray(spec["observation_high"], dtype=np.float32)
        act_dim = int(spec["action_dim"])
        arch = [int(n) for n in spec["net_arch"]]
        policy = cls(
            gym.spaces.Box(-high, high, dtype=np.float32),
            gym.spaces.Box(-1.0, 1.0, (act_dim,), np.float32),
            lr_schedule=lambda _: 0.0,
            net_arch=arch,
            activation_fn=_activation(spec["activation_fn"]),
            log_std_init=float(spec["log_std_init"]),
            ortho_init=bool(spec.get("ortho_init", True)),
            **extra,
        )
    except (KeyError, TypeError, ValueError) as e:
        raise ValueError(f"{where}: malformed policy spec: {e}") from None
    try:
        state = torch.load(weights, map_location="cpu", weights_only=True)
        policy.load_state_dict(state)
    except Exception as e:  # torch raises many kinds for bad or mismatched files
        raise ValueError(f"{where}: cannot load weights {weights}: {type(e).__name__}: {e}") from e
    policy.set_training_mode(False)
    return policy


def save_checkpoint_state(model: Any, path: Path) -> None:
    """Weights, optimizer and torch RNG state of a PPO model (``path``: a .pt file read back
    with weights_only=True)."""
    import torch

    torch.save(
        {
            "policy": model.policy.state_dict(),
            "optimizer": model.policy.optimizer.state_dict(),
            "torch_rng": torch.get_rng_state(),
        },
        path,
    )


def load_checkpoint_state(model: Any, path: Path) -> None:
    """Restore what :func:`save_checkpoint_state` wrote into ``model`` (same architecture)."""
    import torch

    try:
        state = torch.load(path, map_location="cpu", weights_only=True)
        model.policy.load_state_dict(state["policy"])
        model.policy.optimizer.load_state_dict(state["optimizer"])
        torch.set_rng_state(state["torch_rng"])
    except Exception as e:  # torch raises many kinds for bad or mismatched files
        raise ValueError(f"resume: cannot load {path}: {type(e).__name__}: {e}") from e
