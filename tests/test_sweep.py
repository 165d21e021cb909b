"""Issue 15: the training mixture (seeds -> identical learning curves, exact resume with a
scheduled residual base), the seed statistics and the selection rule, and a sweep smoke run
of two tiny trials on a local Ray."""

import csv
import json
import os
import shutil

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

from swm_baselines.sweep import configurations, load_sweep, select
from swm_baselines.train import load_config, train
from swm_gym.experiments.metrics import iqm, iqm_ci_over_runs

MIXED = """
SWM-v0:
  agent: residual
  residual_base: pid-scheduled
  residual_scale: 0.1
  env_kwargs: {{disturbance: mixed, disturbance_max: 0.2}}
  env_mixture:
    - {{spin_level: 2, switch_interval: 0.008}}
    - {{disturbance: sinusoid, disturbance_freq_hz: [2.0, 120.0], randomize: {{inertia: 0.3}}}}
  n_envs: 4
  n_timesteps: {steps}
  n_steps: 128
  batch_size: 256
  n_epochs: 2
  policy_kwargs: {{net_arch: [16, 16]}}
  eval_suite: {suite}
  eval_episodes: 1
  eval_freq: 512
  checkpoint_freq: 512
  tensorboard: {tb}
  seed: 3
"""

SUITE = """
name: tiny
defaults: {env_id: SWM-v0, episode_steps: 60, steady_window_s: 0.02}
scenarios:
  - {name: a, env_kwargs: {disturbance: mixed, disturbance_max: 0.2}}
  - {name: b, env_kwargs: {spin_level: 2, switch_interval: 0.008}}
  - {name: phys, env_id: SWMPhysical-v0}
"""


def _files(tmp_path, steps=1024, tb="false"):
    suite = tmp_path / "tiny_suite.yaml"
    suite.write_text(SUITE)
    cfg = tmp_path / f"mixed_{steps}.yaml"
    cfg.write_text(MIXED.format(steps=steps, suite=suite, tb=tb))
    return cfg, suite


def _curve(path, drop):
    with path.open(newline="") as f:
        return [{k: v for k, v in r.items() if k not in drop} for r in csv.DictReader(f)]


def test_mixture_config_checks(tmp_path):
    cfg, _ = _files(tmp_path)
    _, c = load_config(cfg)
    assert len(c["env_mixture"]) == 2 and c["eval_suite"].endswith("tiny_suite.yaml")
    bad = tmp_path / "bad.yaml"
    for text, msg in [
        ("env_mixture: [{spin_level: 1}, {}, {}]", "multiple of the 3"),
        ("env_mixture: [{spin_levl: 1}]", r"env_mixture\[0\]"),
        ("env_mixture: [{observation_mode: full}]", "set by the agent kind"),
        ("env_mixture: {spin_level: 1}", "list of env-option mappings"),
        ("eval_suite: no-such-suite", "eval_suite"),
        ("eval_suite_only: 'amp_*'", "without an eval_suite"),
    ]:
        bad.write_text(f"SWM-v0:\n  n_envs: 4\n  {text}\n")
        with pytest.raises(ValueError, match=msg):
            load_config(bad)


@pytest.mark.slow  # three tiny training runs
def test_mixture_seeds_give_identical_curves_and_resume_exactly(tmp_path):
    import torch

    cfg, _ = _files(tmp_path, tb="true")
    a, b = tmp_path / "a", tmp_path / "b"
    res = train(cfg, a, quiet=True)
    train(cfg, b, quiet=True)
    assert 0 < res["env_share"] < 1 and 0 < res["base_share"] < 1
    assert res["versions"]["stable-baselines3"] and res["versions"]["numpy"]
    assert list((a / "tb").rglob("events.out.tfevents.*")), "no TensorBoard events"
    # the same seed gives the same learning curves (wall-clock columns aside)
    timing = {"time/time_elapsed", "time/fps", "wall_s", "eval/wall_s"}
    assert _curve(a / "progress.csv", timing) == _curve(b / "progress.csv", timing)
    ev = _curve(a / "evaluations.csv", timing)
    assert ev == _curve(b / "evaluations.csv", timing) and len(ev) >= 2
    # the validation is the mean over the suite's SWM-v0 scenarios (not the physical one)
    assert {"rms_error_penalized_deg", "rms_feedback_torque_nm"} <= set(ev[0])
    wa, wb = (torch.load(d / "model.pt", weights_only=True) for d in (a, b))
    assert all(torch.equal(wa[k], wb[k]) for k in wa)
    # resume from the 512-step checkpoint: the same weights as straight through (the
    # mixture's parts and the scheduled base's shaped reference and integral are restored)
    ckpt = a / "checkpoints" / "model_512.pt"
    with np.load(ckpt.with_suffix(".npz")) as z:
        assert {"part0.pre.base.ref", "part1.pre.base.inner.integral"} <= set(z.files)
    c = tmp_path / "c"
    shutil.copytree(a / "checkpoints", c / "checkpoints")
    train(cfg, c, resume=c / "checkpoints" / "model_512.pt", quiet=True)
    wc = torch.load(c / "model.pt", weights_only=True)
    assert all(torch.equal(wa[k], wc[k]) for k in wa)
    # another seed gives another run
    other = tmp_path / "other.yaml"
    other.write_text(cfg.read_text().replace("seed: 3", "seed: 4"))
    train(other, tmp_path / "d", quiet=True)
    wd = torch.load(tmp_path / "d" / "model.pt", weights_only=True)
    assert not all(torch.equal(wa[k], wd[k]) for k in wa)


def test_iqm_and_its_interval_over_seeds_and_episodes():
    assert iqm([1, 2, 3, 4, 100, -50, 5, 6]) == pytest.approx(np.mean([2, 3, 4, 5]))
    assert iqm([]) is None and iqm([None, 2.0]) == 2.0
    runs = [[1.0, 1.1, 0.9, 1.0], [2.0, 2.1, 1.9, 2.0], [1.5, 1.4, 1.6, 1.5]]
    ci = iqm_ci_over_runs(runs)
    assert ci[0] < iqm(runs) < ci[1] and ci == iqm_ci_over_runs(runs)  # seeded
    # with many episodes per seed, the seed-to-seed spread dominates the interval; pooling
    # the episodes as if they were one run would hide it
    rng = np.random.default_rng(0)
    many = [m + 0.01 * rng.standard_normal(50) for m in (1.0, 1.5, 2.0)]
    two_level = iqm_ci_over_runs(many)
    pooled = iqm_ci_over_runs([np.concatenate(many)])
    assert two_level[1] - two_level[0] > 3 * (pooled[1] - pooled[0])
    assert two_level[0] < 1.3 and two_level[1] > 1.7
    assert iqm_ci_over_runs([[3.0]]) == [3.0, 3.0] and iqm_ci_over_runs([]) is None


def _run(scale, fail=0.0):
    """A validation result over two scenarios of very different scales, every episode at
    ``scale`` x the scenario's scale; ``fail``: that fraction of scenario b's 4 episodes
    failed (scored 2 sqrt(2) x 20 deg)."""
    n_fail = round(4 * fail)
    b = [0.5 * scale] * (4 - n_fail) + [2 * np.sqrt(2) * 20.0] * n_fail
    return {
        "mean": 0.0,  # the old mean is not what selects any more
        "scenarios": {
            "a": {"episodes": [0.02 * scale] * 4, "failure_rate": 0.0},
            "b": {"episodes": b, "failure_rate": n_fail / 4},
        },
    }


def test_selection_rule_is_the_median_seed_of_the_best_complete_configuration():
    def runs(*scales):
        return {s: _run(m) for s, m in zip([1, 2, 3, 4, 5], scales, strict=False)}

    configs = {
        "best_but_incomplete": {"runs": runs(0.01, 0.01)},
        "good": {"runs": runs(3.0, 0.5, 1.0, 2.0, 0.8)},
        "worse": {"runs": runs(2.0, 2.0, 2.0, 2.0, 2.0)},
    }
    sel = select(configs, [1, 2, 3, 4, 5])
    # the median seed (1.0: seed 3), not the best one (0.5: seed 2)
    assert sel["config_id"] == "good" and sel["seed"] == 3 and sel["order"] == [2, 5, 3, 4, 1]
    four = {"c": {"runs": runs(4.0, 1.0, 3.0, 2.0)}}
    assert select(four, [1, 2, 3, 4])["seed"] == 4  # the lower median of an even K
    assert select({"x": {"runs": runs(1.0)}}, [1, 2]) is None


def test_a_failing_seed_or_configuration_cannot_win_the_validation():
    """Per scenario first, failures counted: a configuration 10x better than another on
    every episode it survives, but failing one episode of one seed, loses to it; and a
    failing seed is never the median one of a configuration whose others do not fail. The
    pooled IQM it replaced picked the failing one (its trim drops the failures)."""
    good_but_failing = {s: _run(0.1) for s in (1, 2, 3)}
    good_but_failing[2] = _run(0.1, fail=0.25)
    steady = {s: _run(1.0) for s in (1, 2, 3)}
    sel = select({"failing": {"runs": good_but_failing}, "steady": {"runs": steady}}, [1, 2, 3])
    assert sel["config_id"] == "steady"
    pooled = {
        c: iqm([e for r in runs.values() for sc in r["scenarios"].values() for e in sc["episodes"]])
        for c, runs in (("failing", good_but_failing), ("steady", steady))
    }
    assert pooled["failing"] < pooled["steady"]  # what the IQM would have chosen
    mixed = {s: _run(x) for s, x in ((1, 0.9), (2, 1.0), (3, 1.1))}
    mixed[1] = _run(0.01, fail=0.25)  # the best surviving errors, and one failure
    assert select({"c": {"runs": mixed}}, [1, 2, 3])["order"][-1] == 1  # it sorts last


def _sweep_file(tmp_path, body):
    cfg, suite = _files(tmp_path, steps=256)
    p = tmp_path / "sweep.yaml"
    p.write_text(f"sweep:\n  train: {cfg.name}\n  validation: {{suite: {suite}, episodes: 2}}\n"
                 + body)  # fmt: skip
    return p


def test_sweep_file_checks_and_search_spaces(tmp_path):
    p = _sweep_file(
        tmp_path,
        "  search: random\n  num_samples: 3\n  seed: 5\n  search_space:\n"
        "    learning_rate: {loguniform: [1.0e-4, 1.0e-2]}\n"
        "    policy_kwargs.log_std_init: {choice: [-1.0, -2.0]}\n",
    )
    sw = load_sweep(p)
    a, b = configurations(sw), configurations(load_sweep(p))
    assert a == b and len(a) == 3 and len({c["learning_rate"] for c in a}) == 3
    assert all(1e-4 <= c["learning_rate"] <= 1e-2 for c in a)
    bad = [
        ("  search_space: {learning_rat: {grid: [1]}}\n", "not a training-config key"),
        ("  search_space: {seed: {grid: [1, 2]}}\n", "from --seeds"),
        ("  search_space: {gamma: {uniform: [0.9, 0.99]}}\n", "grid takes only grid"),
        ("  search_space: {gamma: {grid: [0.9, 1.5]}}\n", "gamma"),
        ("  serch: grid\n", "unknown key"),
        ("  scheduler: pbt\n", "scheduler must be"),
        ("  validation: {episods: 2}\n", "validation: unknown"),
        ("  references: [no-such-controller]\n", "references: unknown"),
    ]
    for body, msg in bad:
        q = tmp_path / "bad.yaml"
        q.write_text(p.read_text().split("  validation")[0] + body)
        with pytest.raises(ValueError, match=msg):
            load_sweep(q)


@pytest.mark.slow  # Ray starts, two tiny trainings
def test_sweep_smoke_two_tiny_trials_on_local_ray(tmp_path):
    pytest.importorskip("ray")
    from swm_baselines.sweep import run_sweep

    p = _sweep_file(
        tmp_path,
        "  search: grid\n  search_space: {gamma: {grid: [0.95, 0.98]}}\n  references: [pid]\n",
    )
    out = tmp_path / "out"
    res = run_sweep(p, seeds=1, out=out, quiet=True)
    assert res["errors"] == []
    assert [r["status"] for r in res["rows"]] == ["done", "done"]
    assert {r["gamma"] for r in res["rows"]} == {0.95, 0.98}
    for f in ("sweep.json", "sweep.csv", "sweep.md", "learning_curves.png"):
        assert (out / f).is_file(), f
    table = json.loads((out / "sweep.json").read_text())
    assert table["selected"]["seed"] == 1 and table["selected"]["config_id"] in table["configs"]
    for c in table["configs"].values():
        lo, hi = c["ci95"]
        assert lo <= c["iqm"] <= hi and set(c["scenarios"]) == {"a", "b"}
    # a reference on the same validation episodes
    ref = json.loads((out / "references" / "pid.json").read_text())
    assert ref["validation"] == table["validation"] and set(ref["scenarios"]) == {"a", "b"}
    assert (
        table["references"]["pid"]["iqm"] is not None and "`pid`" in (out / "sweep.md").read_text()
    )
    run = out / "trials" / table["selected"]["config_id"] / "seed_1"
    v = json.loads((run / "validation.json").read_text())
    assert v["validation"]["seed"] == 100_000 and len(v["scenarios"]["a"]["episodes"]) == 2
    # the runs as one seed group on the leaderboard: one entry over seeds x episodes
    from swm_gym.experiments.suite import run_benchmark, write_leaderboard

    group = tmp_path / "group"
    group.mkdir()
    for k, cid in enumerate(sorted(table["configs"]), 1):
        (group / f"seed_{k}").symlink_to(out / "trials" / cid / "seed_1")
    board = run_benchmark(f"spin-only,seeds:gen={group}", str(tmp_path / "tiny_suite.yaml"),
                          episodes=2, seed=2_000_000, only="a,b")  # fmt: skip
    e = board["scenarios"]["a"]["policies"]["gen"]
    runs = board["scenarios"]["a"]["seed_runs"]["gen"]
    assert e["seeds"] == 2 and set(runs) == {"gen/seed_1", "gen/seed_2"}
    pooled = [x["rms_error_penalized_deg"] for r in runs.values() for x in r["episodes"]]
    assert e["rms_error_penalized_deg"] == pytest.approx(np.mean(pooled))
    lo, hi = e["rms_error_penalized_deg_iqm_ci95"]
    assert lo <= e["rms_error_penalized_deg_iqm"] <= hi and len(e["episodes"]) == 4
    assert set(board["groups"]) == {"spin-only", "gen"} and "gen" in board["overall"]
    write_leaderboard(board, tmp_path / "board")
    assert "| gen |" in (tmp_path / "board" / "leaderboard.md").read_text()
    # a second run of the same sweep finds every run finished and trains nothing
    mtime = (run / "model.pt").stat().st_mtime_ns
    again = run_sweep(p, seeds=1, out=out, quiet=True)
    assert (run / "model.pt").stat().st_mtime_ns == mtime
    assert again["selected"] == res["selected"]


@pytest.mark.slow  # starts a local Ray
def test_a_local_ray_listens_on_the_loopback_only():
    """Every service of a local sweep's Ray listens on the loopback (IPv4, IPv6 or
    IPv4-mapped), none on every interface or the routable address."""
    ray = pytest.importorskip("ray")
    psutil = pytest.importorskip("psutil")
    from swm_baselines.sweep import init_ray

    init_ray(None, quiet=True)
    try:
        assert ray.get(ray.remote(lambda: os.getpid()).remote()) != os.getpid()  # a worker runs
        mine = {p.pid for p in psutil.Process().children(recursive=True)} | {os.getpid()}
        listening = [
            c.laddr.ip
            for c in psutil.net_connections(kind="inet")
            if c.status == psutil.CONN_LISTEN and c.pid in mine
        ]
    finally:
        ray.shutdown()
    import ipaddress

    def loopback(ip: str) -> bool:
        a = ipaddress.ip_address(ip)
        return a.is_loopback or bool(getattr(a, "ipv4_mapped", None) and a.ipv4_mapped.is_loopback)

    assert listening and all(loopback(ip) for ip in listening), listening
