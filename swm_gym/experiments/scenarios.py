"""Evaluation scenarios: YAML files with the keys of :class:`Scenario` (unknown keys are
errors). Named scenarios are package data (``swm_gym/data/scenarios/NAME.yaml``, read with
``importlib.resources``, so an installed wheel serves them); any other YAML file is loaded by
path. A new scenario is one YAML file there.
"""

from __future__ import annotations

import contextlib
import dataclasses
import math
import warnings
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

import gymnasium as gym

import swm_gym
from swm_gym.envs.config import task_config
from swm_gym.files.readers import parse_yaml

__all__ = ["Scenario", "env_kwargs", "load_scenario", "named_env_ids", "scenario_names"]


@dataclass(frozen=True)
class Scenario:
    """An evaluation scenario (YAML keys).

    Attributes:
        name: identifier (defaults to the file's stem).
        env_id: a registered SWM env id.
        env_kwargs: env options (docs/envs.md); ``horizon_steps`` defaults to episode_steps.
        external_torque: a constant stator-frame torque [N m] replacing the drawn ones.
        episode_steps: control periods per episode.
        steady_window_s: the final window of the steady-state metrics [s].
        settle_band_deg: the settling band [deg].
    """

    name: str
    env_id: str = "SWM-v1"
    env_kwargs: dict = field(default_factory=dict)
    external_torque: tuple[float, float, float] | None = None
    episode_steps: int = 2000
    steady_window_s: float = 1.0
    settle_band_deg: float = 0.1

    def __post_init__(self) -> None:
        if self.external_torque is not None:
            t = tuple(float(v) for v in self.external_torque)
            if len(t) != 3 or not all(math.isfinite(v) for v in t):
                raise ValueError("external_torque: must be three finite numbers [N m]")
            object.__setattr__(self, "external_torque", t)
        if not (isinstance(self.episode_steps, int) and self.episode_steps > 0):
            raise ValueError("episode_steps: must be a positive int")
        for key in ("steady_window_s", "settle_band_deg"):
            v = getattr(self, key)
            if not (isinstance(v, int | float) and math.isfinite(v) and v > 0):
                raise ValueError(f"{key}: must be a finite number > 0, got {v!r}")
        if not isinstance(self.env_kwargs, dict):
            raise ValueError(f"env_kwargs: must be a mapping, got {type(self.env_kwargs).__name__}")
        try:
            spec = gym.spec(self.env_id)
        except gym.error.Error:
            raise ValueError(
                f"env_id: unknown {self.env_id!r}; SWM ids: {sorted(swm_gym.ENV_IDS)}"
            ) from None
        if self.env_id not in swm_gym.ENV_IDS:
            raise ValueError(f"env_id: {spec.id!r} is not an SWM env; use one of {swm_gym.ENV_IDS}")
        # the env options, validated now (not after a long run): unknown keys, bad values
        cfg = task_config(self.env_kwargs | {"horizon_steps": self.episode_steps})
        episode_s = self.episode_steps * cfg.params.timing.control_period
        if self.steady_window_s > episode_s + 1e-12:
            raise ValueError(
                f"steady_window_s: {self.steady_window_s} s is longer than the episode "
                f"({self.episode_steps} steps = {episode_s:g} s)"
            )


def _package_dir():
    return resources.files("swm_gym").joinpath("data/scenarios")


def scenario_names() -> list[str]:
    """The named scenarios shipped with the package."""
    return sorted(p.name[:-5] for p in _package_dir().iterdir() if p.name.endswith(".yaml"))


def load_scenario(name_or_path: str) -> Scenario:
    """A scenario by name (package data) or by path to a YAML file."""
    p = Path(name_or_path)
    if p.suffix in (".yaml", ".yml") or len(p.parts) > 1:
        if not p.is_file():
            raise ValueError(f"scenario: no such file {name_or_path!r}")
        text, where, stem = p.read_text(), str(p), p.stem
    else:
        res = _package_dir().joinpath(f"{name_or_path}.yaml")
        if not res.is_file():
            raise ValueError(f"scenario: {name_or_path!r} not found; known: {scenario_names()}")
        text, where, stem = res.read_text(), f"scenario {name_or_path}", name_or_path
    data: Any = parse_yaml(text, where) or {}
    if not isinstance(data, dict):
        raise ValueError(f"{where}: must be a mapping")
    fields = {f.name for f in dataclasses.fields(Scenario)}
    unknown = set(data) - fields
    if unknown:
        raise ValueError(
            f"{where}: unknown scenario key(s) {sorted(unknown)}; allowed: {sorted(fields)}"
        )
    data.setdefault("name", stem)
    try:
        return Scenario(**data)
    except (ValueError, TypeError) as e:
        raise ValueError(f"{where}: {e}") from None


def env_kwargs(sc: Scenario) -> dict:
    """The env options of a scenario (horizon_steps defaulting to its episode length)."""
    kw = dict(sc.env_kwargs)
    kw.setdefault("horizon_steps", sc.episode_steps)
    if "target_deg" in kw and kw["target_deg"] is not None:
        kw["target_deg"] = tuple(kw["target_deg"])
    return kw


@contextlib.contextmanager
def named_env_ids():
    """A block that makes a scenario's envs: a scenario names its env id on purpose (the v0
    ids keep their recorded results), so Gymnasium's "out of date" notice is not shown."""
    with warnings.catch_warnings():
        warnings.filterwarnings(
            "ignore",
            message=r".*The environment SWM\S*-v0 is out of date",
            category=DeprecationWarning,
        )
        yield
