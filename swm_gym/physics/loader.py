"""Parameters from nested dicts and YAML files, through one loader that rejects unknown keys.

``from_dict`` applies overrides section by section on a preset (:mod:`swm_gym.physics.params`);
``load_yaml`` reads ``preset: default|paper|physical`` plus overrides (``configs/presets/*.yaml``);
``curve_from_dict`` builds a torque curve from its config.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import swm_gym.physics.params as P
import swm_gym.physics.torque_curve as TC
from swm_gym.physics.calibration import derive_calibrated_curve
from swm_gym.physics.torque_curve import TorqueCurve

__all__ = ["curve_from_dict", "from_dict", "load_yaml"]

_SECTIONS: dict[str, type] = {
    "geometry": P.Geometry,
    "rotor": P.RotorParams,
    "coils": P.CoilParams,
    "timing": P.Timing,
    "electrical": P.ElectricalParams,
    "iron": P.IronParams,
    "thermal": P.ThermalParams,
}


def from_dict(data: dict[str, Any], base: P.SWMParams | None = None) -> P.SWMParams:
    """Build parameters from a nested dict (e.g. YAML), rejecting unknown keys.

    Angles under ``geometry`` may be given in degrees as ``phi_r_deg`` / ``phi_s_deg``.
    ``curve`` takes the keys of :func:`curve_from_dict`.

    Raises:
        ValueError: on an unknown section or key, or an impossible value.
    """
    base = base or P.default()
    if not isinstance(data, dict):
        raise ValueError(f"parameters must be a mapping, got {type(data).__name__}")
    changes: dict[str, Any] = {}
    for key, value in data.items():
        if key == "name":
            changes["name"] = str(value)
        elif key == "preset":
            continue
        elif key == "curve":
            changes["curve"] = curve_from_dict(value)
        elif key in _SECTIONS:
            if not isinstance(value, dict):
                raise ValueError(f"{key}: must be a mapping")
            cls = _SECTIONS[key]
            names = {f.name for f in dataclasses.fields(cls)}
            kw: dict[str, Any] = {}
            for k, v in value.items():
                if key == "geometry" and k.endswith("_deg") and k[:-4] in names:
                    kw[k[:-4]] = math.radians(float(v))
                elif k in names:
                    kw[k] = v
                else:
                    raise ValueError(f"unknown key {key}.{k}; allowed: {sorted(names)}")
            changes[key] = dataclasses.replace(getattr(base, key), **kw)
        else:
            raise ValueError(
                f"unknown parameter section {key!r}; allowed: "
                f"{sorted([*_SECTIONS, 'curve', 'name', 'preset'])}"
            )
    return dataclasses.replace(base, **changes)


def load_yaml(path: str) -> P.SWMParams:
    """Parameters from a YAML file: an optional ``preset`` (params.PRESETS) plus overrides in the
    sections of :func:`from_dict`. Unknown keys raise ValueError."""
    from swm_gym.files.readers import load_yaml as read_yaml

    data = read_yaml(path) or {}
    if not isinstance(data, dict):
        raise ValueError(f"{path}: must be a mapping")
    presets = P.PRESETS
    name = data.get("preset", "default")
    if name not in presets:
        raise ValueError(f"preset: unknown {name!r}; allowed: {sorted(presets)}")
    return from_dict(data, base=presets[name]())


def curve_from_dict(data: Any) -> TorqueCurve:
    """Curve from config: ``{"kind": "calibrated"|"gaussian"|"shipped", ...}``.

    kinds and keys: calibrated (peak_deg, deflection_deg, scale); gaussian (peak_deg,
    peak_value, scale); shipped (name, scale). Unknown keys raise ValueError. A calibrated
    curve with the default peak and deflection is the shipped one; other values are derived
    (:func:`swm_gym.physics.calibration.derive_calibrated_curve`).
    """
    if not isinstance(data, dict):
        raise ValueError("curve: must be a mapping with a 'kind' key")
    data = dict(data)
    kind = data.pop("kind", "calibrated")
    allowed = {
        "calibrated": {"peak_deg", "deflection_deg", "scale"},
        "gaussian": {"peak_deg", "peak_value", "scale"},
        "shipped": {"name", "scale"},
    }
    if kind not in allowed:
        raise ValueError(f"curve.kind: unknown {kind!r}; allowed: {sorted(allowed)}")
    unknown = set(data) - allowed[kind]
    if unknown:
        raise ValueError(f"unknown key(s) curve.{sorted(unknown)} for kind {kind!r}")
    scale = float(data.get("scale", 1.0))
    if kind == "calibrated":
        peak = float(data.get("peak_deg", TC.CALIBRATION_PEAK_DEG))
        defl = float(data.get("deflection_deg", TC.CALIBRATION_DEFLECTION_DEG))
        if (peak, defl) == (TC.CALIBRATION_PEAK_DEG, TC.CALIBRATION_DEFLECTION_DEG):
            c = TC.calibrated_curve()
        else:
            c = derive_calibrated_curve(peak, defl)
    elif kind == "gaussian":
        c = TC.gaussian_derivative(float(data["peak_deg"]), float(data["peak_value"]))
    else:
        return TC.load_curve(str(data["name"]), scale)
    return c.scaled(scale)
