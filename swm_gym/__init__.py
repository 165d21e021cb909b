"""swm-gym: the spherical wheel motor of Son & Lee (IMECE2007-42347) as a physics core and
Gymnasium environments.

Layers (docs/architecture.md, "Where things live"): :mod:`swm_gym.physics` (the pure,
batch-first numpy core and its compiled twins), :mod:`swm_gym.envs` (the task and its
Gymnasium shells), :mod:`swm_gym.control` (the classical controllers),
:mod:`swm_gym.experiments` (the harness, suites, leaderboards, the paper's reproduction) and
:mod:`swm_gym.files` (atomic writes, strict readers). Importing the package registers the env
ids (``SWM-v1``, ``SWMTrack-v1``, the v0 ids and the scenario variants).
"""

__version__ = "0.1.0"

from gymnasium.envs.registration import register as _register

ENV_IDS = ("SWM-v0", "SWMTrack-v0", "SWMPhysical-v0", "SWM-v1", "SWMTrack-v1", "SWMPhysical-v1")

# What v1 changes from v0 (docs/envs.md, "Versions"): every observation through the sensor
# model (the full state too), one random stream per purpose, and an actuation delay that
# delays the inclination command only.
V1_KWARGS = {
    "sensor_model": "measured",
    "rng_streams": "independent",
    "latency_rule": "inclination_only",
}
_ENTRY: dict = {
    "entry_point": "swm_gym.envs:SWMEnv",
    "vector_entry_point": "swm_gym.envs:SWMVectorEnv",
}

_register(id="SWM-v0", **_ENTRY, max_episode_steps=2000)
_register(id="SWMTrack-v0", **_ENTRY, max_episode_steps=2000, kwargs={"target_mode": "moving"})
# the physical plant (docs/model.md, "The physical plant"): params.physical() with the coil
# model on; its zero-tilt detents are tilt-unstable, so the spin-up holds the tilt at zero
_register(
    id="SWMPhysical-v0",
    **_ENTRY,
    max_episode_steps=2000,
    kwargs={"params": "physical", "coil_dynamics": True, "spin_up": "tilt_locked"},
)
_register(id="SWM-v1", **_ENTRY, max_episode_steps=2000, kwargs=dict(V1_KWARGS))
_register(
    id="SWMTrack-v1",
    **_ENTRY,
    max_episode_steps=2000,
    kwargs={**V1_KWARGS, "target_mode": "moving"},
)
# the physical plant's second pass (docs/model.md, "Iron cores"): params.physical_v1() (the
# cores in the coils' bores: their torque curve, inductance, PM-iron cogging and iron-loss
# drag) with the coil model and v1's rules
PHYSICAL_V1_KWARGS = {
    **V1_KWARGS,
    "params": "physical_v1",
    "coil_dynamics": True,
    "spin_up": "tilt_locked",
}
_register(id="SWMPhysical-v1", **_ENTRY, max_episode_steps=2000, kwargs=dict(PHYSICAL_V1_KWARGS))


def variant_id(scenario: str, version: int = 0) -> str:
    """The env id of a standard-suite scenario: ``SWM-<name>-v<version>`` with "." as "p"
    (``amp_0.5`` -> ``SWM-amp_0p5-v0``): a dot would make SB3 and RL Zoo read the id's tail
    as a file suffix when they name their model files after it."""
    return f"SWM-{scenario.replace('.', 'p')}-v{version}"


def _register_variants(suite: str, version: int) -> tuple[str, ...]:
    """:func:`variant_id` for every scenario of a shipped suite (package data): the
    scenario's env with its options and its episode length, so that ``gym.make`` (or RL
    Zoo's ``--env``) reaches a suite's named level by id. The v0 ids come from the frozen v0
    suite (``standard_v0``), the v1 ids from ``standard`` (its scenarios on the v1 envs; the
    physical ones wait for SWMPhysical-v1). Read with yaml alone (importing the package stays
    light); tests/test_env.py checks each against the scenario's env."""
    from importlib import resources

    from gymnasium.envs.registration import registry

    from swm_gym.files.readers import parse_yaml

    text = resources.files("swm_gym").joinpath(f"data/suites/{suite}.yaml").read_text()
    data = parse_yaml(text, f"suite {suite}")
    defaults = data.get("defaults") or {}
    ids = []
    for entry in data["scenarios"]:
        sc = {**defaults, **entry}
        base_id = sc.get("env_id", "SWM-v1")
        if not base_id.endswith(f"-v{version}"):
            continue
        base = registry[base_id]
        kwargs = {**base.kwargs, **(sc.get("env_kwargs") or {})}
        for k in ("target_deg", "disturbance_freq_hz"):
            if kwargs.get(k) is not None:
                kwargs[k] = tuple(kwargs[k])
        steps = int(sc.get("episode_steps", 2000))
        kwargs.setdefault("horizon_steps", steps)
        env_id = variant_id(sc["name"], version)
        _register(id=env_id, **_ENTRY, max_episode_steps=steps, kwargs=kwargs)
        ids.append(env_id)
    return tuple(ids)


# the standard suite's scenarios as env ids (SWM-amp_0p5-v0, SWM-physical_latency-v0, ...,
# SWM-amp_0p5-v1, ...)
VARIANT_IDS = _register_variants("standard_v0", 0) + _register_variants("standard", 1)
