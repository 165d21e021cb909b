"""RL agents on SWM: the wrappers they train with and the policies they are evaluated as.

Four kinds (``kind`` in the config and in a model's metadata):

- ``ppo``: SB3 PPO on the full observation, torque actions: the agent is the whole
  inclination controller.
- ``residual``: the action is the strongest classical controller's (``residual_base``,
  default ``pid``) plus ``residual_scale`` x the agent's action, clipped to [-1, 1]; the
  agent sees the full observation and learns a correction.
- ``orientation``: the observation the high-gain observer gets (``observation_mode=
  "orientation"``: measured angles with noise, no rates), the last ``frame_stack``
  observations stacked (oldest first), so that the MLP can difference them.
- ``residual_orientation``: a residual on the orientation-only observation, on a base
  controller of that group (``pid-kalman-observer`` ...).

Any kind may add learner features to its observation (``features``: swm_baselines.features).

Any kind may be trained with sb3-contrib's RecurrentPPO (``algorithm: recurrent_ppo``): the
policy then carries an LSTM state through the episode (:class:`RLPolicy` keeps it per env).

The same :class:`Preprocess` (frame stack, residual base controller) runs in training (as an
SB3 ``VecEnvWrapper``) and in evaluation (inside :class:`RLPolicy`), so a shipped model is
evaluated exactly as it was trained. Needs the ``train`` extra (torch, stable-baselines3).
"""

from __future__ import annotations

import math
import time
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np
from stable_baselines3.common.vec_env import VecEnvWrapper

from swm_baselines.features import Features, MemoryState, check_features, features_dim
from swm_baselines.registry import PRETRAINED, pretrained_names
from swm_baselines.safe_format import load_policy
from swm_baselines.train_config import AGENT_KINDS, ORIENTATION_KINDS, RESIDUAL_KINDS
from swm_baselines.vec_envs import ConcatVecEnv, TimedVecEnv
from swm_gym.control.context import context_from_env
from swm_gym.control.registry import CONTROLLERS
from swm_gym.envs.layout import layout
from swm_gym.files.readers import load_json

__all__ = [
    "KINDS",
    "ConcatVecEnv",
    "Preprocess",
    "PreprocessState",
    "PreprocessVecEnv",
    "RLPolicy",
    "RecurrentState",
    "TimedVecEnv",
    "load_agent",
    "pretrained_names",
    "scenario_context",
]

KINDS = AGENT_KINDS
FEATURE_BOUND = 1e3  # the observation space's bound on a learner feature (they are O(1))


class PreprocessState(NamedTuple):
    """The preprocessing's memory for a batch: the frame stack, the raw observation of the
    step, the residual base controller's state and the learner features' memory."""

    stack: np.ndarray  # (B, frame_stack, obs_dim) scaled observations, oldest first
    raw: np.ndarray  # (B, obs_dim) the env's observation of this step
    base: Any  # the base controller's state (None without one)
    memory: MemoryState  # the features' (swm_baselines.features): previous action, integral
    # the base's (action, next state) at raw where the base_action feature needed it first
    # (the action uses it instead of acting twice); None otherwise
    acted: Any = None


class Preprocess:
    """Frame stacking, the learner features (swm_baselines.features; after the stack) and the
    residual base controller, batched; identical in training and evaluation. Immutable, with
    its state passed in and returned: ``reset(raw, state, idx)`` and ``step(raw, state)`` map
    env observations to the agent's, ``action(a, state)`` maps the agent's action to the
    env's (uses the raw observation of the same step)."""

    def __init__(
        self,
        kind: str,
        ctx,
        frame_stack: int = 1,
        residual_base: str | None = None,
        residual_scale: float = 0.0,
        normalize_obs: bool = False,
        features: tuple[str, ...] | list[str] = (),
        integral_tau: float = 0.05,
    ):
        if kind not in KINDS:
            raise ValueError(f"kind: unknown {kind!r}; use one of {KINDS}")
        if frame_stack < 1:
            raise ValueError("frame_stack: must be >= 1")
        self.kind = kind
        self.frame_stack = int(frame_stack)
        self.base = None
        self.residual_scale = float(residual_scale)
        if kind in RESIDUAL_KINDS:
            if residual_base not in CONTROLLERS:
                raise ValueError(f"residual_base: unknown controller {residual_base!r}")
            if not self.residual_scale > 0:
                raise ValueError("residual_scale: must be > 0 for a residual agent")
            self.base = CONTROLLERS[residual_base].factory(ctx, residual_base)
        # fixed observation scaling: the typical magnitudes declared in swm_gym.envs.layout
        self.scale = layout(ctx.observation_mode).scale if normalize_obs else None
        if ctx.action_mode != "torque":
            raise ValueError(f"Preprocess: agents act in torque mode, not {ctx.action_mode!r}")
        self.features = Features(
            check_features(list(features), kind, kind in RESIDUAL_KINDS),
            ctx,
            2,
            integral_tau,
            self.base,
        )

    def _out(self, stack, raw, memory, base) -> tuple[np.ndarray, PreprocessState]:
        """The agent's observation and the state at raw (the base acts here if a feature
        shows its action)."""
        x = stack.reshape(raw.shape[0], -1)
        acted = None
        if "base_action" in self.features.names:
            acted = self.base.act(raw, base)
        if self.features.dim:
            feats = self.features.compute(raw, memory, base, None if acted is None else acted[0])
            x = np.concatenate([x, feats], axis=1)
        return x.astype(np.float32), PreprocessState(stack, raw, base, memory, acted)

    def scaled(self, raw: np.ndarray) -> np.ndarray:
        return raw / self.scale if self.scale is not None else raw

    def reset(
        self, raw: np.ndarray, state: PreprocessState | None = None, idx: np.ndarray | None = None
    ) -> tuple[np.ndarray, PreprocessState]:
        """Start episodes (all, or the envs ``idx`` of ``state``) at observation raw (B, d)."""
        raw = np.asarray(raw, dtype=np.float64)
        B = raw.shape[0]
        x = self.scaled(raw)
        feat = self.features
        if state is None or idx is None or state.stack.shape[0] != B:
            stack = np.repeat(x[:, None, :], self.frame_stack, axis=1)
            base = self.base.init_state(B) if self.base is not None else None
            memory = feat.observe(raw, feat.init_state(B))
        else:
            stack = state.stack.copy()
            stack[idx] = x[idx, None, :]
            base = state.base
            if self.base is not None:
                base = self.base.restart(base, idx)
            memory = feat.restart(state.memory, idx)  # (copies) rows idx from zero
            memory.integral[idx] = feat.observe(raw, memory).integral[idx]
        return self._out(stack, raw, memory, base)

    def step(self, raw: np.ndarray, state: PreprocessState) -> tuple[np.ndarray, PreprocessState]:
        raw = np.asarray(raw, dtype=np.float64)
        stack = np.concatenate([state.stack[:, 1:], self.scaled(raw)[:, None, :]], axis=1)
        memory = self.features.observe(raw, state.memory)
        return self._out(stack, raw, memory, state.base)

    def action(self, a: np.ndarray, state: PreprocessState) -> tuple[np.ndarray, PreprocessState]:
        a = np.asarray(a, dtype=np.float64)
        if self.base is None:
            out = np.clip(a, -1.0, 1.0)
        else:
            acted = state.acted
            base_a, base_state = (
                acted if acted is not None else self.base.act(state.raw, state.base)
            )
            out = np.clip(base_a + self.residual_scale * np.clip(a, -1, 1), -1, 1)
            state = state._replace(base=base_state, acted=None)
        return out, state._replace(memory=self.features.acted(out, state.memory))

    def terminal(
        self, raw: np.ndarray, term: np.ndarray, idx: np.ndarray, before: PreprocessState
    ) -> np.ndarray:
        """The agent's observations (len(idx), dim) of the envs ``idx`` at their terminal
        observations ``term`` (rows of idx), as :meth:`step` from ``before`` would give
        them had the env not reset (``raw``: the step's observations of the whole batch)."""
        full = np.array(raw, dtype=np.float64)
        full[idx] = term
        return self.step(full, before)[0][idx]


class PreprocessVecEnv(VecEnvWrapper):
    """:class:`Preprocess` as an SB3 VecEnv wrapper (training)."""

    def __init__(self, venv, pre: Preprocess, rate_weight: float = 0.0):
        import gymnasium as gym

        d = venv.observation_space.shape[0] * pre.frame_stack + pre.features.dim
        h = venv.observation_space.high.astype(np.float64)
        if pre.scale is not None:
            h = h / pre.scale
        high = np.tile(h, pre.frame_stack)
        high = np.concatenate([high, np.full(pre.features.dim, FEATURE_BOUND)]).astype(np.float32)
        obs_space = gym.spaces.Box(-high, high, (d,), np.float32)
        super().__init__(venv, observation_space=obs_space)
        self.pre = pre
        self.state: PreprocessState | None = None  # the wrapper holds the preprocessing state
        self.base_time = 0.0  # wall time in the residual base controller [s]
        if not (isinstance(rate_weight, int | float) and 0 <= rate_weight < math.inf):
            raise ValueError(f"rate_weight: must be a number >= 0, got {rate_weight!r}")
        self.rate_weight = float(rate_weight)
        self._rate = np.zeros(self.num_envs)  # this step's action rate term mean((a - a')^2)

    def reset(self):
        out, self.state = self.pre.reset(self.venv.reset())
        return out

    def step_async(self, actions):
        t = time.perf_counter()
        assert self.state is not None, "reset() before step()"
        mem = self.state.memory
        a, self.state = self.pre.action(actions, self.state)
        self.base_time += time.perf_counter() - t
        if self.rate_weight:  # no rate on an episode's first action: it has no previous one
            self._rate = np.where(mem.started, ((a - mem.prev_action) ** 2).mean(axis=1), 0.0)
        self.venv.step_async(a)

    def step_wait(self):
        obs, rew, dones, infos = self.venv.step_wait()
        if self.rate_weight:  # the training reward's torque-rate penalty (not on a failure)
            failed = np.array([info.get("termination", 0) > 0 for info in infos])
            rew = (rew - np.where(failed, 0.0, self.rate_weight * self._rate)).astype(rew.dtype)
        # SB3 resets finished envs inside step_wait: obs[i] is already the new episode's first
        # observation; restart the stack (and the base controller) there
        before = self.state
        out, self.state = self.pre.step(obs, self.state)
        done_idx = np.flatnonzero(dones)
        if len(done_idx):
            have = [i for i in done_idx if infos[i].get("terminal_observation") is not None]
            if have:
                term = np.array([infos[i]["terminal_observation"] for i in have], np.float64)
                rows = self.pre.terminal(obs, term, np.array(have), before)
                for i, row in zip(have, rows, strict=True):
                    infos[i]["terminal_observation"] = row
            out, self.state = self.pre.reset(obs, self.state, done_idx)
        return out, rew, dones, infos


class RecurrentState(NamedTuple):
    """A recurrent agent's memory for a batch: the preprocessing's and the LSTM's."""

    pre: PreprocessState
    lstm: tuple  # sb3-contrib's (pi (h, c), vf (h, c)) as numpy arrays


class RLPolicy:
    """A trained agent as a harness :class:`swm_gym.evaluation.Policy` (deterministic). A
    recurrent agent (RecurrentPPO) starts each episode from a zero LSTM state and carries it
    from step to step in the policy state (:class:`RecurrentState`)."""

    def __init__(self, model, meta: dict, ctx, name: str):
        self.model = model
        self.meta = meta
        self.name = name
        self.ctx = ctx
        self.recurrent = meta.get("algorithm", "ppo") == "recurrent_ppo"
        # the env id it was trained on (leaderboards label it: an agent trained on v0 and
        # evaluated on v1 says so)
        self.trained_on = meta.get("env_id")
        self.env_overrides = {
            "action_mode": "torque",
            "observation_mode": "orientation" if meta["kind"] in ORIENTATION_KINDS else "full",
        }
        self.pre = Preprocess(
            meta["kind"],
            ctx,
            meta.get("frame_stack", 1),
            meta.get("residual_base"),
            meta.get("residual_scale", 0.0),
            bool(meta.get("normalize_obs", False)),
            tuple(meta.get("features") or ()),
            float(meta.get("integral_tau", 0.05)),
        )

    def init_state(self, num_envs: int) -> PreprocessState | RecurrentState | None:
        return None  # the preprocessing (and an LSTM) starts at the first observation

    def act(self, obs: np.ndarray, state: PreprocessState | RecurrentState | None):
        obs = np.asarray(obs, dtype=np.float64)
        pre, lstm = (state, None) if not isinstance(state, RecurrentState) else state
        x, pre = self.pre.step(obs, pre) if pre is not None else self.pre.reset(obs)
        if self.recurrent:
            start = np.full(obs.shape[0], lstm is None)  # a zero LSTM state on the first step
            a, lstm = self.model.predict(x, state=lstm, episode_start=start, deterministic=True)
        else:
            a, _ = self.model.predict(x, deterministic=True)
        a, pre = self.pre.action(np.asarray(a).reshape(obs.shape[0], -1), pre)
        return a, (RecurrentState(pre, lstm) if self.recurrent else pre)


def _check_meta(meta: Any, where: str) -> dict:
    if not isinstance(meta, dict) or not {"kind", "observation_dim"} <= set(meta):
        raise ValueError(f"{where}: metadata must have 'kind' and 'observation_dim'")
    if meta["kind"] not in KINDS:
        raise ValueError(f"{where}: unknown agent kind {meta['kind']!r}")
    if meta.get("algorithm", "ppo") not in ("ppo", "recurrent_ppo"):
        raise ValueError(f"{where}: unknown algorithm {meta['algorithm']!r}")
    try:
        check_features(meta.get("features"), meta["kind"], meta["kind"] in RESIDUAL_KINDS)
    except ValueError as e:
        raise ValueError(f"{where}: {e}") from None
    tau = meta.get("integral_tau", 0.05)
    if isinstance(tau, bool) or not isinstance(tau, int | float) or not 0 < tau < math.inf:
        raise ValueError(f"{where}: integral_tau must be a number > 0, got {tau!r}")
    for key, hi in (("observation_dim", 1 << 16), ("frame_stack", 64)):
        v = meta.get(key, 1)
        if isinstance(v, bool) or not isinstance(v, int) or not 1 <= v <= hi:
            raise ValueError(f"{where}: {key} must be an integer in [1, {hi}], got {v!r}")
    return dict(meta)


def scenario_context(scenario, kind: str):
    """(controller context, observation size) of a scenario's env as an agent of ``kind``
    sees it (torque actions; orientation-only observations for that kind); SWM-v0's
    defaults for ``scenario=None``."""
    import gymnasium as gym

    env_kwargs = {} if scenario is None else dict(scenario.env_kwargs)
    env_kwargs.pop("horizon_steps", None)
    for k in ("target_deg", "disturbance_freq_hz"):
        if env_kwargs.get(k) is not None:
            env_kwargs[k] = tuple(env_kwargs[k])
    env_id = "SWM-v0" if scenario is None else scenario.env_id
    mode = "orientation" if kind in ORIENTATION_KINDS else "full"
    env = gym.make(env_id, **{**env_kwargs, "action_mode": "torque", "observation_mode": mode})
    try:
        return context_from_env(env), int(env.observation_space.shape[0])
    finally:
        env.close()


def load_agent(name_or_path: str, scenario=None, trust_pickle: bool = False):
    """An agent by pretrained name (``pretrained/NAME.pt`` + ``NAME.json``) or by path to its
    weights (``.pt``, safe: swm_baselines.safe_format) with the ``.json`` beside it. An SB3
    ``.zip`` is loaded only with ``trust_pickle=True``: SB3 unpickles parts of it, which runs
    whatever code the file carries. Clear ValueErrors for a missing, corrupt or mismatched
    file."""

    p = Path(name_or_path)
    if p.suffix not in (".pt", ".zip"):
        p = PRETRAINED / f"{name_or_path}.pt"
    meta_path = p.with_suffix(".json")
    if not p.is_file():
        known = ", ".join(pretrained_names()) or "none"
        raise ValueError(f"agent {name_or_path!r}: no model file {p} (pretrained: {known})")
    if p.suffix == ".zip" and not trust_pickle:
        raise ValueError(
            f"agent {name_or_path!r}: {p} is an SB3 zip, and loading one unpickles code it "
            "carries (a crafted file runs arbitrary code). Load agents from the safe format "
            "(NAME.pt + NAME.json, which `swm-gym train` writes; scripts/convert_agents.py "
            "converts a zip you trust), or pass --trust-pickle if you trust this file's source"
        )
    if not meta_path.is_file():
        raise ValueError(f"agent {name_or_path!r}: no metadata {meta_path} beside the model")
    try:
        meta = _check_meta(load_json(meta_path, max_bytes=16 << 20), str(meta_path))
    except ValueError as e:
        raise ValueError(f"agent {name_or_path!r}: {e}") from None
    if p.suffix == ".pt":
        model = load_policy(p, meta, f"agent {name_or_path!r}")
    else:
        from stable_baselines3 import PPO

        algo: Any = PPO
        if meta.get("algorithm", "ppo") == "recurrent_ppo":
            from sb3_contrib import RecurrentPPO

            algo = RecurrentPPO
        try:
            model = algo.load(str(p), device="cpu")
        except Exception as e:  # SB3 raises many kinds (zip, pickle, key) for bad files
            raise ValueError(
                f"agent {name_or_path!r}: cannot load {p}: {type(e).__name__}: {e}"
            ) from e
    want = meta["observation_dim"]
    got = model.observation_space.shape
    if got != (want,):
        raise ValueError(
            f"agent {name_or_path!r}: the model expects observations of shape {got}, its "
            f"metadata says ({want},): mismatched files"
        )
    ctx, env_obs = scenario_context(scenario, meta["kind"])
    obs_dim = env_obs * int(meta.get("frame_stack", 1)) + features_dim(meta.get("features"))
    if obs_dim != want:
        raise ValueError(
            f"agent {name_or_path!r}: trained on {want} observation entries, the scenario's "
            f"env gives {obs_dim}: mismatched env options"
        )
    return RLPolicy(model, meta, ctx, name=p.stem)
