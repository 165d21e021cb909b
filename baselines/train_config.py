"""The training config, declared once: :class:`TrainConfig` (a frozen dataclass, CleanRL-style;
each field an option with its type, unit, default, range and meaning, swm_gym.envs.options),
its YAML loader (:func:`load_config`) and the ``swm-gym train`` flags generated from it
(:func:`add_flags`, :func:`flag_overrides`). docs/rl.md, "Training config", is its table
(``python scripts/docs_tables.py`` rewrites it; tests/test_options.py checks it).

The YAML is RL-Zoo style: one top-level key, the env id, whose mapping holds the options;
unknown keys are errors. A flag overrides the file's value (``--n-timesteps 50000``).
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import shlex
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from swm_baselines.features import check_features
from swm_gym.control.registry import CONTROLLERS
from swm_gym.envs.config import task_config
from swm_gym.envs.options import check_options, option, option_specs
from swm_gym.experiments.scenarios import scenario_names
from swm_gym.files.readers import load_yaml, parse_yaml

__all__ = [
    "AGENT_KINDS",
    "DEFAULTS",
    "ORIENTATION_KINDS",
    "RESIDUAL_KINDS",
    "TRAIN_ENV_IDS",
    "TrainConfig",
    "add_flags",
    "env_kwargs",
    "flag_overrides",
    "flags_text",
    "load_config",
    "part_kwargs",
]

AGENT_KINDS = ("ppo", "residual", "orientation", "residual_orientation")  # swm_baselines.agents
RESIDUAL_KINDS = ("residual", "residual_orientation")
ORIENTATION_KINDS = ("orientation", "residual_orientation")
ALGORITHMS = {"ppo": "MlpPolicy", "recurrent_ppo": "MlpLstmPolicy"}  # algorithm: its policy
POLICY_KWARGS = {"net_arch", "log_std_init", "activation_fn", "ortho_init"}
# RecurrentPPO's LSTM (sb3-contrib's RecurrentActorCriticPolicy): allowed with it only
LSTM_KWARGS = {"lstm_hidden_size", "n_lstm_layers", "shared_lstm", "enable_critic_lstm"}
ACTIVATIONS = ("tanh", "relu")
# the env ids a config may train on (the shipped agents: v0; docs/envs.md, "Versions")
TRAIN_ENV_IDS = ("SWM-v0", "SWMTrack-v0", "SWM-v1", "SWMTrack-v1")
_POLICY_DEFAULTS = {"net_arch": [128, 128], "log_std_init": -1.0, "activation_fn": "tanh"}
_BOOL = (False, True)
# sizes past these are typos, not runs (n_envs: the native batch; 1e10 steps: months here)
MAX_TIMESTEPS = 10**10


@dataclass(frozen=True)
class TrainConfig:
    """The options of ``swm-gym train`` (module doc)."""

    agent: str = option(
        "ppo", unit="-", doc="the agent kind (swm_baselines.agents)", choices=AGENT_KINDS
    )
    algorithm: str = option(
        "ppo",
        unit="-",
        doc="SB3's PPO, or sb3-contrib's RecurrentPPO (an LSTM policy: memory instead of a frame "
        "stack)",
        choices=tuple(ALGORITHMS),
    )
    env_kwargs: dict = option(
        unit="-",
        doc="env options (docs/envs.md, Options); the action and observation modes are the "
        "agent kind's",
        free=True,
        default_doc="`{}`",
        default_factory=dict,
    )
    env_mixture: list = option(
        unit="-",
        doc="the training distribution as a mixture: env-option mappings, each applied over "
        "env_kwargs to an equal share of the n_envs",
        free=True,
        default_doc="`[]` (every env runs env_kwargs)",
        default_factory=list,
    )
    n_envs: int = option(
        16, unit="envs", doc="parallel training envs (one native batch per part)", low=1, high=4096
    )
    n_timesteps: int = option(
        1_000_000, unit="env steps", doc="the training budget", low=1, high=MAX_TIMESTEPS
    )
    policy: str = option(
        "MlpPolicy",
        unit="-",
        doc="SB3's policy class; the algorithm's own",
        choices=tuple(ALGORITHMS.values()),
        range_doc='`"MlpPolicy"` (ppo), `"MlpLstmPolicy"` (recurrent_ppo)',
    )
    learning_rate: float = option(3e-4, unit="-", doc="Adam's step size", low=0.0, low_open=True)
    learning_rate_schedule: str = option(
        "constant",
        unit="-",
        doc="the learning rate's schedule (linear: to 0 at n_timesteps)",
        choices=("constant", "linear"),
    )
    target_kl: float | None = option(
        None,
        unit="-",
        doc="PPO's early stop of an update's epochs; None: off",
        low=0.0,
        low_open=True,
        nullable=True,
    )
    n_steps: int = option(
        256, unit="env steps", doc="steps per env per update", low=1, high=1 << 20
    )
    batch_size: int = option(
        1024,
        unit="samples",
        doc="the minibatch; must divide n_steps * n_envs",
        low=1,
        high=1 << 24,
    )
    n_epochs: int = option(10, unit="-", doc="passes over each update's samples", low=1, high=1000)
    gamma: float = option(0.99, unit="-", doc="the discount", low=0.0, high=1.0, low_open=True)
    gae_lambda: float = option(0.95, unit="-", doc="GAE's lambda", low=0.0, high=1.0)
    clip_range: float = option(0.2, unit="-", doc="PPO's clip range", low=0.0, low_open=True)
    ent_coef: float = option(0.0, unit="-", doc="the entropy bonus's weight", low=0.0)
    vf_coef: float = option(0.5, unit="-", doc="the value loss's weight", low=0.0)
    max_grad_norm: float = option(0.5, unit="-", doc="gradient clipping", low=0.0, low_open=True)
    policy_kwargs: dict = option(
        unit="-",
        doc="net_arch (1-16 layers of 1-4096), log_std_init, activation_fn (tanh, relu), "
        "ortho_init; with recurrent_ppo also lstm_hidden_size, n_lstm_layers, shared_lstm, "
        "enable_critic_lstm",
        free=True,
        default_doc=f"`{_POLICY_DEFAULTS}` (keys given override these)",
        default_factory=lambda: dict(_POLICY_DEFAULTS),
    )
    seed: int = option(
        1, unit="-", doc="the run's seed (the training envs' streams spawn from it)", low=0
    )
    frame_stack: int = option(
        1, unit="observations", doc="observations stacked per input", low=1, high=64
    )
    normalize_obs: bool = option(
        False,
        unit="-",
        doc="divide observations by envs.layout's typical magnitudes",
        choices=_BOOL,
    )
    residual_base: str = option(
        "pid",
        unit="-",
        doc="the residual agent's base controller",
        choices=tuple(CONTROLLERS),
        range_doc="a controller of swm_gym.control.registry.CONTROLLERS",
    )
    residual_scale: float = option(
        0.1,
        unit="-",
        doc="the residual's share of the action range (> 0 for a residual agent)",
        low=0.0,
    )
    features: list = option(
        unit="-", doc="learner observation options after the observation (swm_baselines.features)",
        free=True, default_doc="`[]` (the env's observation only)", default_factory=list,
    )  # fmt: skip
    integral_tau: float = option(
        0.05, unit="s", doc="the error_integral feature's leak time", low=0.0, low_open=True
    )
    rate_weight: float = option(
        0.0,
        unit="-",
        doc="the training reward's torque-rate penalty -w mean((a - a_prev)^2) (envs' actions; "
        "from an episode's second step, not on a failure)",
        low=0.0,
    )
    eval_freq: int = option(
        100_000, unit="env steps", doc="steps between periodic evaluations", low=1
    )
    eval_episodes: int = option(
        8, unit="episodes", doc="episodes per evaluation (per scenario)", low=1, high=4096
    )
    eval_seed: int = option(100_000, unit="-", doc="the evaluation's first episode seed", low=0)
    eval_scenario: str = option(
        "random_torques",
        unit="-",
        doc="the periodic evaluation's scenario (without eval_suite)",
        choices=tuple(scenario_names()),
        range_doc="a shipped scenario (`swm-gym list`)",
    )
    eval_suite: str | None = option(
        None,
        unit="-",
        doc="validate on a suite's scenarios of the training env id instead (their mean is logged)",
        free=True,
        nullable=True,
        range_doc="a suite name or YAML path, or None",
    )
    eval_suite_only: str | list | None = option(
        None,
        unit="-",
        doc="only these of the suite's scenarios (patterns, as benchmark --scenarios)",
        free=True,
        nullable=True,
    )
    checkpoint_freq: int = option(250_000, unit="env steps", doc="steps between checkpoints", low=1)
    torch_threads: int = option(1, unit="threads", doc="torch's CPU threads", low=1, high=1024)
    tensorboard: bool = option(
        True, unit="-", doc="SB3's TensorBoard output in DIR/tb", choices=_BOOL
    )
    progress_bar: bool = option(
        True, unit="-", doc="SB3's progress bar (tqdm + rich; off when quiet)", choices=_BOOL
    )

    def __post_init__(self) -> None:
        n = self.n_timesteps  # YAML writes 1e6 as a float: any finite number, then an int
        if isinstance(n, bool) or not isinstance(n, int | float) or not math.isfinite(n):
            raise ValueError(f"n_timesteps: must be a finite number, got {n!r}")
        if not 1 <= n <= MAX_TIMESTEPS:
            raise ValueError(f"n_timesteps: must be in [1, {MAX_TIMESTEPS:.0e}], got {n!r}")
        object.__setattr__(self, "n_timesteps", int(n))
        check_options(self, skip=("n_timesteps",))
        self._check_relations()

    def _check_relations(self) -> None:
        def bad(key: str, allowed: str) -> ValueError:
            return ValueError(f"{key}: must be {allowed}, got {getattr(self, key)!r}")

        if (self.n_steps * self.n_envs) % self.batch_size:
            raise ValueError("batch_size: must divide n_steps * n_envs")
        if self.policy != ALGORITHMS[self.algorithm]:
            raise bad(
                "policy", f"one of {[ALGORITHMS[self.algorithm]]} with algorithm {self.algorithm}"
            )
        if self.agent in RESIDUAL_KINDS and not self.residual_scale > 0:
            raise bad("residual_scale", "> 0 for a residual agent")
        kinds = (
            ("env_kwargs", dict, "a mapping of env options"),
            ("env_mixture", list, "a list of env-option mappings"),
            ("policy_kwargs", dict, "a mapping"),
        )
        if self.policy_kwargs is None:  # an empty YAML key: the defaults
            object.__setattr__(self, "policy_kwargs", {})
        for key, kind, what in kinds:
            if not isinstance(getattr(self, key), kind):
                raise bad(key, what)
        pk = {**_POLICY_DEFAULTS, **(self.policy_kwargs or {})}
        allowed = POLICY_KWARGS | (LSTM_KWARGS if self.algorithm == "recurrent_ppo" else set())
        if set(pk) - allowed:
            extra = (
                " (the LSTM's keys need algorithm: recurrent_ppo)" if set(pk) & LSTM_KWARGS else ""
            )
            raise ValueError(f"policy_kwargs: unknown key(s) {sorted(set(pk) - allowed)}{extra}")
        object.__setattr__(self, "policy_kwargs", pk)
        _check_policy_kwargs(pk)
        bad_modes = {"action_mode", "observation_mode"} & set(self.env_kwargs)
        if bad_modes:
            raise ValueError(f"env_kwargs: {sorted(bad_modes)} are set by the agent kind")
        mix = self.env_mixture
        if not all(isinstance(m, dict) for m in mix):
            raise bad("env_mixture", "a list of env-option mappings")
        if mix and self.n_envs % len(mix):
            raise bad("n_envs", f"a multiple of the {len(mix)} env_mixture parts")
        for i, m in enumerate(mix):
            clash = {"action_mode", "observation_mode"} & set(m)
            if clash:
                raise ValueError(f"env_mixture[{i}]: {sorted(clash)} are set by the agent kind")
        feats = check_features(self.features, self.agent, self.agent in RESIDUAL_KINDS)
        object.__setattr__(self, "features", list(feats))
        if self.eval_suite is None and self.eval_suite_only is not None:
            raise bad("eval_suite_only", "null without an eval_suite")

    def as_dict(self) -> dict[str, Any]:
        """The options as a plain dict (what the trainer and the saved metadata read)."""
        return {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}


def _check_policy_kwargs(pk: dict) -> None:
    arch = pk.get("net_arch")
    ok = isinstance(arch, list) and 1 <= len(arch) <= 16
    if not (ok and all(type(n) is int and 0 < n <= 4096 for n in arch)):
        raise ValueError(
            f"policy_kwargs.net_arch: must be a list of 1-16 ints in [1, 4096], got {arch!r}"
        )
    if pk.get("activation_fn") not in ACTIVATIONS:
        raise ValueError(
            f"policy_kwargs.activation_fn: must be one of {ACTIVATIONS}, got "
            f"{pk.get('activation_fn')!r}"
        )
    lsi = pk.get("log_std_init", -1.0)
    if isinstance(lsi, bool) or not (isinstance(lsi, int | float) and math.isfinite(lsi)):
        raise ValueError(f"policy_kwargs.log_std_init: must be a finite number, got {lsi!r}")
    for key in ("ortho_init", "shared_lstm", "enable_critic_lstm"):
        if key in pk and not isinstance(pk[key], bool):
            raise ValueError(f"policy_kwargs.{key}: must be true or false")
    for key in ("lstm_hidden_size", "n_lstm_layers"):
        if key in pk and not (type(pk[key]) is int and pk[key] >= 1):
            raise ValueError(f"policy_kwargs.{key}: must be a positive integer")
    if pk.get("shared_lstm") and pk.get("enable_critic_lstm", True):
        raise ValueError(
            "policy_kwargs.shared_lstm: true needs enable_critic_lstm: false (sb3-contrib)"
        )


DEFAULTS: dict[str, Any] = TrainConfig().as_dict()  # every option's default, by name


def _says(p: Path, e: ValueError) -> ValueError:
    # "key: must ..." -> "FILE: key must ...": the file first, the option next
    key, _, rest = str(e).partition(": ")
    return ValueError(f"{p}: {key} {rest}" if rest else f"{p}: {e}")


def load_config(
    path: str | Path, overrides: dict[str, Any] | None = None
) -> tuple[str, dict[str, Any]]:
    """(env id, config with defaults filled in, as a dict) of a YAML file and the flags'
    ``overrides``; ValueError naming the file and any bad key or value."""
    p = Path(path)
    if not p.is_file():
        raise ValueError(f"config: no such file {p}")
    data = load_yaml(p)
    if not isinstance(data, dict) or len(data) != 1:
        raise ValueError(f"{p}: expected one top-level key (the env id, e.g. SWM-v0)")
    env_id, cfg = next(iter(data.items()))
    if env_id not in TRAIN_ENV_IDS:
        raise ValueError(f"{p}: unknown env id {env_id!r}; use one of {', '.join(TRAIN_ENV_IDS)}")
    cfg = {**dict(cfg or {}), **(overrides or {})}
    unknown = set(cfg) - set(DEFAULTS)
    if unknown:
        raise ValueError(f"{p}: unknown key(s) {sorted(unknown)}; allowed: {sorted(DEFAULTS)}")
    try:
        tc = TrainConfig(**cfg)
    except ValueError as e:
        raise _says(p, e) from None
    out = tc.as_dict()
    if out["algorithm"] == "recurrent_ppo":
        try:
            import sb3_contrib  # noqa: F401
        except ImportError:
            raise ValueError(
                f"{p}: algorithm recurrent_ppo needs sb3-contrib (in the train extra)"
            ) from None
    for i, kw in enumerate(part_kwargs(out)):  # the env options, as the env would check them
        where = f"env_mixture[{i}]" if out["env_mixture"] else "env_kwargs"
        try:
            task_config(kw)
        except ValueError as e:
            raise ValueError(f"{p}: {where}: {e}") from None
    if out["eval_suite"] is not None:
        from swm_gym.experiments.suite import load_suite

        if not isinstance(out["eval_suite"], str):
            raise ValueError(f"{p}: eval_suite must be null or a suite name / YAML path")
        try:
            _, scs = load_suite(out["eval_suite"], out["eval_suite_only"])
        except ValueError as e:
            raise ValueError(f"{p}: eval_suite: {e}") from None
        if not [s for s in scs if s.env_id == env_id]:
            raise ValueError(f"{p}: eval_suite must be a suite with scenarios of {env_id}")
    return env_id, out


def env_kwargs(cfg: dict, part: dict | None = None) -> dict:
    """The env options of a config (and a part of its mixture), with the agent's modes."""
    kw = {**cfg["env_kwargs"], **(part or {})}
    kw["action_mode"] = "torque"
    kw["observation_mode"] = "orientation" if cfg["agent"] in ORIENTATION_KINDS else "full"
    for k in ("target_deg", "disturbance_freq_hz"):
        if kw.get(k) is not None:
            try:
                kw[k] = tuple(kw[k])
            except TypeError:
                raise ValueError(f"env_kwargs: {k} must be a pair, got {kw[k]!r}") from None
    return kw


def part_kwargs(cfg: dict) -> list[dict]:
    """The env options of each part of the training mixture (one part without a mixture)."""
    return [env_kwargs(cfg, m) for m in (cfg["env_mixture"] or [{}])]


def _flag(name: str) -> str:
    return "--" + name.replace("_", "-")


def add_flags(parser: argparse.ArgumentParser) -> None:
    """One flag per option (``--n-timesteps``, ...), generated from the declaration; a value
    is read as YAML (``--env-kwargs '{disturbance: ou}'``, ``--target-kl null``)."""
    group = parser.add_argument_group("config overrides (each replaces the file's value)")
    for name, (f, spec) in option_specs(TrainConfig).items():
        group.add_argument(
            _flag(name),
            dest=f"set_{name}",
            metavar=str(f.type).replace(" ", ""),
            default=argparse.SUPPRESS,
            help=f"{spec.doc} [{spec.unit}]",
        )


def _parse_flag(name: str, raw: str) -> Any:
    """A flag's value by its option's type: a number, a bool, a string (as typed: patterns
    and names are not YAML), null for None; mappings and lists through the strict YAML
    loader. ValueError naming the flag."""
    kind = str(option_specs(TrainConfig)[name][0].type)
    base = kind.split(" |")[0]
    if raw.strip().lower() in ("null", "none", "~") and "None" in kind:
        return None
    if base in ("int", "float"):
        try:
            num = float(raw)
        except ValueError:
            raise ValueError(f"{_flag(name)}: not a number: {raw!r}") from None
        return int(num) if base == "int" and num.is_integer() else num
    if base == "bool":
        if raw.strip().lower() not in ("true", "false"):
            raise ValueError(f"{_flag(name)}: true or false, got {raw!r}")
        return raw.strip().lower() == "true"
    if base == "str":
        return raw
    return parse_yaml(raw, _flag(name))


def flag_overrides(args: argparse.Namespace) -> dict[str, Any]:
    """The options set by flags, each parsed by its type (:func:`_parse_flag`)."""
    return {
        name: _parse_flag(name, raw)
        for name in option_specs(TrainConfig)
        if (raw := getattr(args, f"set_{name}", None)) is not None
    }


def flags_text(overrides: dict[str, Any] | None) -> str:
    """The flags that give ``overrides`` (for the command a run records and prints)."""
    out = ""
    for name, v in (overrides or {}).items():
        text = "null" if v is None else (str(v).lower() if isinstance(v, bool) else str(v))
        if isinstance(v, dict | list):
            text = yaml.safe_dump(v, default_flow_style=True).strip()
        out += f" {_flag(name)} {shlex.quote(text)}"
    return out
