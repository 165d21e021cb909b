"""Benchmark suites as files: package data (``swm_gym/data/suites/NAME.yaml``) or a YAML
path, with the keys ``name``, ``defaults``, ``scenarios`` (each a
:class:`~swm_gym.experiments.scenarios.Scenario`) and, optionally, the run a suite declares:
``episodes`` and ``seed`` (the defaults of ``swm-gym benchmark --episodes/--seed``) and
``holds_rms_deg`` (the "holds" criterion: experiments.holds) and ``margins_scenario`` (the
scenario of ``swm-gym benchmark --margins``: experiments.margins)."""

from __future__ import annotations

import fnmatch
import math
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

from swm_gym.experiments.scenarios import Scenario, load_scenario, scenario_names
from swm_gym.files.readers import parse_yaml

__all__ = [
    "DEFAULT_EPISODES",
    "DEFAULT_SEED",
    "SuiteRun",
    "find_scenario",
    "load_suite",
    "suite_names",
    "suite_run",
    "suite_scenario_names",
]

RUN_KEYS = ("episodes", "seed", "holds_rms_deg", "margins_scenario")
KEYS = ("name", "defaults", "scenarios", *RUN_KEYS)
# the run of a suite that declares none (the standard and quick suites): 16 episodes from seed
# 2,000,000, which no training or tuning uses
DEFAULT_EPISODES = 16
DEFAULT_SEED = 2_000_000


@dataclass(frozen=True)
class SuiteRun:
    """What a suite declares about its run: episodes per scenario, the first seed (episode i
    of a scenario: seed + i), the "holds" bound on every episode's RMS error [deg] (None:
    the suite has no such verdict) and the scenario the margins are measured on (None:
    none)."""

    episodes: int = DEFAULT_EPISODES
    seed: int = DEFAULT_SEED
    holds_rms_deg: float | None = None
    margins_scenario: str | None = None

    def __post_init__(self) -> None:
        for key, low in (("episodes", 1), ("seed", 0)):
            v = getattr(self, key)
            if not (isinstance(v, int) and not isinstance(v, bool) and v >= low):
                raise ValueError(f"{key}: must be an int >= {low}, got {v!r}")
        h = self.holds_rms_deg
        if h is not None and not (isinstance(h, int | float) and math.isfinite(h) and h > 0):
            raise ValueError(f"holds_rms_deg: must be a finite number > 0 or absent, got {h!r}")
        m = self.margins_scenario
        if m is not None and not isinstance(m, str):
            raise ValueError(f"margins_scenario: must be a scenario's name, got {m!r}")


def _suite_dir():
    return resources.files("swm_gym").joinpath("data/suites")


def suite_names() -> list[str]:
    """The suites shipped with the package."""
    return sorted(p.name[:-5] for p in _suite_dir().iterdir() if p.name.endswith(".yaml"))


def _read(name_or_path: str) -> tuple[dict, str]:
    p = Path(name_or_path)
    if p.suffix:
        if not p.is_file():
            raise ValueError(f"suite: no such file {name_or_path!r}")
        text, where = p.read_text(), str(p)
    else:
        res = _suite_dir().joinpath(f"{name_or_path}.yaml")
        if not res.is_file():
            raise ValueError(f"suite: {name_or_path!r} not found; known: {suite_names()}")
        text, where = res.read_text(), f"suite {name_or_path}"
    data = parse_yaml(text, where) or {}
    if not isinstance(data, dict) or set(data) - set(KEYS):
        raise ValueError(f"{where}: keys must be among {', '.join(KEYS)}")
    return data, where


def _run(data: dict, where: str) -> SuiteRun:
    try:
        return SuiteRun(**{k: data[k] for k in RUN_KEYS if k in data})
    except ValueError as e:
        raise ValueError(f"{where}: {e}") from None


def suite_run(name_or_path: str) -> SuiteRun:
    """The run a suite declares (:class:`SuiteRun`; its defaults where it declares none)."""
    return _run(*_read(name_or_path))


def load_suite(
    name_or_path: str, only: str | list[str] | None = None
) -> tuple[str, list[Scenario]]:
    """(suite name, scenarios) of a shipped suite or a YAML path; ValueError naming the
    problem (unknown suite, key or scenario option). ``only``: a comma list of scenario names
    or shell-style patterns (``physical_*``) that selects some of them."""
    data, where = _read(name_or_path)
    _run(data, where)  # its declared run, validated with the scenarios
    defaults = data.get("defaults") or {}
    entries = data.get("scenarios") or []
    if not entries:
        raise ValueError(f"{where}: no scenarios")
    out = []
    for i, entry in enumerate(entries):
        if not isinstance(entry, dict) or "name" not in entry:
            raise ValueError(f"{where}: scenario {i} must be a mapping with a name")
        try:
            out.append(Scenario(**{**defaults, **entry}))
        except (TypeError, ValueError) as e:
            raise ValueError(f"{where}: scenario {entry['name']!r}: {e}") from None
        if out[-1].env_kwargs.get("sensor_model") == "privileged":
            raise ValueError(
                f"{where}: scenario {entry['name']!r}: sensor_model 'privileged' (exact "
                "observations) is for debugging; a suite's results go to a leaderboard"
            )
    names = [s.name for s in out]
    if len(set(names)) != len(names):
        raise ValueError(f"{where}: duplicate scenario names")
    ms = data.get("margins_scenario")
    if ms is not None and ms not in names:
        raise ValueError(f"{where}: margins_scenario {ms!r} is not one of its scenarios")
    if only is not None:
        if isinstance(only, list | tuple) and all(isinstance(x, str) for x in only):
            only = ",".join(only)  # a YAML list (a sweep's validation.only) as a comma list
        if not isinstance(only, str):
            raise ValueError(f"--scenarios: a comma list or a list of names, got {only!r}")
        pats = [x.strip() for x in only.split(",") if x.strip()]
        for pat in pats:
            if not any(fnmatch.fnmatchcase(n, pat) for n in names):
                raise ValueError(f"--scenarios: {pat!r} matches no scenario of {where}: {names}")
        out = [s for s in out if any(fnmatch.fnmatchcase(s.name, pat) for pat in pats)]
    return str(data.get("name", Path(name_or_path).stem)), out


SUITE_ORDER = ("standard", "quick", "stress", "physical")


def suite_scenario_names() -> dict[str, list[str]]:
    """Each shipped suite's scenario names (``suite: [names]``)."""
    return {name: [s.name for s in load_suite(name)[1]] for name in suite_names()}


def find_scenario(name_or_path: str) -> Scenario:
    """A scenario by any name a user may give: a YAML path (``*.yaml``/``*.yml`` or a name with
    a folder), a shipped scenario (``swm-gym list``), a suite's scenario as ``SUITE:NAME``
    (``quick:amp_0.5``), or a suite's scenario name alone, looked up in the suites in the
    order standard, quick, stress, physical (then any other). A miss lists the valid names."""
    text = str(name_or_path)
    p = Path(text)
    if p.suffix in (".yaml", ".yml") or len(p.parts) > 1:
        return load_scenario(text)
    if text in scenario_names():
        return load_scenario(text)
    suites = suite_names()
    order = [s for s in SUITE_ORDER if s in suites] + [s for s in suites if s not in SUITE_ORDER]
    suite, _, scen = text.rpartition(":")
    if suite:
        if suite not in suites:
            raise ValueError(f"scenario {text!r}: no suite {suite!r}; suites: {suites}")
        order = [suite]
    for name in order:
        for sc in load_suite(name)[1]:
            if sc.name == scen:
                return sc
    listing = "; ".join(f"{k}: {', '.join(v)}" for k, v in suite_scenario_names().items())
    raise ValueError(
        f"scenario {text!r} not found. Shipped scenarios: {', '.join(scenario_names())}. "
        f"Suite scenarios (NAME or SUITE:NAME): {listing}. Or give a YAML path."
    )
