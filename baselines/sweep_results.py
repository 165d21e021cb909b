"""The results of ``swm-gym sweep``: the selection rule (:func:`run_key`, :func:`config_key`,
:func:`select`) and the table (:func:`gather`, :func:`write_table`).

The table (``DIR/sweep.{json,csv,md}``, ``DIR/learning_curves.png``): per run, the
validation metrics, its failure rate and its **score**: the geometric mean over scenarios of
each scenario's geometric mean of the episode scores (swm_gym.experiments.stats.
scenario_score: normalized per scenario, so the 0.02 deg and the 20 deg scenarios weigh the
same; nothing trimmed, and a failed episode scores above any survival). Per configuration,
the geometric mean of its seeds' scores and its failure rate over seeds x episodes, and the
IQM of the pooled episodes with its two-level bootstrap 95 % interval (for reference). The
selection rule, fixed before any result is seen: among the configurations whose every seed
finished, the lowest failure rate, then the lowest score (stats.validation_key: failing
never wins); of it the **median seed** by the same order (the lower median for an even K)
-- a typical run, not the luckiest one.
"""

from __future__ import annotations

import csv
import io
import json
import math
import re
from pathlib import Path

import numpy as np

from swm_baselines.checkpoint import latest_checkpoint
from swm_gym.experiments.metrics import iqm, iqm_ci_over_runs
from swm_gym.experiments.stats import scenario_score, validation_key
from swm_gym.files.atomic import save_figure, use_file_backend, write_text

__all__ = ["config_key", "done_timesteps", "gather", "run_key", "select", "write_table"]


def run_key(run: dict) -> tuple[float, float]:
    """A validation result's place in the selection order (stats.validation_key); computed
    from the per-scenario records, so that results saved before the score existed sort too."""
    per = run["scenarios"]
    score = scenario_score({n: s["episodes"] for n, s in per.items()})
    return validation_key(float(np.mean([s["failure_rate"] for s in per.values()])), score)


def config_key(runs: list[dict]) -> tuple[float, float]:
    """A configuration's: the mean failure rate over its seeds, then the geometric mean of
    their scores."""
    keys = [run_key(r) for r in runs]
    fail = float(np.mean([k[0] for k in keys]))
    score = float(np.exp(np.mean(np.log([max(k[1], 1e-12) for k in keys]))))
    return validation_key(fail, score)


def done_timesteps(ckpt: Path) -> int:
    return int(re.fullmatch(r"model_(\d+)", ckpt.stem).group(1))  # type: ignore[union-attr]


def select(configs: dict[str, dict], seeds: list[int]) -> dict | None:
    """The selection rule (module doc): among configurations whose every seed finished, the
    lowest failure rate, then the lowest score; of it, the median seed in the same order
    (lower median for even K). None if no configuration finished every seed."""
    done = {c: r for c, r in configs.items() if sorted(r["runs"]) == sorted(seeds)}
    if not done:
        return None
    best = min(done, key=lambda c: (config_key(list(done[c]["runs"].values())), c))
    runs = done[best]["runs"]
    order = sorted(runs, key=lambda s: (run_key(runs[s]), s))
    return {"config_id": best, "seed": order[(len(order) - 1) // 2], "order": order}


def gather(out: Path, sw: dict, seeds: list[int]) -> dict:
    """The sweep's table from its run folders (those of these seeds)."""
    configs: dict[str, dict] = {}
    rows = []
    for cdir in sorted((out / "trials").glob("*")):
        pfile = cdir / "params.json"
        if not pfile.is_file():
            continue
        params = json.loads(pfile.read_text())
        entry = {"params": params, "runs": {}}
        for s in seeds:
            run = cdir / f"seed_{s}"
            vfile = run / "validation.json"
            row = {"config_id": cdir.name, "seed": s, **params, "status": "missing"}
            if vfile.is_file():
                v = json.loads(vfile.read_text())
                meta = json.loads((run / "model.json").read_text())
                entry["runs"][s] = v
                fail, score = run_key(v)
                row.update(
                    status="done",
                    validation=v["mean"],
                    score=score,
                    failure_rate=fail,
                    timesteps=meta.get("timesteps"),
                    wall_time_s=meta.get("wall_time_s"),
                    env_share=meta.get("env_share"),
                )
            elif latest_checkpoint(run) is not None:
                row.update(status="partial", timesteps=done_timesteps(latest_checkpoint(run)))
            elif run.exists():
                row["status"] = "started"
            rows.append(row)
        if not entry["runs"]:
            configs[cdir.name] = {**entry, "iqm": math.inf, "ci95": None, "seeds_done": 0,
                                  "score": math.inf, "failure_rate": None}  # fmt: skip
            continue
        per_seed = [
            [e for sc in r["scenarios"].values() for e in sc["episodes"]]
            for r in entry["runs"].values()
        ]
        names = next(iter(entry["runs"].values()))["scenarios"].keys()
        fail, score = config_key(list(entry["runs"].values()))
        entry.update(
            score=score,
            failure_rate=fail,
            iqm=iqm(per_seed),
            ci95=iqm_ci_over_runs(per_seed),
            seeds_done=len(entry["runs"]),
            scenarios={
                n: {
                    "iqm": iqm([r["scenarios"][n]["episodes"] for r in entry["runs"].values()]),
                    "ci95": iqm_ci_over_runs(
                        [r["scenarios"][n]["episodes"] for r in entry["runs"].values()]
                    ),
                }
                for n in names
            },
        )
        configs[cdir.name] = entry
    return {
        "metric": sw["metric"],
        "validation": sw["validation"],
        "seeds": seeds,
        "train": sw["train"],
        "rows": rows,
        "configs": configs,
        "selected": select({c: e for c, e in configs.items() if e["runs"]}, seeds),
        "rule": "among complete configurations the lowest failure rate, then the lowest "
        "score (the geometric mean over seeds of the per-scenario-normalized validation "
        "score); its median seed in the same order (lower median for even K)",
    }


def write_table(table: dict, out: Path) -> list[Path]:
    """``sweep.json`` (everything), ``sweep.csv`` (one row per run), ``sweep.md`` (per
    configuration, the IQM and its interval; the selected run) and ``learning_curves.png``."""
    paths = [out / "sweep.json", out / "sweep.csv", out / "sweep.md"]

    def clean(x):
        return None if isinstance(x, float) and not math.isfinite(x) else x

    slim = {**table, "configs": {c: {k: clean(v) for k, v in e.items() if k != "runs"}
                                 for c, e in table["configs"].items()}}  # fmt: skip
    slim["runs"] = {c: {str(s): r["mean"] for s, r in e["runs"].items()}
                    for c, e in table["configs"].items()}  # fmt: skip
    write_text(paths[0], json.dumps(slim, indent=1, default=str) + "\n")
    fields: list[str] = []
    for r in table["rows"]:
        fields += [k for k in r if k not in fields]
    buf = io.StringIO(newline="")
    w = csv.DictWriter(buf, fieldnames=fields)
    w.writeheader()
    w.writerows(table["rows"])
    write_text(paths[1], buf.getvalue())
    m = table["metric"]
    v = table["validation"]
    lines = [
        f"# Sweep: {Path(table['train']).name}, seeds {table['seeds']}",
        "",
        f"Validation: suite `{v['suite']}` ({v['only'] or 'every scenario'} of the training env "
        f"id), {v['episodes']} episodes from seed {v['seed']}; metric `{m}` [deg]. Ordered "
        "by failures, then score (the geometric mean over scenarios of each scenario's "
        "geometric mean: normalized per scenario, nothing trimmed); the IQM of the pooled "
        "episodes with its two-level bootstrap 95 % interval for reference.",
        "",
        "| configuration | seeds done | failures | score | IQM | 95 % CI | per seed "
        "(failures, score) |",
        "|---|---|---|---|---|---|---|",
    ]
    for c, e in sorted(
        table["configs"].items(),
        key=lambda kv: (validation_key(kv[1].get("failure_rate"), kv[1].get("score")), kv[0]),
    ):
        ci = e["ci95"]
        per = ", ".join(
            f"{s}: {run_key(r)[0]:.0%}, {run_key(r)[1]:.4f}" for s, r in sorted(e["runs"].items())
        )
        fail = e.get("failure_rate")
        lines.append(
            f"| `{c}` | {e['seeds_done']}/{len(table['seeds'])} | "
            f"{'–' if fail is None else f'{fail:.1%}'} | {_fmt(e.get('score'))} | "
            f"{_fmt(e['iqm'])} | {'' if ci is None else f'{ci[0]:.4f}-{ci[1]:.4f}'} | {per} |"
        )
    refs = table.get("references") or {}
    if refs:
        lines += [
            "",
            "References on the same validation episodes:",
            "",
            "| policy | failures | score | IQM | 95 % CI | mean |",
            "|---|---|---|---|---|---|",
        ]
        for n, r in refs.items():
            ci = r["ci95"]
            fail = r.get("failure_rate")
            lines.append(
                f"| `{n}` | {'–' if fail is None else f'{fail:.1%}'} | {_fmt(r.get('score'))} | "
                f"{_fmt(r['iqm'])} | {ci[0]:.4f}-{ci[1]:.4f} | {_fmt(r['mean'])} |"
            )
    sel = table["selected"]
    lines += ["", f"Selection rule: {table['rule']}."]
    lines.append(
        f"Selected: `{sel['config_id']}`, seed {sel['seed']} (seeds by validation: {sel['order']})."
        if sel
        else "Selected: none (no configuration has finished every seed)."
    )
    if table.get("errors"):
        lines += ["", "Trial errors:", *[f"- {e.splitlines()[0]}" for e in table["errors"]]]
    write_text(paths[2], "\n".join(lines) + "\n")
    png = _plot_curves(table, out)
    return paths + ([png] if png else [])


def _fmt(x: float | None) -> str:
    return "" if x is None or not math.isfinite(x) else f"{x:.4f}"


def _plot_curves(table: dict, out: Path) -> Path | None:
    """Per configuration, the periodic validation metric over timesteps: the median over
    seeds, and a band from the lowest to the highest seed."""
    try:
        import matplotlib

        use_file_backend(matplotlib)
        import matplotlib.pyplot as plt
    except ImportError:
        return None
    m = table["metric"]
    fig, ax = plt.subplots(figsize=(7, 4))
    drawn = False
    for c in table["configs"]:
        curves = []
        for s in table["seeds"]:
            f = out / "trials" / c / f"seed_{s}" / "evaluations.csv"
            if f.is_file():
                with f.open(newline="") as fh:
                    rows = [r for r in csv.DictReader(fh) if r.get(m)]
                curves.append({int(r["timesteps"]): float(r[m]) for r in rows})
        if not curves:
            continue
        xs = sorted(set().union(*curves))
        ys = np.array([[cv.get(x, np.nan) for x in xs] for cv in curves])
        med = np.nanmedian(ys, axis=0)
        (line,) = ax.plot(xs, med, "o-", ms=3, label=f"{c} ({len(curves)} seeds)")
        ax.fill_between(xs, np.nanmin(ys, axis=0), np.nanmax(ys, axis=0), alpha=0.2,
                        color=line.get_color())  # fmt: skip
        drawn = True
    if not drawn:
        plt.close(fig)
        return None
    ax.set_yscale("log")
    ax.set_xlabel("timesteps")
    ax.set_ylabel(f"periodic validation {m} [deg]")
    ax.set_title("median over seeds; band: lowest to highest seed")
    ax.legend(fontsize=7)
    fig.tight_layout()
    path = out / "learning_curves.png"
    save_figure(fig, path)
    plt.close(fig)
    return path
