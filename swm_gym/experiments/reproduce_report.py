"""The report of ``swm-gym reproduce``: paper.md (the tables beside the paper's numbers) and
the figures (Figs. 7-9, the torque curve, Table 8's readings), from its results."""

from __future__ import annotations

import math
import sys
from pathlib import Path
from typing import Any

import numpy as np

from swm_gym.experiments.paper_data import PAPER_TABLE8, TABLE8_TIE_DEG
from swm_gym.files.atomic import save_figure, use_file_backend

__all__ = ["paper_figures", "paper_markdown", "readings_figure", "readings_markdown"]


def _log(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


def _fmt_ev(ev: list[list[float]], scale: float = 1.0) -> str:
    seen, parts = set(), []
    for re, im in ev:
        key = (round(re / scale, 4), round(abs(im) / scale, 4))
        if key in seen:
            continue
        seen.add(key)
        parts.append(f"{key[0]:.4f}" + (f" ± {key[1]:.4f}j" if key[1] else ""))
    return "; ".join(parts)


def paper_markdown(res: dict[str, Any]) -> str:
    L = ["# The paper, reproduced (`swm-gym reproduce`)", ""]
    L += ["## Table 1 (switching rows, independent pairs 1-5)", ""]
    L += [
        "| row | " + " | ".join(str(i + 1) for i in range(len(res["table1"]))) + " |",
        "|---" * (len(res["table1"]) + 1) + "|",
        "| N/S | " + " | ".join(res["table1"]) + " |",
        "",
    ]
    L += [
        "## Table 4 (step orders)",
        "",
        "| n | ψ [deg] | sequence | period [deg] |",
        "|---|---|---|---|",
    ]
    L += [
        f"| {r['n']} | {r['psi_deg']:g} | {' '.join(map(str, r['sequence']))} | "
        f"{r['period_deg']:g} |"
        for r in res["table4"]
    ]
    L += [
        "",
        "## Table 5 (at Δt_s = 1 ms)",
        "",
        "| n | ω_s [rad/s] | T [s] | spin [rpm] |",
        "|---|---|---|---|",
    ]
    L += [
        f"| {r['n']} | {r['omega_s_rad_s']:.1f} | {r['period_s']:.3f} | {r['spin_rpm']:.0f} |"
        for r in res["table5"]
    ]
    ev, evp = res["eigenvalues"], res["eigenvalues_paper"]
    L += [
        "",
        "## Eigenvalues",
        "",
        "| | ours | paper |",
        "|---|---|---|",
        f"| PD | {_fmt_ev(ev['pd'])} | {_fmt_ev(evp['pd'])} |",
        f"| observer (×100) | {_fmt_ev(ev['observer'], 100)} | {_fmt_ev(evp['observer'], 100)} |",
        "",
    ]
    for title, key in (
        ("1 ms control period (the env's)", "table8"),
        ("0.1 ms control period (continuous-time limit)", "table8_fine"),
    ):
        t8 = res[key]
        L += [
            f"## Table 8: max steady-state error under T_ext = [0.05, 0, 0] N·m, {title}",
            "",
            "| controller | α max [deg] | β max [deg] | α offset [deg] | β offset [deg] | "
            "paper α | paper β |",
            "|---|---|---|---|---|---|---|",
        ]
        for k, r in t8.items():
            if not isinstance(r, dict) or k == "paper":
                continue
            pp = res["table8"]["paper"].get(k)
            pa = f"{pp['alpha_deg']:.2f}" if pp else "–"
            pb = f"{pp['beta_deg']:.2f}" if pp else "–"
            if r["alpha_deg"] is None:
                L.append(f"| {k} | failed | | | | {pa} | {pb} |")
                continue
            L.append(
                f"| {k} | {r['alpha_deg']:.3f} | {r['beta_deg']:.3f} | "
                f"{r['alpha_offset_deg']:.4f} | {r['beta_offset_deg']:.4f} | {pa} | {pb} |"
            )
        L.append("")
    L += readings_markdown(res.get("table8_readings", {}))
    f8 = res["fig8"]
    st = res["fig8_settings"]
    L += [
        f"## Fig. 8 and after: from rest (γ = 30° off the detent) to α = 5°, spin-up from "
        f"{st['t_rest_s']:g} s, steady state over the last {f8['ol']['steady']['window_s']:g} s",
        "",
        "| controller | max α err [deg] | max β [deg] | α offset [deg] | β offset [deg] | "
        "spin [rpm] |",
        "|---|---|---|---|---|---|",
    ]
    for c, r in f8.items():
        d = r["steady"]
        L.append(
            f"| {c} | {d['max_alpha_deg']:.3f} | {d['max_beta_deg']:.3f} | "
            f"{d['offset_alpha_deg']:.4f} | {d['offset_beta_deg']:.4f} | "
            f"{d['mean_spin_rpm']:.1f} |"
        )
    L += [
        "",
        "Figures: " + ", ".join(res.get("figures", [])) if res.get("figures") else "",
        "",
        f"Wall time: {res.get('wall_time_s', 0):.0f} s.",
        "",
    ]
    return "\n".join(L)


def readings_markdown(readings: dict[str, Any]) -> list[str]:
    if not readings:
        return []
    L = [
        "## Table 8, every reading side by side",
        "",
        "Max steady-state |α − 5°| and |β| [deg] under T_ext = [0.05, 0, 0] N·m (the paper: OL "
        "0.24 / 0.19, PD 0.20 / 0.07, PD + observer 0.05 / 0.04). The paper's observer as "
        "written comes first; faithful: the paper's controller and observer (a reading of the "
        f"gains' units); each inequality holds (by more than {TABLE8_TIE_DEG:g}°), ties or "
        "fails; ratio: the largest factor between a value and the printed one.",
        "",
        "| reading | faithful | OL α / β | PD α / β | PD + observer α / β | OL ≥ PD α, β | "
        "PD ≥ PD + obs. α, β | max ratio |",
        "|---|---|---|---|---|---|---|---|",
    ]

    def cell(r):
        if not isinstance(r, dict) or r.get("alpha_deg") is None:
            return "– (undefined)"
        return f"{r['alpha_deg']:.3f} / {r['beta_deg']:.3f}"

    def ineq(r, label):
        got = r.get("inequalities") or {}
        parts = []
        for sym in ("alpha", "beta"):
            v = got.get(f"{label} ({sym})", {})
            m = v.get("margin_deg")
            parts.append(v.get("verdict", "–") + ("" if m is None else f" ({m:+.1e})"))
        return ", ".join(parts)

    for name, r in readings.items():
        ratio = r.get("max_ratio_to_paper")
        L.append(
            f"| {name}: {r['what']} | {'yes' if r.get('faithful') else '**no**'} | "
            f"{cell(r.get('ol'))} | {cell(r.get('pd'))} | {cell(r.get('pd_observer'))} | "
            f"{ineq(r, 'OL >= PD')} | {ineq(r, 'PD >= PD + obs.')} | "
            + (f"{ratio:.2f}" if ratio is not None else "–")
            + " |"
        )
    good = [n for n, r in readings.items() if r.get("ordered") and r.get("within_3x")]
    faithful = [n for n in good if readings[n].get("faithful")]
    L += [
        "",
        "Faithful readings that reproduce every inequality within 3× of every printed value: "
        + (", ".join(faithful) if faithful else "none")
        + ". Readings that do but are not the paper's: "
        + (", ".join(n for n in good if n not in faithful) or "none")
        + ".",
        "",
    ]
    return L


def readings_figure(out: Path, readings: dict[str, Any]) -> str:
    """``table8_readings.png``: every reading of Table 8 next to the printed values (log
    scale: they span decades); returns the file name."""
    import matplotlib

    use_file_backend(matplotlib)
    import matplotlib.pyplot as plt

    fig, axs = plt.subplots(1, 2, figsize=(11, 3.6), sharey=True)
    cols = ("ol", "pd", "pd_observer")
    names = ["paper", *readings]
    width = 0.8 / len(names)
    for ax, axis in zip(axs, ("alpha_deg", "beta_deg"), strict=True):
        for i, name in enumerate(names):
            if name == "paper":
                vals = [PAPER_TABLE8[axis][c] for c in cols]
            else:
                r = readings[name]
                vals = [r[c][axis] if isinstance(r.get(c), dict) else np.nan for c in cols]
            x = np.arange(len(cols)) + (i - (len(names) - 1) / 2) * width
            ax.bar(x, vals, width, label=name, color="k" if name == "paper" else None)
        ax.set_xticks(np.arange(len(cols)), ["OL", "PD", "PD + observer"])
        ax.set_yscale("log")
        ax.set_title(("α" if axis == "alpha_deg" else "β") + ": max steady-state error")
    axs[0].set_ylabel("[deg]")
    handles, labels = axs[0].get_legend_handles_labels()
    fig.legend(handles, labels, fontsize=7, loc="lower center", ncol=len(names))
    fig.tight_layout(rect=(0, 0.08, 1, 1))
    save_figure(fig, out / "table8_readings.png")
    plt.close(fig)
    return "table8_readings.png"


def paper_figures(out: Path, res: dict[str, Any], traces, traces_f) -> list[str]:
    try:
        import matplotlib

        use_file_backend(matplotlib)
        import matplotlib.pyplot as plt
    except ImportError:
        _log("matplotlib not installed: no figures")
        return []
    files = []
    if res.get("table8_readings"):
        files.append(readings_figure(out, res["table8_readings"]))
    # torque curve
    fig, ax = plt.subplots(figsize=(5, 3.2))
    tc = res["torque_curve"]
    ax.plot(tc["phi_deg"], tc["torque_nm_per_a"])
    ax.set_xlabel("φ [deg]")
    ax.set_ylabel("f(φ) [N·m/A]")
    ax.set_title("torque curve (default preset, calibrated)")
    fig.tight_layout()
    save_figure(fig, out / "torque_curve.png")
    plt.close(fig)
    files.append("torque_curve.png")
    # Fig. 7
    f7 = res["fig7"]
    fig, axs = plt.subplots(1, 5, figsize=(15, 3.2), sharey=True)
    for j in range(5):
        for b, d in f7["beta_bar"].items():
            (line,) = axs[j].plot(f7["alpha_bar_deg"], d["exact"][j], lw=1, label=f"β̄={b}°")
            axs[j].plot(f7["alpha_bar_deg"], d["fourier"][j], "--", lw=1, color=line.get_color())
        axs[j].set_title(f"EM pair {j + 1}")
        axs[j].set_xlabel("ᾱ [deg]")
    axs[0].set_ylabel("u_αβ,j (solid exact, dashed Fourier)")
    axs[0].legend(fontsize=7)
    fig.tight_layout()
    save_figure(fig, out / "fig7_ol_currents.png")
    plt.close(fig)
    files.append("fig7_ol_currents.png")
    # Fig. 8: the first 60 ms at rest (angles, magnetic torque), ol and pid
    fig, axs = plt.subplots(2, 1, figsize=(7, 5), sharex=True)
    for c in ("ol", "pid"):
        r = res["fig8"][c]
        t = np.asarray(r["t"])
        m = t <= min(0.06, res["fig8_settings"]["t_rest_s"])
        for key in ("alpha_deg", "beta_deg", "gamma_deg"):
            axs[0].plot(t[m], np.asarray(r[key])[m], lw=1, label=f"{c}: {key.split('_')[0]}")
        T = np.asarray(r["T_mag"])[m]
        for i, ax_name in enumerate("XYZ"):
            axs[1].plot(t[m], T[:, i], lw=1, label=f"{c}: T_{ax_name}")
    axs[0].set_ylabel("angle [deg]")
    axs[1].set_ylabel("magnetic torque [N·m]")
    axs[1].set_xlabel("time [s]")
    axs[0].set_title("Fig. 8: from rest, γ = 30° off the detent, to α = 5°")
    axs[0].legend(fontsize=7, ncol=2)
    axs[1].legend(fontsize=7, ncol=2)
    fig.tight_layout()
    save_figure(fig, out / "fig8_initialization.png")
    plt.close(fig)
    files.append("fig8_initialization.png")
    # ... then the spin-up to 187.5 rpm with the tilt held
    fig, axs = plt.subplots(3, 1, figsize=(8, 6.5), sharex=True)
    for c, r in res["fig8"].items():
        t = np.asarray(r["t"])
        axs[0].plot(t, r["alpha_deg"], lw=0.7, label=c)
        axs[1].plot(t, r["beta_deg"], lw=0.7, label=c)
        w = np.convolve(np.asarray(r["spin_rate"]), np.ones(8) / 8, mode="same")
        axs[2].plot(t, w * 30 / math.pi, lw=0.8, label=c)
    axs[0].set_ylim(3.0, 7.0)
    axs[1].set_ylim(-2.0, 2.0)
    axs[0].set_ylabel("α [deg]")
    axs[1].set_ylabel("β [deg]")
    axs[2].set_ylabel("spin [rpm] (8 ms mean)")
    axs[2].set_xlabel("time [s]")
    axs[0].set_title("rest → α = 5° → spin-up to 187.5 rpm (clean plant, 1 ms)")
    axs[0].legend(fontsize=7, ncol=3)
    fig.tight_layout()
    save_figure(fig, out / "fig8_spin_up.png")
    plt.close(fig)
    files.append("fig8_spin_up.png")
    # Fig. 9: the whole run and the last 40 ms (the steady state with its stepping ripple)
    for tag, tr in (("", traces), ("_fine", traces_f)):
        fig, axs = plt.subplots(
            2, 2, figsize=(11, 5.5), sharey="row", gridspec_kw={"width_ratios": [2, 1]}
        )
        styles = ["-", "--", ":", "-.", "-", "--", ":"]
        for j, (name, rec) in enumerate(tr.items()):
            tt = np.arange(rec.ang.shape[0]) * rec.dt
            zoom = tt >= tt[-1] - 0.04
            for i in range(2):
                y = np.degrees(rec.ang[:, 0, i])
                axs[i, 0].plot(tt, y, styles[j % 7], lw=0.8, label=name)
                axs[i, 1].plot(1e3 * tt[zoom], y[zoom], styles[j % 7], lw=0.9, label=name)
        for col in range(2):
            axs[0, col].axhline(5.0, color="k", lw=0.6)
            axs[1, col].axhline(0.0, color="k", lw=0.6)
        axs[0, 0].set_ylabel("α [deg]")
        axs[1, 0].set_ylabel("β [deg]")
        axs[1, 0].set_xlabel("time [s]")
        axs[1, 1].set_xlabel("time [ms], last 40 ms")
        axs[0, 0].set_ylim(3.5, 6.5)
        axs[1, 0].set_ylim(-1.5, 1.5)
        cp = "0.1 ms" if tag else "1 ms"
        fig.suptitle(f"Fig. 9: T_ext = [0.05, 0, 0] N·m, 187.5 rpm, control period {cp}")
        axs[0, 1].legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.02, 1.0))
        fig.tight_layout()
        save_figure(fig, out / f"fig9_controllers{tag}.png")
        plt.close(fig)
        files.append(f"fig9_controllers{tag}.png")
    return files
