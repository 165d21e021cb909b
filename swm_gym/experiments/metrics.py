"""Per-episode metrics of the harness and their summary over episodes.

Metrics per episode (the inclination error e = |(alpha - alpha_d, beta - beta_d)|, in deg):

- ``rms_error_deg``: RMS of e over the steady window (the last ``steady_window_s``);
- ``max_ss_error_deg``: the Table 8 metric: the largest |alpha - alpha_d| or |beta - beta_d|
  over the steady window (per axis in ``max_ss_alpha_deg``, ``max_ss_beta_deg``), the
  stepping ripple included;
- ``ss_offset_deg``: the steady-state error in the classical sense, the larger of
  |mean(alpha - alpha_d)| and |mean(beta - beta_d)| over the steady window (per axis in
  ``ss_offset_alpha_deg``, ``ss_offset_beta_deg``);
- ``settling_time_s``: the first time after which the error, with its alpha and beta parts
  averaged over one switching interval (the stepping ripple's period; a trailing moving
  average), stays within ``settle_band_deg`` to the end (None when it never does);
- ``rms_current_a``: RMS of the ten coil currents over the episode (copper loss);
- ``saturation_fraction``: mean fraction of coils at +-u_sat;
- ``spin_rate_error``: mean spin rate minus the commanded rate over the episode [rad/s];
- ``failure_rate``: fraction of episodes that terminated (workspace, synchronism, non-finite).

Policy metrics are means over episodes (failed episodes count in failure_rate only).
A new metric is one entry in :meth:`Recorder.metrics` (and a column in report.py if shown).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from swm_gym.experiments.scenarios import Scenario

__all__ = ["Recorder"]


class Recorder:
    """Per-step traces of a batch of episodes (true state, from the env's accessor) and the
    metrics computed from them."""

    def __init__(self, episodes: int, steps: int, cfg: Any):
        self.ang = np.full((steps, episodes, 2), np.nan)
        self.tgt = np.full((steps, episodes, 2), np.nan)
        self.cur2 = np.full((steps, episodes), np.nan)
        self.sat = np.full((steps, episodes), np.nan)
        self.lag = np.full((steps, episodes), np.nan)
        self.failed = np.zeros(episodes, dtype=bool)
        self.dt = cfg.params.timing.control_period
        self.ripple_steps = max(1, round(cfg.switch_interval / self.dt))

    def record(self, k, ang, tgt, info, alive):
        m = alive
        self.ang[k, m] = ang[m]
        self.tgt[k, m] = tgt[m]
        self.cur2[k, m] = np.mean(info["currents"][m] ** 2, axis=1)
        self.sat[k, m] = info["saturated_fraction"][m]
        self.lag[k, m] = info["sync_lag"][m]
        self.failed |= (info["termination"] > 0) & alive

    def record_one(self, i, k, ang, tgt, info):
        self.ang[k, i] = ang
        self.tgt[k, i] = tgt
        self.cur2[k, i] = np.mean(info["currents"] ** 2)
        self.sat[k, i] = info["saturated_fraction"][0]
        self.lag[k, i] = info["sync_lag"][0]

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
                "saturation_fraction",
                "spin_rate_error",
            )
        }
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
            per["saturation_fraction"].append(float(np.mean(self.sat[:, i])))
            per["spin_rate_error"].append(
                float((self.lag[-1, i] - self.lag[0, i]) / ((T - 1) * self.dt))
            )
        summary: dict[str, Any] = {}
        for key, vals in per.items():
            vals_num = [v for v in vals if v is not None]
            summary[key] = float(np.mean(vals_num)) if vals_num else None
        summary["failure_rate"] = float(np.mean(self.failed))
        return summary, per
