"""Options are declared once (swm_gym.envs.options): every env and training option has a type,
a unit, a default, a range and a meaning; the validation, the env's docstring and the docs'
tables come from that declaration, and these tests fail when any of them is missing or stale."""

import dataclasses
import math
from pathlib import Path

import pytest

from swm_gym.envs.config import TaskConfig
from swm_gym.envs.gym_envs import SWMEnv
from swm_gym.envs.options import check_options, option, option_specs, options_table, undeclared

ROOT = Path(__file__).resolve().parent.parent


def _train_config():
    pytest.importorskip("yaml")
    from swm_baselines.train_config import TrainConfig

    return TrainConfig


@pytest.mark.parametrize("which", ["task", "train"])
def test_every_option_is_declared_in_full(which):
    cls = TaskConfig if which == "task" else _train_config()
    assert not undeclared(cls)
    for name, (f, spec) in option_specs(cls).items():
        assert f.type and spec.unit and spec.doc, name
        assert (spec.choices is not None) + (
            spec.low is not None or spec.high is not None
        ) + spec.free == 1
        assert f.default is not dataclasses.MISSING or f.default_factory is not dataclasses.MISSING


def test_an_undeclared_option_is_caught():
    @dataclasses.dataclass(frozen=True)
    class Bad:
        good: float = option(1.0, unit="s", doc="declared", low=0.0)
        plain: int = 3  # no unit, range or meaning

    assert undeclared(Bad) == ["plain"]
    with pytest.raises(TypeError, match="needs a unit"):
        option(1.0, unit="s", doc="no range")
    with pytest.raises(TypeError, match="needs a unit"):
        option(1.0, unit="", doc="no unit", low=0.0)


def test_the_docs_and_docstrings_carry_the_generated_tables():
    envs_md = (ROOT / "docs" / "envs.md").read_text(encoding="utf-8")
    assert options_table(TaskConfig) in envs_md, "python scripts/docs_tables.py"
    assert options_table(TaskConfig, indent="    ") in (SWMEnv.__doc__ or "")
    rl_md = (ROOT / "docs" / "rl.md").read_text(encoding="utf-8")
    assert options_table(_train_config()) in rl_md, "python scripts/docs_tables.py"
    from swm_baselines.features import features_table

    assert features_table() in rl_md, "python scripts/docs_tables.py"
    from swm_gym.envs.reward import stages_table

    assert stages_table() in envs_md, "python scripts/docs_tables.py"


def test_each_bound_is_enforced_with_the_option_named():
    """Just past every declared numeric bound and outside every choice list: ValueError
    naming the option (the declaration is the validation)."""
    base = TaskConfig()
    for name, (_, spec) in option_specs(TaskConfig).items():
        bad = []
        if spec.choices is not None:
            bad.append("no-such-choice")
        if spec.low is not None:
            lo = spec.low(base) if callable(spec.low) else spec.low
            bad.append(lo if spec.low_open else (lo - 1 if isinstance(lo, int) else lo - 1e-9))
        if spec.high is not None:
            hi = spec.high(base) if callable(spec.high) else spec.high
            bad.append(hi if spec.high_open else (hi + 1 if isinstance(hi, int) else hi * 1.001))
        if name == "control_period":
            continue  # folded into params first (its own message, tested in test_env)
        for v in bad:
            with pytest.raises(ValueError, match=f"^{name}"):
                TaskConfig(**{name: v})


def test_values_are_normalized_and_kinds_checked():
    assert TaskConfig(actuation_delay=1).actuation_delay == 1.0
    assert isinstance(TaskConfig(actuation_delay=1).actuation_delay, float)
    for name, v in (("torque_scale", True), ("sensing_delay", 1.5), ("coil_dynamics", 1)):
        with pytest.raises(ValueError, match=f"^{name}: must be"):
            TaskConfig(**{name: v})
    with pytest.raises(ValueError, match="^disturbance_max: must be a finite number"):
        TaskConfig(disturbance_max=math.inf)


def test_check_options_on_a_small_config():
    @dataclasses.dataclass(frozen=True)
    class Demo:
        rate: float = option(2.0, unit="Hz", doc="a rate", low=0.0, low_open=True)
        mode: str = option("a", unit="-", doc="a mode", choices=("a", "b"))

        def __post_init__(self):
            check_options(self)

    assert Demo(rate=3).rate == 3.0
    with pytest.raises(ValueError, match=r"^rate: must be in \(0, inf\) Hz, got 0"):
        Demo(rate=0)
    with pytest.raises(ValueError, match=r"^mode: must be one of \['a', 'b'\]"):
        Demo(mode="c")


def test_the_training_flags_come_from_the_declaration():
    tc = _train_config()
    from swm_baselines.train_config import flag_overrides
    from swm_gym.cli import build_parser

    parser = build_parser()
    args = parser.parse_args(
        ["train", "--config", "c.yaml", "--out", "o", "--n-timesteps", "5e4", "--target-kl", "null"]
    )
    assert flag_overrides(args) == {"n_timesteps": 50000, "target_kl": None}
    helptext = parser._subparsers._group_actions[0].choices["train"].format_help()
    for name in option_specs(tc):
        assert "--" + name.replace("_", "-") in helptext, name


def test_training_flags_parse_by_their_options_type():
    _train_config()
    from swm_baselines.train_config import flag_overrides, flags_text
    from swm_gym.cli import build_parser

    def parse(*flags):
        args = build_parser().parse_args(["train", "--config", "c.yaml", "--out", "o", *flags])
        return flag_overrides(args)

    assert parse("--eval-suite-only", "*step*") == {"eval_suite_only": "*step*"}  # a pattern
    assert parse("--residual-base", "on") == {"residual_base": "on"}  # a name, not YAML's True
    assert parse("--n-envs", "16.0", "--gamma", "0.98") == {"n_envs": 16, "gamma": 0.98}
    assert parse("--env-kwargs", "{disturbance: ou}") == {"env_kwargs": {"disturbance": "ou"}}
    for bad in (("--env-kwargs", "{a: 1, a: 2}"), ("--n-envs", "many"), ("--tensorboard", "yes")):
        with pytest.raises(ValueError, match=bad[0]):
            parse(*bad)
    with pytest.raises(SystemExit):  # no abbreviations: --res would be two options
        parse("--res", "0.1")
    text = flags_text({"n_timesteps": 5000, "env_kwargs": {"disturbance": "ou"}, "target_kl": None})
    assert text == " --n-timesteps 5000 --env-kwargs '{disturbance: ou}' --target-kl null"
    again = parse(*__import__("shlex").split(text))
    assert again == {"n_timesteps": 5000, "env_kwargs": {"disturbance": "ou"}, "target_kl": None}
