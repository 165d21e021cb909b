"""Each controller's measured margins on a nominal scenario: the torque-curve scale, down and up,
and the unmodelled actuation delay [control periods] at which it first fails or leaves the
accuracy bound (an episode terminates, or an episode's steady RMS error exceeds ``bound_deg``),
found by bisection.

The controller is built once for the nominal scenario (its model and declared options: no
plant error, no delay) and run on the perturbed plant, so the margins measure what it was not
told: a curve scale through the env's ``plant_scale`` (the nominal model unchanged) and a
delay through ``actuation_delay`` (the controller's context keeps zero). Bisection assumes
one crossing (the verdict changes once along each axis); the reported value is the failing
end of the last bracket, within ``tolerance`` (relative for the scales, x the control period
for the delay), or the range's end where that still holds (``beyond_range``)."""

from __future__ import annotations

import contextlib
import dataclasses
import math
from collections.abc import Callable
from typing import Any

from swm_gym.envs.task_options import MAX_DELAY, PLANT_SCALE_RANGE
from swm_gym.experiments.harness import evaluate, make_policies
from swm_gym.experiments.holds import episodes_hold
from swm_gym.experiments.progress import Progress
from swm_gym.experiments.scenarios import Scenario

__all__ = ["AXES", "bisect_margin", "margins"]

# (name, the range searched from the nominal value 1 or 0, how a value perturbs the scenario)
AXES = ("gain_down", "gain_up", "delay")
SCALE_TOL = 0.02  # relative
DELAY_TOL = 0.125  # control periods (the fractional delay moves on the RK4 substep grid)


def bisect_margin(
    holds: Callable[[float], bool], nominal: float, end: float, tol: float, log: bool
) -> dict[str, Any]:
    """The first failing value from ``nominal`` (held) towards ``end``: ``{"value",
    "beyond_range", "held"}`` (``held``: the last value that held). ``log``: bisect the
    logarithm, ``tol`` relative; else ``tol`` absolute."""
    if holds(end):
        return {"value": end, "beyond_range": True, "held": end}
    ok, bad = nominal, end

    def width() -> float:
        return abs(math.log(bad / ok)) if log else abs(bad - ok)

    while width() > tol:
        mid = math.sqrt(ok * bad) if log else 0.5 * (ok + bad)
        if holds(mid):
            ok = mid
        else:
            bad = mid
    return {"value": bad, "beyond_range": False, "held": ok}


def _perturbed(sc: Scenario, axis: str, v: float) -> Scenario:
    kw = dict(sc.env_kwargs)
    if axis == "delay":
        kw["actuation_delay"] = float(kw.get("actuation_delay", 0.0)) + v
    else:
        scale = dict(kw.get("plant_scale") or {})
        scale["curve_scale"] = scale.get("curve_scale", 1.0) * v
        kw["plant_scale"] = scale
    return dataclasses.replace(sc, name=f"{sc.name}[{axis}={v:.4g}]", env_kwargs=kw)


def _verdict(res: dict, name: str, bound_deg: float) -> bool:
    return episodes_hold(res["policies"][name]["episodes"], bound_deg)


def margins(
    policies: str | list,
    scenario: Scenario,
    episodes: int = 8,
    seed: int = 2_000_000,
    bound_deg: float = 0.5,
    trust_pickle: bool = False,
    progress: bool = True,
) -> dict[str, Any]:
    """The margins of every policy on ``scenario`` (module doc): ``{"scenario", "episodes",
    "seed", "criterion", "tolerance", "policies": {name: {"nominal_holds", "gain_down",
    "gain_up", "delay"}}}``, each axis a :func:`bisect_margin` result (value None where the
    nominal scenario itself fails)."""
    lo, hi = PLANT_SCALE_RANGE
    pols = make_policies(policies, scenario, trust_pickle=trust_pickle)
    out: dict[str, Any] = {
        "scenario": scenario.name,
        "episodes": episodes,
        "seed": seed,
        "criterion": f"fails or has an episode above {bound_deg:g} deg RMS",
        "bound_deg": bound_deg,
        "tolerance": SCALE_TOL,
        "delay_tolerance_periods": DELAY_TOL,
        "policies": {},
    }
    with Progress("margins", len(pols), "policy") if progress else contextlib.nullcontext() as prog:
        for pol in pols:
            trials = [0]

            def holds(axis: str, v: float, pol=pol, trials=trials) -> bool:
                trials[0] += 1
                res = evaluate([pol], _perturbed(scenario, axis, v), episodes, seed)
                return _verdict(res, pol.name, bound_deg)

            nominal = _verdict(evaluate([pol], scenario, episodes, seed), pol.name, bound_deg)
            none = {"value": None, "beyond_range": False, "held": None}
            if not nominal:
                entry = {"nominal_holds": False, **{a: dict(none) for a in AXES}}
            else:
                entry = {
                    "nominal_holds": True,
                    "gain_down": bisect_margin(
                        lambda v: holds("gain", v), 1.0, lo, SCALE_TOL, True
                    ),
                    "gain_up": bisect_margin(lambda v: holds("gain", v), 1.0, hi, SCALE_TOL, True),
                    "delay": bisect_margin(
                        lambda v: holds("delay", v), 0.0, float(MAX_DELAY), DELAY_TOL, False
                    ),
                }
            entry["trials"] = trials[0] + 1
            out["policies"][pol.name] = entry
            if prog is not None:
                prog.advance(f"{pol.name} done ({entry['trials']} runs)")
    return out
