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

from pathlib import Path
from typing import Any

import numpy as np

from swm_gym.files.atomic import atomic_write, write_json

__all__ = [
    "FORMAT",
    "LSTM_DEFAULTS",
    "POLICY_CLASSES",
    "checkpoint_state",
    "expected_shapes",
    "load_checkpoint_state",
    "load_policy",
    "policy_spec",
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
    """Write ``stem.pt`` (weights) and ``stem.json`` (metadata with the policy spec), each
    atomically, the metadata last (an agent exists once its ``.json`` does)."""
    import torch

    stem = Path(stem)
    state = model.policy.state_dict()
    atomic_write(stem.with_suffix(".pt"), lambda f: torch.save(state, f))
    full = {**meta, "format": FORMAT, "policy": policy_spec(model, policy_kwargs)}
    write_json(stem.with_suffix(".json"), full)
    return [stem.with_suffix(".pt"), stem.with_suffix(".json")]


def _int(v: Any, what: str, where: str, hi: int) -> int:
    if isinstance(v, bool) or not isinstance(v, int | np.integer) or not 1 <= v <= hi:
        raise ValueError(f"{where}: malformed policy spec: {what} must be an integer in [1, {hi}]")
    return int(v)


def expected_shapes(spec: dict, where: str) -> dict[str, tuple[int, ...]]:
    """The weight shapes that ``spec`` declares (the MLP, its heads, the log std, and the
    actor LSTM), from the spec alone: checked against the weights before any network is
    built, so a spec that does not fit its file costs nothing (an 8192-wide ``net_arch``
    once spent 206 s building before the mismatch showed)."""
    try:
        high = np.asarray(spec["observation_high"], dtype=np.float64)
        act_dim = _int(spec["action_dim"], "action_dim", where, 1 << 10)
        arch = spec["net_arch"]
    except (KeyError, TypeError, ValueError) as e:
        raise ValueError(f"{where}: malformed policy spec: {type(e).__name__}: {e}") from None
    if high.ndim != 1 or not 1 <= high.size <= 1 << 16 or not np.all(np.isfinite(high)):
        raise ValueError(f"{where}: malformed policy spec: observation_high must be finite numbers")
    if not isinstance(arch, list) or not 1 <= len(arch) <= 16:
        raise ValueError(f"{where}: malformed policy spec: net_arch must be a list of 1-16 sizes")
    arch = [_int(n, "net_arch entries", where, 1 << 16) for n in arch]
    obs_dim = high.size
    shapes: dict[str, tuple[int, ...]] = {"log_std": (act_dim,)}
    prev = obs_dim
    if spec.get("class") == "RecurrentActorCriticPolicy":
        lstm = spec.get("lstm") or {}
        h = _int(lstm.get("lstm_hidden_size"), "lstm_hidden_size", where, 1 << 14)
        _int(lstm.get("n_lstm_layers"), "n_lstm_layers", where, 16)
        shapes |= {
            "lstm_actor.weight_ih_l0": (4 * h, obs_dim),
            "lstm_actor.weight_hh_l0": (4 * h, h),
        }
        prev = h
    for j, n in enumerate(arch):
        for net in ("policy_net", "value_net"):
            shapes[f"mlp_extractor.{net}.{2 * j}.weight"] = (n, prev)
            shapes[f"mlp_extractor.{net}.{2 * j}.bias"] = (n,)
        prev = n
    shapes |= {"action_net.weight": (act_dim, prev), "value_net.weight": (1, prev)}
    return shapes


def _check_weights(state: Any, spec: dict, weights: Path, where: str) -> None:
    if not isinstance(state, dict) or not all(hasattr(v, "shape") for v in state.values()):
        raise ValueError(f"{where}: {weights} does not hold a policy state_dict")
    for key, shape in expected_shapes(spec, where).items():
        got = tuple(state[key].shape) if key in state else None
        if got != shape:
            raise ValueError(
                f"{where}: the metadata's policy spec does not fit {weights}: {key} is "
                f"{got}, the spec declares {shape}"
            )
    n_layers = len(spec["net_arch"])
    extra = [k for k in state if k.startswith("mlp_extractor.policy_net.")
             and int(k.split(".")[2]) // 2 >= n_layers]  # fmt: skip
    if extra:
        raise ValueError(
            f"{where}: {weights} has more layers than the spec's net_arch ({extra[0]})"
        )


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
        state = torch.load(weights, map_location="cpu", weights_only=True)
    except Exception as e:  # torch raises many kinds for bad or truncated files
        raise ValueError(
            f"{where}: cannot load weights {weights}: {type(e).__name__}: {e}"
        ) from None
    _check_weights(state, spec, weights, where)  # before any network is built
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
        policy.load_state_dict(state)
    except Exception as e:  # torch raises many kinds for mismatched state dicts
        msg = " ".join(str(e).split())[:300]
        raise ValueError(
            f"{where}: weights {weights} do not fit: {type(e).__name__}: {msg}"
        ) from None
    policy.set_training_mode(False)
    return policy


def checkpoint_state(model: Any) -> dict:
    """Weights, optimizer and torch RNG state of a PPO model (saved with ``torch.save``,
    read back with weights_only=True by :func:`load_checkpoint_state`)."""
    import torch

    return {
        "policy": model.policy.state_dict(),
        "optimizer": model.policy.optimizer.state_dict(),
        "torch_rng": torch.get_rng_state(),
    }


def load_checkpoint_state(model: Any, path: Path) -> None:
    """Restore what :func:`save_checkpoint_state` wrote into ``model`` (same architecture)."""
    import torch

    try:
        state = torch.load(path, map_location="cpu", weights_only=True)
        model.policy.load_state_dict(state["policy"])
        model.policy.optimizer.load_state_dict(state["optimizer"])
        torch.set_rng_state(state["torch_rng"])
    except Exception as e:  # torch raises many kinds for bad or mismatched files
        msg = " ".join(str(e).split())[:300]
        raise ValueError(f"resume: cannot load {path}: {type(e).__name__}: {msg}") from None
