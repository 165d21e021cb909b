"""Policies the harness runs, and how they are found by name.

The :class:`Policy` protocol is functional, as the controllers are: ``init_state(num_envs)``
gives the memory of a batch, ``act(obs, state) -> (actions, state)`` maps observations
(B, obs_dim) to actions (B, act_dim) in [-1, 1], and an optional ``restart(state, idx)`` starts
new episodes in some envs. An optional ``env_overrides`` dict names the env options the policy
needs (``action_mode``, ``observation_mode``); the harness applies them on top of the
scenario's, which changes neither the seeds nor the disturbance draws.

Names: ``spin-only``, the controllers of :data:`swm_gym.control.registry.CONTROLLERS`,
``sb3:PATH.zip`` (any SB3 PPO file) and the agents of the providers registered in the
``swm_gym.agents`` entry-point group (the RL package, ``swm_baselines``, registers its shipped
agents and ``agent:PATH.zip`` there). The library never imports the RL package: it asks the
registry.
"""

from __future__ import annotations

from importlib.metadata import entry_points
from pathlib import Path
from typing import Any, Protocol

import gymnasium as gym
import numpy as np

import swm_gym  # noqa: F401  (registers the ids)
from swm_gym.control.context import context_from_env
from swm_gym.control.registry import CONTROLLERS
from swm_gym.experiments.scenarios import Scenario, env_kwargs, named_env_ids

__all__ = [
    "AGENT_ENTRY_POINT_GROUP",
    "AgentProvider",
    "Policy",
    "SB3Policy",
    "SpinOnly",
    "agent_providers",
    "load_sb3_policy",
    "make_policies",
    "policy_names",
    "pretrained_agents",
    "register_agent_provider",
]

AGENT_ENTRY_POINT_GROUP = "swm_gym.agents"


class Policy(Protocol):
    """Batched policy with explicit state (see the module docstring)."""

    name: str

    def init_state(self, num_envs: int) -> Any: ...

    def act(self, obs: np.ndarray, state: Any) -> tuple[np.ndarray, Any]: ...


class AgentProvider(Protocol):
    """What an RL package registers: its shipped agents' names (cheap: no torch import) and a
    loader for a name or an ``agent:PATH``."""

    def names(self) -> list[str]: ...

    def load(
        self, name_or_path: str, scenario: Scenario | None, trust_pickle: bool = False
    ) -> Policy: ...


_PROVIDERS: dict[str, AgentProvider] = {}
_DISCOVERED = False


def register_agent_provider(name: str, provider: AgentProvider) -> None:
    """Register an agent provider by hand (the entry-point group does it for installed ones)."""
    _PROVIDERS[name] = provider


def agent_providers() -> dict[str, AgentProvider]:
    """The registered providers (entry points of ``swm_gym.agents`` loaded on first use)."""
    global _DISCOVERED
    if not _DISCOVERED:
        for ep in entry_points(group=AGENT_ENTRY_POINT_GROUP):
            _PROVIDERS.setdefault(ep.name, ep.load())
        _DISCOVERED = True
    return _PROVIDERS


def pretrained_agents() -> list[str]:
    """Names of the shipped RL agents of every provider."""
    return sorted(n for p in agent_providers().values() for n in p.names())


class SpinOnly:
    """The switching controller alone: zero inclination action (a baseline)."""

    name = "spin-only"

    def __init__(self, action_dim: int = 2):
        self.action_dim = action_dim

    def init_state(self, num_envs: int) -> tuple:
        return ()

    def act(self, obs: np.ndarray, state: tuple) -> tuple[np.ndarray, tuple]:
        return np.zeros((obs.shape[0], self.action_dim)), state


class SB3Policy:
    """Adapter: a stable-baselines3 model as a batched :class:`Policy` (deterministic)."""

    def __init__(self, model: Any, name: str = "sb3"):
        self.model = model
        self.name = name

    def init_state(self, num_envs: int) -> tuple:
        return ()

    def act(self, obs: np.ndarray, state: tuple) -> tuple[np.ndarray, tuple]:
        action, _ = self.model.predict(obs, deterministic=True)
        return np.asarray(action, dtype=float).reshape(obs.shape[0], -1), state


PICKLE_WARNING = (
    "an SB3 .zip is unpickled on load, which runs whatever code the file carries (a crafted "
    "file runs arbitrary code); load it only if you trust its source: pass --trust-pickle "
    "(trust_pickle=True)"
)


SB3_ALGOS = ("PPO", "A2C", "SAC", "TD3", "DDPG", "DQN")  # sb3-contrib's by name too


def sb3_algorithm(path: str) -> str:
    """The SB3 algorithm that saved a model zip, read from the zip's JSON (nothing unpickled):
    the policy class's module (actor-critic, SAC, TD3, DQN) and the algorithm's own
    hyperparameters (PPO's clip range, DDPG's single-step policy delay)."""
    import json
    import zipfile

    try:
        with zipfile.ZipFile(path) as z:
            data = json.loads(z.read("data"))
    except (OSError, KeyError, ValueError, zipfile.BadZipFile) as e:
        raise ValueError(f"cannot load SB3 model {path!r}: {type(e).__name__}: {e}") from e
    pc = data.get("policy_class")
    module = pc.get("__module__", "") if isinstance(pc, dict) else ""
    if ".sac." in module:
        return "SAC"
    if ".td3." in module:
        noise = data.get("target_policy_noise")
        return "DDPG" if data.get("policy_delay") == 1 and noise == 0.0 else "TD3"
    if ".dqn." in module:
        return "DQN"
    if "common.policies" in module:
        return "PPO" if "clip_range" in data else "A2C"
    raise ValueError(
        f"sb3:{path}: cannot tell which algorithm saved it (policy module {module!r}); name it: "
        f"sb3:ALGO:PATH with ALGO one of {', '.join(SB3_ALGOS)} or an sb3-contrib algorithm"
    )


def load_sb3_policy(path: str, name: str | None = None, trust_pickle: bool = False) -> SB3Policy:
    """An SB3 model file as a policy: ``PATH`` (the algorithm read from the zip) or
    ``ALGO:PATH`` (any SB3 or sb3-contrib algorithm by name, e.g. ``SAC:model.zip``); a clear
    ValueError for a missing extra, an unknown algorithm or a bad file. Refused unless
    ``trust_pickle`` (see PICKLE_WARNING)."""
    algo, sep, rest = path.partition(":")
    if sep and not Path(path).is_file():  # ALGO:PATH
        path = rest
    else:
        algo = ""
    if not trust_pickle:
        raise ValueError(f"sb3:{path}: {PICKLE_WARNING}")
    try:
        import stable_baselines3 as sb3
    except ImportError as e:
        raise ValueError("sb3 policies need the train extra (stable-baselines3)") from e
    if not Path(path).is_file():
        raise ValueError(f"cannot load SB3 model {path!r}: no such file")
    algo = algo or sb3_algorithm(path)
    cls = _sb3_class(sb3, algo)
    try:
        model = cls.load(path, device="cpu")
    except Exception as e:  # SB3 raises many kinds (zip, pickle, key) for bad files
        raise ValueError(
            f"cannot load SB3 model {path!r} as {algo}: {type(e).__name__}: {e}"
        ) from e
    return SB3Policy(model, name=name or Path(path).stem)


def _sb3_class(sb3: Any, algo: str) -> Any:
    for mod in (sb3, "sb3_contrib"):
        if isinstance(mod, str):
            try:
                import importlib

                mod = importlib.import_module(mod)
            except ImportError:
                continue
        classes = {
            n.upper(): c
            for n in dir(mod)
            if isinstance(c := getattr(mod, n), type) and hasattr(c, "load")
        }
        if algo.upper() in classes:
            return classes[algo.upper()]
    raise ValueError(
        f"sb3: unknown algorithm {algo!r}; SB3's: {', '.join(SB3_ALGOS)} (sb3-contrib's if "
        "installed)"
    )


def policy_names() -> list[str]:
    """The names :func:`make_policies` accepts (besides ``sb3:PATH.zip``, ``agent:PATH``)."""
    return ["spin-only", *CONTROLLERS, *pretrained_agents()]


def _load_agent(name_or_path: str, scenario: Scenario, trust_pickle: bool = False) -> Policy:
    providers = agent_providers()
    if not providers:
        raise ValueError(
            f"agent {name_or_path!r}: no RL agent provider is installed (the train extra: "
            "torch, stable-baselines3, and the swm_baselines package)"
        )
    for prov in providers.values():
        if name_or_path in prov.names() or name_or_path.endswith((".zip", ".pt")):
            return prov.load(name_or_path, scenario, trust_pickle=trust_pickle)
    raise ValueError(f"agent {name_or_path!r}: unknown; shipped: {pretrained_agents()}")


def make_policies(
    spec: str | list[str], scenario: Scenario, trust_pickle: bool = False
) -> list[Policy]:
    """Policies by name for ``scenario``. A controller gets the nominal model and the public
    task options of the scenario's env (with its own ``env_overrides``), nothing else.
    ``trust_pickle`` allows pickled SB3 zips (``sb3:PATH``, ``agent:PATH.zip``). An entry
    may also be your own policy: a callable ``factory(scenario) -> Policy`` (called per
    scenario, so that it can read the scenario's env; docs/notebooks/02_your_controller)."""
    with named_env_ids():
        return _make_policies(spec, scenario, trust_pickle)


def _make_policies(
    spec: str | list[str], scenario: Scenario, trust_pickle: bool = False
) -> list[Policy]:
    """The policies of :func:`make_policies` (made with the notice off)."""
    names = [s.strip() for s in spec.split(",")] if isinstance(spec, str) else list(spec)
    names = [n for n in names if n]
    if not names:
        raise ValueError("policies: give at least one policy")
    if len(set(names)) != len(names):
        raise ValueError(f"policies: duplicate names in {names}")
    out: list[Policy] = []
    for name in names:
        if callable(name):  # your own policy: a factory of the scenario
            pol = name(scenario)
            if not (isinstance(getattr(pol, "name", None), str) and hasattr(pol, "act")):
                raise ValueError(f"policy factory {name!r}: must return a Policy (name, act)")
            out.append(pol)
        elif name == "spin-only":
            env = gym.make(scenario.env_id, **env_kwargs(scenario))
            out.append(SpinOnly(env.unwrapped.cfg.action_dim))  # type: ignore[attr-defined]
            env.close()
        elif name in CONTROLLERS:
            spec_ = CONTROLLERS[name]
            env = gym.make(scenario.env_id, **{**env_kwargs(scenario), **spec_.env_overrides})
            out.append(spec_.factory(context_from_env(env), name))
            env.close()
        elif name.startswith("sb3:"):
            out.append(load_sb3_policy(name[4:], trust_pickle=trust_pickle))
        elif name.startswith("agent:") or name in pretrained_agents():
            out.append(_load_agent(name.removeprefix("agent:"), scenario, trust_pickle))
        elif name.startswith("seeds:"):
            out += seed_group(name[6:], scenario, trust_pickle)
        else:
            raise ValueError(
                f"unknown policy {name!r}; available: {', '.join(policy_names())}, "
                "sb3:[ALGO:]PATH.zip, agent:PATH.pt, seeds:[NAME=]DIR"
            )
    return out


def seed_group(spec: str, scenario: Scenario, trust_pickle: bool = False) -> list[Policy]:
    """``seeds:[NAME=]DIR``: the agents ``DIR/seed_S/model.pt`` (the runs of one training
    configuration over seeds, e.g. a sweep's ``trials/CONFIG``), named ``NAME/seed_S``
    (NAME: DIR's folder name by default) and tagged ``seed_group = NAME``: the benchmark
    reports them as one entry over seeds x episodes (swm_gym.experiments.suite)."""
    label, _, folder = spec.rpartition("=")
    root = Path(folder)
    label = label or root.name
    runs = sorted(
        (p for p in root.glob("seed_*") if (p / "model.pt").is_file()),
        key=lambda p: (len(p.name), p.name),
    )
    if not runs:
        raise ValueError(f"seeds:{spec}: no seed_*/model.pt under {root}")
    pols = []
    for run in runs:
        pol = _load_agent(str(run / "model.pt"), scenario, trust_pickle)
        pol.name = f"{label}/{run.name}"
        pol.seed_group = label  # type: ignore[attr-defined]
        pols.append(pol)
    return pols
