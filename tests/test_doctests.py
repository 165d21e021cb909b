"""The examples in the docstrings run: every ``>>>`` of every module of swm_gym (and of the RL
package when its extra is installed) is a doctest of this suite, and the public entry points
(PUBLIC) each carry at least one."""

import doctest
import importlib
import pkgutil
import warnings

import pytest

import swm_gym

# the entry points a user meets first: each shows itself in a runnable example
PUBLIC = (
    "swm_gym.envs.gym_envs.SWMEnv",
    "swm_gym.envs.vector_env.SWMVectorEnv",
    "swm_gym.envs.config.task_config",
    "swm_gym.envs.options.option",
    "swm_gym.envs.reward.tracking",
    "swm_gym.control.registry.make_controller",
    "swm_gym.control.context.context_from_env",
    "swm_gym.experiments.harness.evaluate",
    "swm_gym.physics.params.default",
    "swm_gym.physics.geometry.quat_from_euler_xyz",
    "swm_gym.physics.torque.torque_matrix",
)


def _modules():
    names = [m.name for m in pkgutil.walk_packages(swm_gym.__path__, "swm_gym.")]
    names = [n for n in names if not n.endswith("__main__")]  # importing it runs the CLI
    try:
        import swm_baselines

        names += [m.name for m in pkgutil.walk_packages(swm_baselines.__path__, "swm_baselines.")]
    except ImportError:  # pragma: no cover
        pass
    return sorted(names)


@pytest.mark.parametrize("name", _modules())
def test_docstring_examples_run(name):
    warnings.simplefilter("ignore")
    try:
        mod = importlib.import_module(name)
    except ImportError as e:  # an optional extra (magpylib, torch) not installed
        pytest.skip(f"{name}: {e}")
    res = doctest.testmod(mod, optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE)
    assert res.failed == 0, f"{name}: {res.failed} of {res.attempted} examples failed"


@pytest.mark.parametrize("dotted", PUBLIC)
def test_public_entry_points_show_an_example(dotted):
    mod_name, attr = dotted.rsplit(".", 1)
    obj = getattr(importlib.import_module(mod_name), attr)
    assert ">>>" in (obj.__doc__ or ""), f"{dotted}: no example in its docstring"
