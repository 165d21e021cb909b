"""Resumable training checkpoints: one unit of three files, written so that a kill or a full
disk at any point leaves the previous complete checkpoint as the latest one.

``checkpoints/model_N.pt`` (weights, optimizer, torch RNG; read with ``weights_only``),
``model_N.npz`` (the env, wrapper and PPO arrays; read without pickle, every array's size
checked, :func:`swm_gym.files.load_npz`) and ``model_N.json``, the manifest: the metadata,
the rest of the training state, the schedule, and the SHA-256 of the other two files. Each
file is written atomically and the manifest last, so a checkpoint exists only once it is
whole; :func:`latest_checkpoint` is the highest N whose manifest reads and whose files match
their hashes. A checkpoint restores everything that decides how training continues: the
weights and optimizer, numpy's and torch's RNGs, the envs (exactly, ``SWMBatch.set_state``),
the preprocessing's memory, PPO's last observation, the episode statistics (numbers, checked),
the logger's values not yet written (the last update's ``train/*``), the iteration count,
the rows the logs had, and the wall, eval and env time spent so far.
"""

from __future__ import annotations

import hashlib
import math
import re
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from swm_baselines.safe_format import checkpoint_state, load_checkpoint_state
from swm_gym.files.atomic import DiskFullError, atomic_write, write_json
from swm_gym.files.readers import load_json, load_npz

__all__ = [
    "FORMAT",
    "Chain",
    "latest_checkpoint",
    "load_checkpoint",
    "read_manifest",
    "save_checkpoint",
]

FORMAT = "swm-checkpoint-v2"
FORMATS = ("swm-checkpoint-v1", FORMAT)  # v1: no hashes, ep_info as strings (converted)
_NAME = re.compile(r"model_(\d+)")


class Chain(NamedTuple):
    """One part of the training env: its envs, their timing and their preprocessing."""

    pre: Any  # PreprocessVecEnv
    timed: Any  # TimedVecEnv
    base: Any  # SWMSB3VecEnv


def chains_of(venv) -> tuple[Any, list[Chain]]:
    """(VecMonitor, the parts) of train.make_env's VecEnv."""
    return venv, [Chain(p, p.venv, p.venv.venv) for p in venv.venv.venvs]


def _prefix(k: int, n: int) -> str:
    # one part: the keys of the single-part format (as before mixtures)
    return "" if n == 1 else f"part{k}."


def _flatten_state(st: Any, key: str, out: dict[str, np.ndarray]) -> None:
    """A controller's state (nested NamedTuples of arrays, None for unused parts) as flat
    arrays ``key.field[.sub]`` (the PID's integral: ``pre.base.integral``)."""
    if st is None or (isinstance(st, tuple) and not hasattr(st, "_fields") and not st):
        return
    if isinstance(st, np.ndarray):
        out[key] = st.copy()
    elif isinstance(st, tuple) and hasattr(st, "_fields"):
        for f in st._fields:
            _flatten_state(getattr(st, f), f"{key}.{f}", out)
    else:
        raise ValueError(f"checkpoint: cannot save a controller state of {type(st).__name__}")


def _take(arrays: dict[str, np.ndarray], key: str, like: np.ndarray, where: str) -> np.ndarray:
    """``arrays.pop(key)`` checked against ``like``: shape, a numeric dtype of its kind,
    finite values (ValueError naming the key)."""
    if key not in arrays:
        raise ValueError(f"{where}: the checkpoint has no {key}")
    a = arrays.pop(key)
    if a.shape != like.shape:
        raise ValueError(f"{where}: {key} has shape {a.shape}, expected {like.shape}")
    if a.dtype.kind not in "biuf" or (like.dtype.kind == "f") != (a.dtype.kind == "f"):
        raise ValueError(f"{where}: {key} has dtype {a.dtype}, expected {like.dtype}")
    if a.dtype.kind == "f" and not np.all(np.isfinite(a)):
        raise ValueError(f"{where}: {key} holds non-finite values")
    return a.astype(like.dtype)


def _take_rows(arrays: dict[str, np.ndarray], key: str, n: int, where: str) -> np.ndarray:
    """``arrays.pop(key)``: a finite float array of one row per env (``n`` rows)."""
    a = arrays.get(key)
    if a is None or a.ndim < 1 or a.shape[0] != n:
        raise ValueError(
            f"{where}: {key} must have one row per env ({n}), got {getattr(a, 'shape', None)}"
        )
    return _take(arrays, key, np.zeros(a.shape), where)


def _unflatten_state(template: Any, key: str, arrays: dict[str, np.ndarray], where: str) -> Any:
    """The inverse of :func:`_flatten_state` on the fresh state ``template`` (popping the
    arrays it uses); ValueError for a missing or malformed array."""
    if template is None or (isinstance(template, tuple) and not hasattr(template, "_fields")):
        return template
    if isinstance(template, np.ndarray):
        return _take(arrays, key, template, where)
    return template._replace(
        **{
            f: _unflatten_state(getattr(template, f), f"{key}.{f}", arrays, where)
            for f in template._fields
        }
    )


def _ep_info(entries: Any, where: str) -> list[dict[str, float]]:
    """The episode statistics as numbers (SB3's ``{"r", "l", "t"}``; v1 checkpoints kept
    them as strings, which SB3's log dump cannot average)."""
    if not isinstance(entries, list):
        raise ValueError(f"{where}: train_state.ep_info_buffer must be a list")
    out = []
    for e in entries:
        if not (isinstance(e, dict) and {"r", "l"} <= set(e) and set(e) <= {"r", "l", "t"}):
            raise ValueError(f"{where}: train_state.ep_info_buffer: entries must be {{r, l, t}}")
        try:
            row = {k: float(v) for k, v in e.items() if not isinstance(v, bool)}
        except (TypeError, ValueError):
            raise ValueError(f"{where}: train_state.ep_info_buffer: non-numeric {e!r}") from None
        if len(row) != len(e) or not all(math.isfinite(v) for v in row.values()):
            raise ValueError(f"{where}: train_state.ep_info_buffer: non-finite or bool {e!r}")
        row["l"] = int(row["l"])
        out.append(row)
    return out


def get_train_state(model, venv, extra: dict[str, Any]) -> tuple[dict, dict[str, Any]]:
    """(arrays, JSON values): everything besides the weights that decides how training
    continues (see the module doc); ``extra`` adds the trainer's own counters."""
    mon, chains = chains_of(venv)
    arrays: dict[str, np.ndarray] = {}
    values: dict[str, Any] = {}
    part_values = []
    for k, ch in enumerate(chains):
        pf = _prefix(k, len(chains))
        a, v = ch.base.get_state()
        arrays.update({pf + key: x for key, x in a.items()})
        part_values.append(v)
        st = ch.pre.state
        arrays[pf + "pre.stack"] = st.stack.copy()
        arrays[pf + "pre.raw"] = st.raw.copy()
        _flatten_state(st.base, pf + "pre.base", arrays)
        arrays[pf + "pre.memory.prev_action"] = st.memory.prev_action.copy()
        arrays[pf + "pre.memory.integral"] = st.memory.integral.copy()
        arrays[pf + "pre.memory.started"] = st.memory.started.copy()
    if len(chains) == 1:
        values.update(part_values[0])
    else:
        values["parts"] = part_values
    arrays["ppo.last_obs"] = np.asarray(model._last_obs).copy()
    lstm = getattr(model, "_last_lstm_states", None)  # RecurrentPPO: the rollout's LSTM state
    if lstm is not None:
        for net, hc in (("pi", lstm.pi), ("vf", lstm.vf)):
            for name, t in zip("hc", hc, strict=True):
                arrays[f"ppo.lstm.{net}.{name}"] = t.detach().cpu().numpy().copy()
    arrays["ppo.last_episode_starts"] = np.asarray(model._last_episode_starts).copy()
    arrays["monitor.episode_returns"] = mon.episode_returns.copy()
    arrays["monitor.episode_lengths"] = mon.episode_lengths.copy()
    # SB3's rollout buffer shuffles minibatches with numpy's legacy global RNG
    kind, keys, pos, has_gauss, cached = np.random.get_state()  # noqa: NPY002
    arrays["numpy.mt19937"] = np.asarray(keys)
    lg = model.logger
    values.update(
        numpy_rng=[kind, int(pos), int(has_gauss), float(cached)],
        episode_count=int(mon.episode_count),
        ep_info_buffer=_ep_info([dict(e) for e in (model.ep_info_buffer or [])], "checkpoint"),
        n_updates=int(model._n_updates),
        num_timesteps=int(model.num_timesteps),
        episode_num=int(model._episode_num),
        env_time_s=[float(c.timed.env_time) for c in chains],
        env_steps=[int(c.timed.steps) for c in chains],
        base_time_s=[float(c.pre.base_time) for c in chains],
        # the logger's values of the last update, written with the next rollout's row
        logger={
            k: [_json_number(v), int(lg.name_to_count.get(k, 0)), lg.name_to_excluded.get(k)]
            for k, v in lg.name_to_value.items()
        },
        **extra,
    )
    return arrays, values


def _json_number(v: Any) -> Any:
    if isinstance(v, bool | int | str) or v is None:
        return v
    return float(v)


def set_train_state(model, venv, arrays: dict, values: dict, where: str) -> None:
    """Restore :func:`get_train_state` into a fresh model and env of the same config;
    ValueError naming the first field that does not fit."""
    from collections import deque

    from swm_baselines.agents import PreprocessState

    mon, chains = chains_of(venv)
    arrays = dict(arrays)
    n = venv.num_envs  # before learn() SB3 has no last observation yet: the shapes to expect
    like_obs = np.zeros((n, *venv.observation_space.shape), dtype=venv.observation_space.dtype)
    model._last_obs = _take(arrays, "ppo.last_obs", like_obs, where)
    if getattr(model, "_last_lstm_states", None) is not None:
        import torch

        lstm = model._last_lstm_states
        like = {
            f"ppo.lstm.{n}.{x}": t.detach().cpu().numpy()
            for n, hc in (("pi", lstm.pi), ("vf", lstm.vf))
            for x, t in zip("hc", hc, strict=True)
        }
        if not set(like) <= set(arrays):
            raise ValueError(f"{where}: the checkpoint has no LSTM state (not a recurrent run)")
        h = [torch.as_tensor(_take(arrays, k, v, where)) for k, v in like.items()]
        model._last_lstm_states = type(lstm)((h[0], h[1]), (h[2], h[3]))
    starts = np.ones(n, dtype=bool)
    model._last_episode_starts = _take(arrays, "ppo.last_episode_starts", starts, where)
    mon.episode_returns[:] = _take(arrays, "monitor.episode_returns", mon.episode_returns, where)
    mon.episode_lengths[:] = _take(arrays, "monitor.episode_lengths", mon.episode_lengths, where)
    try:
        mon.episode_count = _nonneg_int(values["episode_count"], "episode_count")
        kind, pos, has_gauss, cached = values["numpy_rng"]
        keys = arrays.pop("numpy.mt19937")
        np.random.set_state((kind, keys, pos, has_gauss, cached))  # noqa: NPY002
    except (KeyError, TypeError, ValueError) as e:
        raise ValueError(
            f"{where}: train_state: the RNG or episode count is malformed: {e}"
        ) from None
    n_parts = len(chains)
    part_values = [values] if n_parts == 1 else values.get("parts")
    if not isinstance(part_values, list) or len(part_values) != n_parts:
        raise ValueError(
            f"{where}: the checkpoint's env has another number of parts than {n_parts}"
        )
    for k, ch in enumerate(chains):
        pf = _prefix(k, n_parts)
        if n_parts == 1:
            mine = dict(arrays)
        else:
            mine = {key[len(pf) :]: x for key, x in arrays.items() if key.startswith(pf)}
        # the preprocessing's memory exists only after a reset: shapes from the env's batch
        stack = _take_rows(mine, "pre.stack", ch.base.num_envs, where)
        raw = _take_rows(mine, "pre.raw", ch.base.num_envs, where)
        ctrl = ch.pre.pre.base  # the residual base controller (None for the other kinds)
        template = ctrl.init_state(ch.base.num_envs) if ctrl is not None else None
        base_state = _unflatten_state(template, "pre.base", mine, where)
        # the learner features' memory (checkpoints before it had none: zeros, the
        # features they trained without)
        memory = ch.pre.pre.features.init_state(ch.base.num_envs)
        memory = type(memory)(*(
            _take(mine, f"pre.memory.{f}", like, where) if f"pre.memory.{f}" in mine else like
            for f, like in zip(memory._fields, memory, strict=True)
        ))  # fmt: skip
        try:
            ch.base.set_state(mine, part_values[k])
        except (KeyError, TypeError) as e:
            raise ValueError(f"{where}: env state is malformed: {type(e).__name__}: {e}") from None
        except ValueError as e:
            raise ValueError(f"{where}: {e}") from None
        ch.pre.state = PreprocessState(stack, raw, base_state, memory)
    model.ep_info_buffer = deque(
        _ep_info(values.get("ep_info_buffer", []), where), maxlen=model._stats_window_size
    )
    model.ep_success_buffer = deque(maxlen=model._stats_window_size)
    for key in ("n_updates", "num_timesteps", "episode_num"):
        values[key] = _nonneg_int(values.get(key), key, where)
    model._n_updates = values["n_updates"]
    model.num_timesteps = values["num_timesteps"]
    model._episode_num = values["episode_num"]

    def per_part(v):  # v1 checkpoints before mixtures kept one number
        return v if isinstance(v, list) else [v]

    for ch, t, st, bt in zip(
        chains,
        per_part(values["env_time_s"]),
        per_part(values["env_steps"]),
        per_part(values["base_time_s"]),
        strict=True,
    ):
        ch.timed.env_time, ch.timed.steps, ch.pre.base_time = float(t), int(st), float(bt)
    lg = model.logger
    pending = values.get("logger") or {}
    if not isinstance(pending, dict):
        raise ValueError(f"{where}: train_state.logger must be a mapping")
    for key, entry in pending.items():
        if not (isinstance(entry, list) and len(entry) == 3):
            raise ValueError(f"{where}: train_state.logger.{key}: [value, count, excluded]")
        lg.name_to_value[key], lg.name_to_count[key] = entry[0], int(entry[1])
        lg.name_to_excluded[key] = tuple(entry[2]) if isinstance(entry[2], list) else entry[2]


def _nonneg_int(v: Any, key: str, where: str = "checkpoint") -> int:
    if isinstance(v, bool) or not isinstance(v, int) or v < 0:
        raise ValueError(f"{where}: train_state.{key} must be an integer >= 0, got {v!r}")
    return v


def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    with path.open("rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def save_checkpoint(
    model, venv, stem: Path, meta: dict, schedule: dict, extra: dict[str, Any]
) -> Path:
    """Write the checkpoint ``stem.{pt,npz,json}`` (the manifest last); returns ``stem.pt``.
    A full disk raises :class:`DiskFullError` naming the latest complete checkpoint, with
    this one's partial files removed."""
    import torch

    arrays, values = get_train_state(model, venv, extra)
    pt, npz, manifest = (stem.with_suffix(s) for s in (".pt", ".npz", ".json"))
    try:
        atomic_write(pt, lambda f: torch.save(checkpoint_state(model), f))
        atomic_write(npz, lambda f: np.savez(f, **arrays))
        full = {
            **meta,
            "format": FORMAT,
            "train_state": values,
            "schedule": schedule,
            "files": {pt.name: _sha256(pt), npz.name: _sha256(npz)},
        }
        write_json(manifest, full)
    except DiskFullError as e:
        for f in (pt, npz):
            f.unlink(missing_ok=True)
        last = latest_checkpoint(stem.parent.parent)
        keep = f"the latest complete checkpoint {last} is kept" if last else "no checkpoint yet"
        raise DiskFullError(e.errno, f"{e.strerror}; {keep}") from None
    return pt


def read_manifest(ckpt: Path) -> dict:
    """The manifest of checkpoint ``ckpt`` (its ``.pt``), checked: format, the files beside
    it and (v2) their hashes; ValueError naming what is wrong."""
    manifest, npz = ckpt.with_suffix(".json"), ckpt.with_suffix(".npz")
    for f in (ckpt, manifest, npz):
        if not f.is_file():
            raise ValueError(f"resume: {f} is missing (an incomplete checkpoint)")
    meta = load_json(manifest)
    if not isinstance(meta, dict) or meta.get("format") not in FORMATS:
        raise ValueError(f"resume: {manifest}: not a swm-gym checkpoint manifest")
    if not isinstance(meta.get("train_state"), dict):
        raise ValueError(f"resume: {manifest}: no train_state")
    if not isinstance(meta.get("schedule"), dict):
        raise ValueError(f"resume: {manifest}: no schedule")
    if meta["format"] == FORMAT:
        files = meta.get("files") or {}
        for f in (ckpt, npz):
            if files.get(f.name) != _sha256(f):
                raise ValueError(f"resume: {f} does not match its manifest (torn or replaced)")
    return meta


def latest_checkpoint(out: Path) -> Path | None:
    """The ``.pt`` of the latest complete checkpoint in ``out/checkpoints`` (None if none)."""
    found = []
    for p in (Path(out) / "checkpoints").glob("model_*.json"):
        m = _NAME.fullmatch(p.stem)
        if m:
            found.append((int(m.group(1)), p.with_suffix(".pt")))
    for _, pt in sorted(found, reverse=True):
        try:
            read_manifest(pt)
        except ValueError:
            continue
        return pt
    return None


def load_checkpoint(model, venv, ckpt: Path, cfg: dict, obs_dim: int) -> dict:
    """Restore checkpoint ``ckpt`` into ``model`` and ``venv``; returns its manifest.
    Everything is checked before anything reaches the model or the compiled env."""
    meta = read_manifest(ckpt)
    if meta.get("kind") != cfg["agent"] or meta.get("observation_dim") != obs_dim:
        raise ValueError(
            f"resume: {ckpt} is a {meta.get('kind')!r} agent with {meta.get('observation_dim')} "
            f"observations; the config trains {cfg['agent']!r} with {obs_dim}"
        )
    if meta.get("algorithm", "ppo") != cfg["algorithm"]:
        raise ValueError(
            f"resume: {ckpt} was trained with {meta.get('algorithm', 'ppo')}; the config "
            f"trains {cfg['algorithm']}"
        )
    arrays = load_npz(ckpt.with_suffix(".npz"))
    where = f"resume: {ckpt.with_suffix('.npz').name}"
    load_checkpoint_state(model, ckpt)
    set_train_state(model, venv, arrays, meta["train_state"], where)
    return meta
