"""Results as files: ``results.json``, ``results.md`` and (with matplotlib) plots."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from swm_gym.experiments.numbers import column, plural, with_ci
from swm_gym.files.atomic import save_figure, use_file_backend, write_text

__all__ = ["write_results"]


def write_results(res: dict, out: Path) -> list[Path]:
    """Write ``results.json``, ``results.md`` and (with matplotlib) plots into ``out``."""
    out.mkdir(parents=True, exist_ok=True)
    clean = {k: v for k, v in res.items() if not k.startswith("_")}
    write_text(out / "results.json", json.dumps(clean, indent=1))
    cols = [
        "rms_error_deg",
        "rms_error_penalized_deg",
        "max_ss_error_deg",
        "ss_offset_deg",
        "settling_time_s",
        "rms_inclination_current_a",
        "rms_feedback_torque_nm",
        "rms_torque_rate_nm",
        "rms_current_a",
        "failure_rate",
    ]
    first: dict = next(iter(res["policies"].values()), {})
    if "clean_rms_error_deg" in first:
        cols[1:1] = ["clean_rms_error_deg", "disturbance_rms_error_deg"]
    seed = "per-episode seeds" if res.get("seed") is None else f"seed {res['seed']}"
    lines = [f"**PARTIAL**: {res['partial']}.", ""] if res.get("partial") else []
    lines += [
        f"# {res['scenario']}: {plural(res['episodes'], 'episode')}, {seed}",
        "",
        "Geometric means over episodes; [lo, hi]: their 95 % t interval on logs ('det.': "
        "every episode gives the same value; settling time and failure rate: means). "
        "score: the episode score, the steady RMS error where the episode survives (a failure "
        "scores above any survival). RMS current is the copper loss (spin-dominated); the "
        "effort is the tilt current, the feedback torque and its rate "
        "(swm_gym.experiments.metrics; results.json names each by its key).",
        "",
        "| policy | " + " | ".join(column(c) for c in cols) + " |",
        "|---" * (len(cols) + 1) + "|",
    ]
    for name, m in res["policies"].items():
        cells = []
        for c in cols:
            v = m.get(f"{c}_gmean", m.get(c))
            det = bool(m.get(f"{c}_deterministic"))
            cells.append(with_ci(v, m.get(f"{c}_gmean_ci95"), det))
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    write_text(out / "results.md", "\n".join(lines) + "\n")
    written = [out / "results.json", out / "results.md"]
    try:
        import matplotlib

        use_file_backend(matplotlib)
        import matplotlib.pyplot as plt
    except ImportError:
        return written
    fig, ax = plt.subplots(2, 1, figsize=(8, 5), sharex=True)
    for j, (name, rec) in enumerate(res["_traces"].items()):
        t = np.arange(rec.ang.shape[0]) * rec.dt
        for i in range(2):
            ax[i].plot(t, np.degrees(rec.ang[:, 0, i]), lw=0.8, label=name)
            if j == 0:  # the same target for every policy
                ax[i].plot(t, np.degrees(rec.tgt[:, 0, i]), "k--", lw=0.8, label="target")
    ax[0].set_ylabel("alpha [deg] (episode 0)")
    ax[1].set_ylabel("beta [deg]")
    ax[1].set_xlabel("time [s]")
    ax[0].legend(fontsize=7)
    fig.tight_layout()
    save_figure(fig, out / "inclination.png")
    plt.close(fig)
    fig, ax = plt.subplots(figsize=(6, 4))
    for name, rec in res["_traces"].items():
        err = np.degrees(rec.ang - rec.tgt)
        e = np.hypot(err[..., 0], err[..., 1])
        w = max(1, e.shape[0] // 2)
        vals = e[-w:].ravel()
        vals = vals[np.isfinite(vals)]
        if len(vals):
            lo, hi = float(vals.min()), float(vals.max())
            span = max(hi - lo, 1e-3)  # a constant error still gets a visible bar
            ax.hist(
                vals,
                bins=60,
                range=(lo - 0.05 * span, hi + 0.05 * span),
                histtype="step",
                label=name,
            )
    ax.set_xlabel("inclination error in the second half [deg]")
    ax.legend(fontsize=7)
    fig.tight_layout()
    save_figure(fig, out / "error_distribution.png")
    plt.close(fig)
    return [*written, out / "inclination.png", out / "error_distribution.png"]
