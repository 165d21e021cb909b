"""The checks a restored batch state passes before any of it reaches compiled code.

:meth:`SWMBatch.set_state <swm_gym.envs.task.SWMBatch.set_state>` restores what a checkpoint
holds into arrays the compiled step indexes without bounds checks, so a field out of range
there reads or writes outside an array (a checkpoint whose ``block_start`` was off crashed the
process). :func:`check_batch_state` checks every field against the batch it goes into, and
returns the values to restore, converted; it raises ``ValueError`` naming the first field
that fails. Nothing is written before every field has passed.

Checked: every array's key set, shape, numeric dtype of the field's kind (no strings or
objects) and finiteness (``dist.onsets`` and ``dist.pulse_t`` may be +inf); the block index
``0 <= k - block_start <= BLOCK - 1``; the start-up ramp ``0 <= k_spin <= k_steady <=
k_spin + len(ramp)``; ``0 <= row0 < rows``; unit quaternions; the plant inside the config's
randomization range around the nominal plant times ``plant_scale`` (the substep count was
chosen for it); target
amplitudes within the workspace and frequencies >= 0; ``use_external`` 0 or 1; a disturbance
bound >= 0; the read-ahead ``budget <= BLOCK - max(k - block_start)``; B disturbance
kinds (None or a kind); B bit-generator states that numpy accepts (a list of one per
purpose, envs.streams.PURPOSES, with independent streams).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from swm_gym.envs.streams import PURPOSES

__all__ = ["check_batch_state"]

_MAY_BE_INF = {"dist.onsets", "dist.pulse_t"}
_REL = 1e-9  # the randomization range's tolerance (float rounding of nominal x (1 + r u))


def _bad(key: str, why: str) -> ValueError:
    return ValueError(f"env state: {key} {why}")


def _arrays(batch: Any, arrays: dict, mine: dict) -> dict[str, np.ndarray]:
    if not isinstance(arrays, dict) or set(arrays) != set(mine):
        got = set(arrays) if isinstance(arrays, dict) else set()
        raise ValueError(f"env state: keys differ ({sorted(got ^ set(mine))})")
    out = {}
    for key, like in mine.items():
        v = arrays[key]
        if not isinstance(v, np.ndarray):
            raise _bad(key, f"is a {type(v).__name__}, not an array")
        if v.shape != like.shape:
            raise _bad(key, f"has shape {v.shape}, this env {like.shape}")
        if v.dtype.kind not in "biuf" or (v.dtype.kind == "f") != (like.dtype.kind == "f"):
            raise _bad(key, f"has dtype {v.dtype}, this env {like.dtype}")
        if v.dtype.kind == "f":
            ok = np.isfinite(v) | (np.isposinf(v) if key in _MAY_BE_INF else False)
            if not np.all(ok):
                raise _bad(key, "holds non-finite values")
        elif v.dtype.kind == "u" and v.size and int(v.max()) > np.iinfo(np.int64).max:
            raise _bad(key, "holds values beyond int64")
        out[key] = v.astype(like.dtype)
    return out


def _in_range(a: dict, key: str, nominal: Any, r: float) -> None:
    v, nom = a[key], np.broadcast_to(np.asarray(nominal, dtype=float), a[key].shape)
    lo, hi = nom * (1 - r), nom * (1 + r)
    tol = _REL * np.abs(nom) + 1e-300
    if np.any(v < lo - tol) or np.any(v > hi + tol):
        raise _bad(key, f"is outside the config's range (nominal x [1 - {r}, 1 + {r}])")


def check_batch_state(
    batch: Any, arrays: dict, values: dict, BLOCK: int
) -> tuple[dict, dict[str, Any]]:
    """(arrays, values) of a checkpoint checked against ``batch`` (an SWMBatch) and
    converted to its dtypes (``BLOCK``: the batch's samples per refill); ValueError naming
    the first field that fails."""
    from swm_gym.envs.disturbances import KINDS

    mine, _ = batch.get_state()
    a = _arrays(batch, arrays, mine)
    B, c = batch.B, batch.cfg
    j = a["state.k"] - a["state.block_start"]
    if np.any(a["state.block_start"] < 0) or np.any(j < 0) or np.any(j > BLOCK - 1):
        raise _bad("state.block_start", f"must satisfy 0 <= k - block_start <= {BLOCK - 1}")
    ks, kq, n_ramp = a["state.k_spin"], a["state.k_steady"], len(batch.consts.ramp_rows)
    if np.any(ks < 0) or np.any(kq < ks) or np.any(kq - ks > n_ramp):
        raise _bad("state.k_spin", f"must satisfy 0 <= k_spin <= k_steady <= k_spin + {n_ramp}")
    n_rows = batch.consts.rows.shape[0]
    if np.any(a["state.row0"] < 0) or np.any(a["state.row0"] >= n_rows):
        raise _bad("state.row0", f"must be a switching row in [0, {n_rows})")
    if np.any(np.abs(np.linalg.norm(a["state.quat"], axis=1) - 1.0) > 1e-6):
        raise _bad("state.quat", "must be unit quaternions")
    r = c.randomized or {}
    p = c.params
    f = c.plant_factor
    _in_range(a, "plant.inertia", p.rotor.inertia * f("inertia"), r.get("inertia", 0.0))
    _in_range(a, "plant.friction", p.rotor.friction_axes * f("friction"), r.get("friction", 0.0))
    _in_range(a, "plant.curve_scale", f("curve_scale"), r.get("curve_scale", 0.0))
    _in_range(a, "plant.noise_sd", c.nominal_noise_sd, r.get("sensor_noise", 0.0))
    if np.any(np.abs(a["target.amp"]) > math.radians(c.workspace_deg)):
        raise _bad("target.amp", f"must be within the {c.workspace_deg} deg workspace")
    if np.any(a["target.freq"] < 0):
        raise _bad("target.freq", "must be >= 0")
    if not set(np.unique(a["drive.use_external"]).tolist()) <= {0, 1}:
        raise _bad("drive.use_external", "must be 0 or 1")
    if np.any(a["dist.bound"] < 0):
        raise _bad("dist.bound", "must be >= 0")
    if not isinstance(values, dict):
        raise ValueError("env state: the values must be a mapping")
    budget = values.get("budget")
    # the kernel reads sample j + 1 of each call; the budget is the calls left before a refill
    limit = BLOCK - int(j.max()) if B else BLOCK - 1
    if isinstance(budget, bool) or not isinstance(budget, int) or not -BLOCK <= budget <= limit:
        raise _bad("budget", f"must be an integer in [{-BLOCK}, {limit}], got {budget!r}")
    kinds = values.get("dist_kind")
    if not (isinstance(kinds, list) and len(kinds) == B):
        raise _bad("dist_kind", f"must be a list of {B} entries")
    for k in kinds:
        if k is not None and k not in KINDS:
            raise _bad("dist_kind", f"entries must be None or one of {KINDS}, got {k!r}")
    rngs = values.get("rngs")
    if not (isinstance(rngs, list) and len(rngs) == B):
        n = len(rngs) if isinstance(rngs, list) else rngs
        raise ValueError(f"env state: {n} envs' RNG states, this batch has {B}")
    n_streams = len(PURPOSES) if batch.cfg.rng_streams == "independent" else 0
    for i, s in enumerate(rngs):
        if n_streams and not (isinstance(s, list) and len(s) == n_streams):
            raise _bad(f"rngs[{i}]", f"must be a list of {n_streams} states ({PURPOSES})")
        for one in s if n_streams else [s]:
            probe = np.random.default_rng()
            try:
                probe.bit_generator.state = one
            except (TypeError, ValueError, KeyError, OverflowError) as e:
                raise _bad(f"rngs[{i}]", f"is not a numpy bit-generator state: {e}") from None
    return a, {"budget": budget, "dist_kind": list(kinds), "rngs": rngs}
