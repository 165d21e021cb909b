"""Per-episode metrics of the harness and their summary over episodes.

Metrics per episode (the inclination error e = |(alpha - alpha_d, beta - beta_d)|, in deg):

- ``rms_error_deg``: RMS of e over the steady window (the last ``steady_window_s``);
- ``max_ss_error_deg``: the Table 8 metric: the largest |alpha - alpha_d| or |beta - beta_d|
  over the steady window (per axis in ``max_ss_alpha_deg``, ``max_ss_beta_deg``), the
  stepping ripple included;
- ``ss_offset_deg``: the steady-state error in the classical sense, the larger of
  |mean(alpha - alpha_d)| and |mean(beta - beta_d)| over the steady window (per axis in
  ``ss_offset_alpha_deg``, ``ss_offset_beta_deg``);
- ``settling_time_s``: the time of the last entry into the band: after it the error, with its
  alpha and beta parts averaged over one switching interval (the stepping ripple's period; a
  trailing moving average), stays within ``settle_band_deg`` to the end (None when it never
  does; ``never_settled_fraction`` counts those episodes);
- ``rms_current_a``: RMS of the ten coil currents over the episode: the copper loss, which the
  spin currents (+-1 A rails) dominate, so it is no effort measure;
- effort, where it is spent: ``rms_inclination_current_a`` (RMS of u - u_spin, the currents
  beyond the switching law), ``rms_feedback_torque_nm`` (RMS of |T_d - T_ff|: the inclination
  torque requested beyond the open-loop feed-forward T_ff at the target pose, control.context;
  for current actions T_d is the torque the inclination currents deliver),
  ``rms_torque_rate_nm`` (RMS of |T_d(k) - T_d(k-1)|: chatter), all three over the steady
  window, as the error is;
- the same on the transient window (every period before the steady window; None when the
  episode is no longer than the window): ``rms_error_transient_deg``,
  ``rms_inclination_current_transient_a``, ``rms_feedback_torque_transient_nm``,
  ``rms_torque_rate_transient_nm`` (:data:`TRANSIENT`);
- ``saturation_fraction``: mean fraction of coils at +-u_sat;
- ``spin_rate_error``: mean spin rate minus the commanded rate over the episode [rad/s];
- ``rms_error_penalized_deg``: the episode's score: rms_error_deg for a surviving episode,
  and for a failed one experiments.stats.fail_score (2 sqrt(2) x the workspace bound, above
  any error a surviving episode can have), so that failing is always worse than surviving;
- ``failure_rate``: fraction of episodes that terminated (workspace, synchronism, non-finite).

Summary: for each metric its mean over the surviving episodes (the score and the failure
rate over all) and its geometric mean ``*_gmean`` with the 95 % interval ``*_gmean_ci95``
(experiments.stats.gmean_ci: a t interval on log values, which reaches its nominal coverage
where the percentile bootstrap of the mean did not; ``*_deterministic`` when every episode
gives the same value), and ``episodes``, the per-episode records. :func:`paired` compares
policies on the same episodes (paired ratios, ties).
A new metric is one entry in :meth:`Recorder.metrics` (and a column in report.py if shown).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from swm_gym.control.context import (
    ControllerContext,
    feedforward_torque,
    model_torque,
    spin_row_currents,
    unpack_obs,
)
from swm_gym.envs.actuation import torque_from_action
from swm_gym.experiments.scenarios import Scenario
from swm_gym.experiments.stats import fail_score, gmean_ci, paired_ratio

__all__ = ["TRANSIENT", "Recorder", "iqm", "iqm_ci_over_runs", "paired"]

# the metrics also reported on the transient window (the periods before the steady window),
# as (name, unit suffix): the steady error and the efforts on the same two named windows
TRANSIENT = (
    ("rms_error", "_deg"),
    ("rms_inclination_current", "_a"),
    ("rms_feedback_torque", "_nm"),
    ("rms_torque_rate", "_nm"),
)


N_BOOTSTRAP = 2000


def iqm(values) -> float | None:
    """The interquartile mean: the mean of the middle 50 % of the values (scipy's
    ``trim_mean(v, 0.25)``), robust to a few outlying runs or episodes (Agarwal et al.,
    "Deep RL at the edge of the statistical precipice", NeurIPS 2021). None for no values."""
    from scipy.stats import trim_mean

    v = np.asarray([x for x in np.ravel(values) if x is not None], dtype=float)
    return float(trim_mean(v, 0.25)) if len(v) else None


def iqm_ci_over_runs(
    runs, n: int = N_BOOTSTRAP, seed: int = 0, trim: float = 0.25
) -> list[float] | None:
    """95 % percentile bootstrap interval of the IQM over runs x episodes (``trim=0``: of the
    mean). ``runs``: a list
    (one entry per training seed) of per-episode values. Two-level bootstrap: resample the
    runs with replacement, then each drawn run's episodes with replacement, so that the
    interval carries the seed-to-seed spread as well as the episode-to-episode one. Seeded:
    deterministic. None for no values; one value gives a zero-width interval."""
    from scipy.stats import trim_mean

    rs = [np.asarray([x for x in r if x is not None], dtype=float) for r in runs]
    rs = [r for r in rs if len(r)]
    if not rs:
        return None
    if sum(len(r) for r in rs) == 1:
        return [float(rs[0][0])] * 2
    rng = np.random.default_rng(seed)
    stats = np.empty(n)
    for b in range(n):
        picks = rng.integers(0, len(rs), len(rs))
        draw = np.concatenate([rs[k][rng.integers(0, len(rs[k]), len(rs[k]))] for k in picks])
        stats[b] = trim_mean(draw, trim)
    return [float(np.percentile(stats, 2.5)), float(np.percentile(stats, 97.5))]


def paired(results: dict, metric: str = "rms_error_penalized_deg") -> dict:
    """Per pair of policies (a, b): the geometric mean over episodes of metric(a) /
    metric(b) with its paired 95 % interval and whether they tie (the interval contains 1;
    experiments.stats.paired_ratio). The episodes are the same for every policy (same seeds,
    same draws), so the pairing removes the episode-to-episode spread."""
    pols = results["policies"]
    vals = {n: [e[metric] for e in m["episodes"]] for n, m in pols.items()}
    out: dict[str, dict] = {}
    for a in pols:
        out[a] = {}
        for b in pols:
            if a == b:
                continue
            r = paired_ratio(vals[a], vals[b])
            out[a][b] = {"ratio": r["ratio"], "ci95": r["ci95"], "tie": r["tie"],
                         "episodes": r["n"]}  # fmt: skip
    return out


def summarize(summary: dict, key: str, values: list) -> None:
    """``key``'s mean, geometric mean and interval (or deterministic flag) into ``summary``."""
    vals = [v for v in values if v is not None]
    summary[key] = float(np.mean(vals)) if vals else None
    g = gmean_ci(vals)
    summary[f"{key}_gmean"] = g["gmean"]
    summary[f"{key}_gmean_ci95"] = g["ci95"]
    summary[f"{key}_deterministic"] = g["deterministic"]


class Recorder:
    """Per-step traces of a batch of episodes (true state, from the env's accessor; effort
    from the actions and the nominal model of the env's context) and the metrics computed
    from them."""

    def __init__(self, episodes: int, steps: int, cfg: Any, ctx: ControllerContext):
        self.ang = np.full((steps, episodes, 2), np.nan)
        self.tgt = np.full((steps, episodes, 2), np.nan)
        self.cur2 = np.full((steps, episodes), np.nan)
        self.inc2 = np.full((steps, episodes), np.nan)
        self.T_d = np.full((steps, episodes, 3), np.nan)
        self.T_ff = np.full((steps, episodes, 3), np.nan)
        self.sat = np.full((steps, episodes), np.nan)
        self.lag = np.full((steps, episodes), np.nan)
        self.failed = np.zeros(episodes, dtype=bool)
        self.fail_step = np.full(episodes, steps, dtype=np.int64)
        self.ctx = ctx
        self.action_mode = cfg.action_mode
        self.workspace_deg = float(cfg.workspace_deg)
        self.dt = cfg.params.timing.control_period
        self.ripple_steps = max(1, round(cfg.switch_interval / self.dt))

    def record(self, idx, k, after, before, obs, actions, info, alive) -> None:
        """Step k of episodes ``idx``: the true state ``after`` the step (and ``before`` it,
        for the feed-forward), the observation the policy acted on, its actions, the info."""
        m = np.asarray(alive, dtype=bool)
        i = np.asarray(idx)[m]
        if len(i) == 0:
            return
        self.ang[k, i] = after.euler[m, :2]
        self.tgt[k, i] = after.target[m]
        self.cur2[k, i] = np.mean(info["currents"][m] ** 2, axis=1)
        self.inc2[k, i] = info["inclination_current_a"][m] ** 2
        self.sat[k, i] = info["saturated_fraction"][m]
        self.lag[k, i] = info["sync_lag"][m]
        ctx = self.ctx
        o = unpack_obs(np.asarray(obs)[m], ctx.observation_mode)
        euler = before.euler[m]
        T_ff = feedforward_torque(ctx, before.target[m], euler[:, 2], o.theta)
        if self.action_mode == "torque":
            T_d = torque_from_action(np.asarray(actions)[m], ctx.torque_scale)
        else:  # the inclination torque the current actions deliver
            du = info["currents"][m] - spin_row_currents(ctx, o.theta)
            T_d = model_torque(ctx, euler, du)
            T_d[:, 2] = 0.0
        self.T_d[k, i] = T_d
        self.T_ff[k, i] = T_ff
        term = np.asarray(info["termination"])[m] > 0
        newly = i[term & ~self.failed[i]]
        self.failed[newly] = True
        self.fail_step[newly] = k + 1

    def metrics(self, sc: Scenario) -> tuple[dict, dict]:
        err = np.degrees(self.ang - self.tgt)  # (T, E, 2)
        e = np.hypot(err[..., 0], err[..., 1])
        T = e.shape[0]
        w = max(1, round(sc.steady_window_s / self.dt))
        ok = ~self.failed
        per: dict[str, list] = {
            k: []
            for k in (
                "rms_error_deg",
                "max_ss_error_deg",
                "max_ss_alpha_deg",
                "max_ss_beta_deg",
                "ss_offset_deg",
                "ss_offset_alpha_deg",
                "ss_offset_beta_deg",
                "settling_time_s",
                "rms_current_a",
                "rms_inclination_current_a",
                "rms_feedback_torque_nm",
                "rms_torque_rate_nm",
                "saturation_fraction",
                "spin_rate_error",
                *(f"{m}_transient{u}" for m, u in TRANSIENT),
            )
        }
        fb = np.linalg.norm(self.T_d - self.T_ff, axis=-1)  # (T, E)
        rate = np.linalg.norm(np.diff(self.T_d, axis=0), axis=-1)  # (T - 1, E)
        for i in np.flatnonzero(ok):
            ew = e[T - w :, i]
            per["rms_error_deg"].append(float(np.sqrt(np.mean(ew**2))))
            a_max = float(np.max(np.abs(err[T - w :, i, 0])))
            b_max = float(np.max(np.abs(err[T - w :, i, 1])))
            per["max_ss_alpha_deg"].append(a_max)
            per["max_ss_beta_deg"].append(b_max)
            per["max_ss_error_deg"].append(max(a_max, b_max))
            a_off = float(abs(np.mean(err[T - w :, i, 0])))
            b_off = float(abs(np.mean(err[T - w :, i, 1])))
            per["ss_offset_alpha_deg"].append(a_off)
            per["ss_offset_beta_deg"].append(b_off)
            per["ss_offset_deg"].append(max(a_off, b_off))
            n = self.ripple_steps
            c = np.cumsum(np.concatenate([np.zeros((1, 2)), err[:, i]]), axis=0)
            lo = np.maximum(np.arange(1, T + 1) - n, 0)
            err_avg = (c[1:] - c[lo]) / (np.arange(1, T + 1) - lo)[:, None]
            outside = np.flatnonzero(np.hypot(err_avg[:, 0], err_avg[:, 1]) > sc.settle_band_deg)
            settle = (
                None
                if len(outside) and outside[-1] == T - 1
                else (float((outside[-1] + 1) * self.dt) if len(outside) else 0.0)
            )
            per["settling_time_s"].append(settle)
            per["rms_current_a"].append(float(np.sqrt(np.mean(self.cur2[:, i]))))
            # the efforts on the error's windows: steady (the last w periods) and transient
            # (the periods before it; None if there are none); a rate at period k is
            # T_d(k) - T_d(k - 1), so the steady window's rates start at index T - w - 1
            steady, trans = slice(T - w, T), slice(0, T - w)
            r_steady, r_trans = slice(max(T - w - 1, 0), T - 1), slice(0, max(T - w - 1, 0))

            def rms(x, sl):
                v = x[sl]
                return float(np.sqrt(np.mean(v**2))) if v.size else None

            for key, x, s_st, s_tr in (
                ("rms_inclination_current_a", np.sqrt(self.inc2[:, i]), steady, trans),
                ("rms_feedback_torque_nm", fb[:, i], steady, trans),
                ("rms_torque_rate_nm", rate[:, i], r_steady, r_trans),
                ("rms_error_deg", e[:, i], None, trans),
            ):
                if s_st is not None:
                    per[key].append(rms(x, s_st) if x.size else 0.0)
                base, unit = key.rsplit("_", 1)
                per[f"{base}_transient_{unit}"].append(rms(x, s_tr))
            per["saturation_fraction"].append(float(np.mean(self.sat[:, i])))
            per["spin_rate_error"].append(
                float((self.lag[-1, i] - self.lag[0, i]) / ((T - 1) * self.dt))
            )
        summary: dict[str, Any] = {}
        for key, vals in per.items():
            if key in ("settling_time_s", "spin_rate_error"):  # may be 0 or negative
                vals_num = [v for v in vals if v is not None]
                summary[key] = float(np.mean(vals_num)) if vals_num else None
            else:
                summarize(summary, key, vals)
        summary["failure_rate"] = float(np.mean(self.failed))
        # the score: a failed episode scores above any surviving one (experiments.stats)
        pen = np.full(e.shape[1], fail_score(self.workspace_deg))
        pen[ok] = per["rms_error_deg"]
        summarize(summary, "rms_error_penalized_deg", pen.tolist())
        settled = per["settling_time_s"]
        summary["never_settled_fraction"] = (
            float(np.mean([s is None for s in settled])) if settled else None
        )
        # per-episode records (None for the survivors-only metrics of a failed episode)
        pos = {int(i): j for j, i in enumerate(np.flatnonzero(ok))}
        episodes: list[dict[str, Any]] = []
        for ep in range(e.shape[1]):
            row: dict[str, Any] = {"episode": ep, "failed": bool(self.failed[ep])}
            j = pos.get(ep)
            for key, vals in per.items():
                row[key] = None if j is None else vals[j]
            row["rms_error_penalized_deg"] = float(pen[ep])
            episodes.append(row)
        summary["episodes"] = episodes
        return summary, per
