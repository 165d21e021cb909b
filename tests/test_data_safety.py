"""Data safety (issue 27): exact resume after finished episodes, disjoint seed streams,
checked restored states, bad files as one-line errors, atomic writes under kills and full
disks, locked and link-free output folders, SIGTERM and SIGINT. docs/reliability.md lists
each guarantee with the test here that shows it."""

from __future__ import annotations

import csv
import errno
import json
import os
import random
import signal
import subprocess
import sys
import time
import zipfile
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import swm_gym  # noqa: F401
from swm_gym.envs.seeding import SEED_ERROR, spawn_seeds
from swm_gym.files import DiskFullError, atomic_write, claim_out_dir, load_npz, parse_yaml
from swm_gym.files import atomic as atomic_mod

CLI = [sys.executable, "-m", "swm_gym.cli"]
TINY = """
SWM-v0:
  agent: ppo
  env_kwargs: {{disturbance: step, disturbance_max: 3.0}}
  n_envs: 4
  n_timesteps: {steps}
  n_steps: 128
  batch_size: 256
  n_epochs: 2
  policy_kwargs: {{net_arch: [16, 16]}}
  eval_freq: 1024
  eval_episodes: 1
  eval_scenario: clean_step_to_5deg
  checkpoint_freq: {ckpt}
  tensorboard: false
  progress_bar: false
  seed: {seed}
"""
WALL = {"time/fps", "time/time_elapsed", "eval/wall_s", "wall_s"}  # wall-clock columns


def _cfg(folder: Path, steps=4096, ckpt=1024, seed=7) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    p = folder / f"tiny_{steps}_{ckpt}_{seed}.yaml"
    p.write_text(TINY.format(steps=steps, ckpt=ckpt, seed=seed))
    return p


def _rows(path: Path) -> list[dict]:
    with path.open(newline="") as f:
        return [{k: v for k, v in r.items() if k not in WALL} for r in csv.DictReader(f)]


def _cli(*args, **kw) -> subprocess.CompletedProcess:
    return subprocess.run([*CLI, *map(str, args)], capture_output=True, text=True, **kw)


# -- resume after finished episodes: logs, model and wall time as an uninterrupted run ------
@pytest.mark.slow  # two tiny training runs and a resume
def test_resume_after_finished_episodes_equals_an_uninterrupted_run(tmp_path):
    pytest.importorskip("stable_baselines3")
    import shutil

    import torch

    from swm_baselines.train import train

    cfg = _cfg(tmp_path / "cfg")
    a, b = tmp_path / "a", tmp_path / "b"
    train(cfg, a, quiet=True)
    manifest = json.loads((a / "checkpoints" / "model_2048.json").read_text())
    ep_info = manifest["train_state"]["ep_info_buffer"]
    assert ep_info and all(isinstance(e["r"], float) for e in ep_info)  # episodes finished
    shutil.copytree(a, b)  # b: the same run, killed after 4096 steps, resumed from 2048
    res = train(cfg, b, resume=b / "checkpoints" / "model_2048.pt", quiet=True)
    assert _rows(b / "progress.csv") == _rows(a / "progress.csv")
    assert _rows(b / "evaluations.csv") == _rows(a / "evaluations.csv")
    wa, wb = (torch.load(d / "model.pt", weights_only=True) for d in (a, b))
    assert all(torch.equal(wa[k], wb[k]) for k in wa)
    # the rows the resume replaced are kept, and the wall time sums the segments
    assert (b / "progress.superseded_2048.csv").is_file()
    before = manifest["train_state"]["wall_time_s"]
    assert res["wall_time_s"] > before > 0
    # resume "latest" picks the latest complete checkpoint
    from swm_baselines.checkpoint import latest_checkpoint

    assert latest_checkpoint(b).name == "model_3072.pt"


def test_a_v1_checkpoint_with_string_episode_statistics_resumes(tmp_path):
    """v1 checkpoints saved ep_info with default=str; they are read back as numbers."""
    from swm_baselines.checkpoint import _ep_info

    got = _ep_info([{"r": "-12.5", "l": "448", "t": "1.25"}], "x")
    assert got == [{"r": -12.5, "l": 448, "t": 1.25}]
    for junk in ([{"r": "abc", "l": 1}], [{"x": 1}], "nope", [{"r": float("nan"), "l": 1}]):
        with pytest.raises(ValueError, match="ep_info_buffer"):
            _ep_info(junk, "x")


# -- seeds ----------------------------------------------------------------------------------
def test_two_training_seeds_draw_disjoint_episodes():
    """The episodes (start, target, disturbance) the envs of training seeds 1 and 2 draw
    share none; under the old seed + i rule 15 of 16 would be shared."""
    pytest.importorskip("stable_baselines3")
    from swm_baselines.train import load_config, make_env

    _, cfg = load_config("configs/ppo_swm.yaml")

    def draws(seed: int) -> set:
        venv, chains = make_env("SWM-v0", cfg, 16, seed)
        venv.reset()
        task = chains[0].base.venv._task
        out = set()
        for _ in range(3):  # three episodes per env
            for i in range(16):
                st = task.state
                out.add(
                    (
                        tuple(np.round(st.euler[i, :2], 12)),
                        tuple(np.round(task.target.amp[i], 12)),
                        tuple(np.round(task.dist.bound[i : i + 1], 12)),
                        tuple(np.round(task.drive.dist_block[i, 0], 12)),
                    )
                )
            task.reset(np.arange(16), [None] * 16)
        return out

    d1, d2 = draws(1), draws(2)
    assert len(d1) == len(d2) == 48 and not d1 & d2
    # the derivation: purposes and roots are independent, and none is a seed + i stream
    s = spawn_seeds(1, 16, "train_envs")
    assert not set(s) & set(spawn_seeds(2, 16, "train_envs"))
    assert not set(s) & set(spawn_seeds(1, 16, "train_eval"))
    assert min(s) > 2**64  # 128-bit seeds, never a small benchmark seed


@pytest.mark.parametrize("seed", [np.int64(7), np.uint32(7), np.int8(7), 7])
def test_numpy_integer_seeds_are_accepted_in_both_envs(seed):
    env = gym.make("SWM-v0")
    venv = gym.make_vec("SWM-v0", num_envs=2)
    o1, _ = env.reset(seed=seed)
    o2, _ = gym.make("SWM-v0").reset(seed=7)
    v1, _ = venv.reset(seed=seed)
    v2, _ = gym.make_vec("SWM-v0", num_envs=2).reset(seed=7)
    assert np.array_equal(o1, o2) and np.array_equal(v1, v2)


@pytest.mark.parametrize("bad", [-1, np.int64(-3), 1.5, True, "7", [1]])
def test_bad_seeds_get_one_message_in_both_envs(bad):
    msg = SEED_ERROR.format(bad).split(",")[0]
    for env in (gym.make("SWM-v0"), gym.make_vec("SWM-v0", num_envs=1)):
        if isinstance(bad, list) and env.unwrapped.__class__.__name__ != "SWMEnv":
            bad = [-1]
        with pytest.raises(ValueError, match=msg.replace("(", r"\(").replace(")", r"\)")):
            env.reset(seed=bad)


# -- restored states never reach compiled code unchecked ---------------------------------------
def _valid_state():
    venv = gym.make_vec("SWM-v0", num_envs=3, max_episode_steps=50)
    venv.reset(seed=3)
    for _ in range(5):
        venv.step(np.zeros((3, 2)))
    return venv


_VENV = None


def _venv():
    global _VENV
    if _VENV is None:
        _VENV = _valid_state()
    return _VENV


BAD_VALUES = st.one_of(
    st.sampled_from([np.nan, np.inf, -np.inf, -1.0, 1e300, -(2**40), 2**40, 10**6]),
    st.integers(-(10**12), 10**12),
    st.floats(allow_nan=True, allow_infinity=True),
)


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(data=st.data())
def test_set_state_never_lets_an_invalid_field_reach_compiled_code(data):
    """Any one field of a valid checkpoint replaced by junk: set_state refuses it (naming
    it) and leaves the env as it was, or the value is valid and the env steps on, finite."""
    venv = _venv()
    arrays, values = venv.unwrapped.get_state()
    key = data.draw(st.sampled_from([*sorted(arrays), "budget", "dist_kind", "rngs"]))
    how = data.draw(st.sampled_from(["value", "dtype", "shape"]))
    before = {k: v.copy() for k, v in arrays.items()}
    if key in arrays:
        a = arrays[key].copy()
        if how == "dtype":
            a = a.astype(data.draw(st.sampled_from(["U8", "S4", "O", "complex128", "f8", "i8"])))
        elif how == "shape":
            a = a.reshape(-1)[: max(0, a.size - 1)]
        elif a.size:
            v = data.draw(BAD_VALUES)
            idx = data.draw(st.integers(0, a.size - 1))
            flat = a.reshape(-1).astype(float if a.dtype.kind == "f" else a.dtype)
            try:
                flat[idx] = v
            except (OverflowError, ValueError):
                flat = flat.astype(float)
                flat[idx] = v
            a = flat.reshape(a.shape)
        arrays = {**arrays, key: a}
    else:
        junk = data.draw(st.sampled_from([None, -(10**6), 10**6, "x", [1], {"a": 1}, 3.5]))
        values = {**values, key: junk}
    try:
        venv.unwrapped.set_state(arrays, values)
    except ValueError as e:
        assert str(e).startswith("env state:"), e
        now, _ = venv.unwrapped.get_state()
        assert all(np.array_equal(now[k], before[k], equal_nan=True) for k in before)
        return
    for _ in range(3):  # accepted: a valid state, and the compiled step runs on it
        obs, *_ = venv.step(np.zeros((3, 2)))
        assert np.all(np.isfinite(obs))
    venv.unwrapped.set_state(before, venv.unwrapped.get_state()[1])


def test_a_checkpoint_with_an_out_of_range_block_index_is_refused_not_a_crash(tmp_path):
    """0.1.0 segfaulted (exit -11) on block_start or k_spin out of range."""
    venv = _valid_state()
    arrays, values = venv.unwrapped.get_state()
    for key, v in (("state.block_start", -500), ("state.k_spin", 10**9), ("state.row0", 99)):
        bad = {**arrays, key: np.full_like(arrays[key], v)}
        with pytest.raises(ValueError, match=key.split(".")[1]):
            venv.unwrapped.set_state(bad, values)
    bad = {**arrays, "plant.inertia": -arrays["plant.inertia"]}
    with pytest.raises(ValueError, match="inertia"):
        venv.unwrapped.set_state(bad, values)


# -- bad files: exit 2, one line naming the file and the problem --------------------------------
def _npz_bytes(arrays: dict) -> bytes:
    import io

    buf = io.BytesIO()
    np.savez(buf, **arrays)
    return buf.getvalue()


def _huge_header_npz(path: Path) -> None:
    """An .npz whose one array declares 1e12 float64 elements but stores 16 bytes."""
    import io

    hdr = io.BytesIO()
    np.lib.format.write_array_header_1_0(
        hdr, {"descr": "<f8", "fortran_order": False, "shape": (10**12,)}
    )
    with zipfile.ZipFile(path, "w") as z:
        z.writestr("x.npy", hdr.getvalue() + b"\0" * 16)


@pytest.fixture(scope="module")
def checkpoint_run(tmp_path_factory):
    pytest.importorskip("stable_baselines3")
    from swm_baselines.train import train

    d = tmp_path_factory.mktemp("ckpt")
    cfg = _cfg(d / "cfg", steps=1024, ckpt=512)
    train(cfg, d / "run", quiet=True)
    return cfg, d / "run"


def _copy_run(src: Path, dst: Path) -> Path:
    import shutil

    shutil.copytree(src, dst)
    return dst / "checkpoints" / "model_512.pt"


def _corrupt(kind: str, ck: Path) -> None:
    npz, js = ck.with_suffix(".npz"), ck.with_suffix(".json")
    meta = json.loads(js.read_text())
    if kind == "empty_npz":
        npz.write_bytes(b"")
    elif kind == "truncated_npz":
        npz.write_bytes(npz.read_bytes()[: npz.stat().st_size // 2])
    elif kind == "huge_header_npz":
        _huge_header_npz(npz)
    elif kind == "no_train_state":
        del meta["train_state"]
    elif kind == "junk_ep_info":
        meta["train_state"]["ep_info_buffer"] = [{"r": "junk", "l": []}]
    elif kind == "deep_json":
        js.write_text("[" * 10_000 + "]" * 10_000)
        return
    elif kind == "torn_json":
        js.write_text(js.read_text()[:100])
        return
    if kind in ("no_train_state", "junk_ep_info"):
        meta.pop("files", None)  # a v1 manifest (no hashes): the content checks answer
        meta["format"] = "swm-checkpoint-v1"
        js.write_text(json.dumps(meta))
    elif kind.endswith("npz"):  # a matching hash: the reader's own checks answer
        meta.pop("files", None)
        meta["format"] = "swm-checkpoint-v1"
        js.write_text(json.dumps(meta))


CKPT_CASES = {
    "empty_npz": "empty",
    "truncated_npz": "not a valid .npz",
    "huge_header_npz": "declares",
    "no_train_state": "no train_state",
    "junk_ep_info": "ep_info_buffer",
    "deep_json": "nested",
    "torn_json": "not valid JSON",
}


@pytest.mark.slow  # one CLI process per bad file
@pytest.mark.parametrize("kind", sorted(CKPT_CASES))
def test_bad_checkpoint_files_are_one_line_errors(kind, checkpoint_run, tmp_path):
    cfg, run = checkpoint_run
    ck = _copy_run(run, tmp_path / "run")
    _corrupt(kind, ck)
    r = _cli("train", "--config", cfg, "--out", tmp_path / "run", "--resume", ck, timeout=300)
    assert r.returncode == 2, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ") and "Traceback" not in r.stderr
    assert CKPT_CASES[kind] in lines[0] and "model_512" in lines[0], lines[0]


BOMB = "a: &a [x, x, x, x, x, x, x, x, x]\n" + "".join(
    f"{c}: &{c} [*{p}, *{p}, *{p}, *{p}, *{p}, *{p}, *{p}, *{p}, *{p}]\n"
    for p, c in zip("abcdefgh", "bcdefghi", strict=True)
)
YAML_CASES = {
    "alias_bomb": (BOMB, "anchors"),
    "tag": ("name: !!python/object/apply:os.system [echo hi]\n", "tags"),
    "duplicate": ("name: a\nname: b\n", "duplicate key"),
    "deep": ("name: x\nenv_kwargs: " + "{a: " * 40 + "1" + "}" * 40 + "\n", "deeper"),
}


@pytest.mark.parametrize("case", sorted(YAML_CASES))
def test_crafted_yaml_is_refused_everywhere(case, tmp_path):
    text, match = YAML_CASES[case]
    f = tmp_path / f"{case}.yaml"
    f.write_text(text)
    r = _cli("evaluate", "--policies", "pd", "--scenario", f, "--episodes", 1, "--out",
             tmp_path / "out", timeout=120)  # fmt: skip
    assert r.returncode == 2 and match in r.stderr and str(f) in r.stderr, r.stderr
    assert len(r.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "out" / "results.json").exists()
    for load in ("swm_gym.physics.loader:load_yaml", "swm_gym.experiments.suite:load_suite"):
        mod, fn = load.split(":")
        with pytest.raises(ValueError, match=match):
            getattr(__import__(mod, fromlist=[fn]), fn)(str(f))


@pytest.mark.parametrize(
    ("key", "value", "match"),
    [
        ("n_envs", "1000000000", "n_envs"),
        ("n_timesteps", ".inf", "n_timesteps"),
        ("n_timesteps", "1.0e+30", "n_timesteps"),
        ("n_envs", "true", "n_envs"),
    ],
)
def test_absurd_training_sizes_are_refused(key, value, match, tmp_path):
    pytest.importorskip("stable_baselines3")
    from swm_baselines.train import load_config

    f = _cfg(tmp_path)
    f.write_text(f.read_text().replace(f"  {key}:", f"  {key}: {value}\n  _old_{key}:", 1))
    f.write_text("\n".join(ln for ln in f.read_text().splitlines() if "_old_" not in ln))
    with pytest.raises(ValueError, match=match):
        load_config(f)


def test_absurd_sweep_sizes_are_refused_and_only_takes_a_list(tmp_path):
    pytest.importorskip("stable_baselines3")
    from swm_baselines.sweep import load_sweep

    train_cfg = _cfg(tmp_path)
    base = f"sweep:\n  train: {train_cfg}\n"
    cases = {
        "  search: random\n  num_samples: 1000000000000\n  search_space: {gamma: {uniform: "
        "[0.9, 0.99]}}\n": "num_samples",
        "  search_space: {gamma: {grid: [" + ", ".join(["0.9"] * 1001) + "]}, "
        "gae_lambda: {grid: [" + ", ".join(["0.9"] * 1001) + "]}}\n": "configurations",
    }
    for body, match in cases.items():
        f = tmp_path / "s.yaml"
        f.write_text(base + body)
        with pytest.raises(ValueError, match=match):
            load_sweep(f)
    f.write_text(base + "  validation: {suite: quick, only: [amp_0.5, mismatch_30]}\n")
    assert load_sweep(f)["validation"]["only"] == ["amp_0.5", "mismatch_30"]


def _no_layer(*args, **kwargs):
    raise AssertionError("a network layer was built before the metadata was checked")


def test_agent_metadata_that_does_not_fit_its_weights_is_refused_before_building(
    tmp_path, monkeypatch
):
    pytest.importorskip("stable_baselines3")
    import shutil

    import torch

    from swm_baselines.agents import load_agent
    from swm_baselines.registry import PRETRAINED

    for arch, match in (([-4, 8], "net_arch"), ([8192, 8192], "does not fit")):
        shutil.copy(PRETRAINED / "ppo.pt", tmp_path / "a.pt")
        meta = json.loads((PRETRAINED / "ppo.json").read_text())
        meta["policy"]["net_arch"] = arch
        (tmp_path / "a.json").write_text(json.dumps(meta))
        with monkeypatch.context() as m:  # refused from the spec, before any layer is built
            m.setattr(torch.nn, "Linear", _no_layer)
            with pytest.raises(ValueError, match=match):
                load_agent(str(tmp_path / "a.pt"))


def test_npz_reader_refuses_what_a_crafted_archive_declares(tmp_path):
    f = tmp_path / "x.npz"
    _huge_header_npz(f)
    with pytest.raises(ValueError, match="declares"):
        load_npz(f)
    f.write_bytes(_npz_bytes({"a": np.arange(3)}))
    assert np.array_equal(load_npz(f)["a"], np.arange(3))
    f.write_bytes(_npz_bytes({"a": np.array([{"x": 1}], dtype=object)}))
    with pytest.raises(ValueError, match="object"):
        load_npz(f)


def test_strict_yaml_keeps_plain_documents():
    assert parse_yaml("a: [1, 2.5, x]\nb: {c: null}\n", "t") == {
        "a": [1, 2.5, "x"],
        "b": {"c": None},
    }


# -- writes under kills and full disks ----------------------------------------------------------
def test_atomic_write_leaves_the_old_file_on_a_full_disk(tmp_path, monkeypatch):
    f = tmp_path / "r.json"
    f.write_text("old")

    def full(path, writer):
        def w(fobj):
            fobj.write(b"new, half")
            raise OSError(errno.ENOSPC, "No space left on device")

        return real(path, w)

    real = atomic_mod.atomic_write
    with pytest.raises(DiskFullError, match="previous content is kept"):
        full(f, None)
    assert f.read_text() == "old" and [p.name for p in tmp_path.iterdir()] == ["r.json"]


def test_a_full_disk_during_a_checkpoint_keeps_the_previous_one(tmp_path, monkeypatch):
    pytest.importorskip("stable_baselines3")
    from swm_baselines import checkpoint as ck
    from swm_baselines.train import train

    cfg = _cfg(tmp_path / "cfg", steps=2048, ckpt=512)
    calls = {"n": 0}
    real = ck.atomic_write

    def flaky(path, writer):
        calls["n"] += 1
        if Path(path).name == "model_1024.npz":
            raise DiskFullError(errno.ENOSPC, f"no space left on the device writing {path}")
        return real(path, writer)

    monkeypatch.setattr(ck, "atomic_write", flaky)
    with pytest.raises(DiskFullError, match="model_512.pt is kept"):
        train(cfg, tmp_path / "run", quiet=True)
    names = sorted(p.name for p in (tmp_path / "run" / "checkpoints").iterdir())
    assert names == ["model_512.json", "model_512.npz", "model_512.pt"]
    monkeypatch.setattr(ck, "atomic_write", real)
    res = train(cfg, tmp_path / "run", resume="latest", quiet=True)
    assert res["timesteps"] == 2048


_WRITER = """
import sys, numpy as np
from swm_gym.files import atomic_write, write_json
big = np.random.default_rng(0).normal(size=200_000)
i = 0
while True:
    i += 1
    write_json(sys.argv[1] + "/r.json", {"i": i, "x": list(range(20_000))})
    atomic_write(sys.argv[1] + "/a.npz", lambda f: np.savez(f, i=np.array(i), big=big))
"""


@pytest.mark.slow  # 20 kill -9s of a writing process
def test_kill9_during_writes_never_leaves_a_torn_file(tmp_path):
    rng = random.Random(0)
    for _ in range(20):
        p = subprocess.Popen([sys.executable, "-c", _WRITER, str(tmp_path)])
        time.sleep(rng.uniform(0.4, 1.2))
        p.send_signal(signal.SIGKILL)
        p.wait()
        if (tmp_path / "r.json").exists():
            assert json.loads((tmp_path / "r.json").read_text())["i"] >= 1
        if (tmp_path / "a.npz").exists():
            assert load_npz(tmp_path / "a.npz")["big"].shape == (200_000,)
    leftovers = [p.name for p in tmp_path.iterdir() if p.name.endswith(".tmp")]
    assert len(leftovers) <= 20  # at most the one file each kill was writing


@pytest.mark.slow  # 20 kills of a real training run, each resumed from the latest checkpoint
def test_kill9_at_random_points_of_train_always_leaves_a_resumable_checkpoint(tmp_path):
    pytest.importorskip("stable_baselines3")
    from swm_baselines.checkpoint import latest_checkpoint

    cfg = _cfg(tmp_path / "cfg", steps=10**7, ckpt=512)
    out = tmp_path / "run"
    rng = random.Random(1)
    seen = set()
    for k in range(20):
        resume = ["--resume", "latest"] if latest_checkpoint(out) else []
        p = subprocess.Popen([*CLI, "train", "--config", str(cfg), "--out", str(out), *resume],
                             stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                             text=True)  # fmt: skip
        t0 = time.time()
        start = latest_checkpoint(out)
        while time.time() - t0 < 120 and latest_checkpoint(out) == start and p.poll() is None:
            time.sleep(0.05)  # until it has written one checkpoint of its own
        time.sleep(rng.uniform(0.0, 1.5))  # then anywhere: in a rollout, an update, a write
        p.send_signal(signal.SIGKILL)
        _, err = p.communicate()
        assert p.returncode == -9, err
        ck = latest_checkpoint(out)
        assert ck is not None, k
        seen.add(ck.name)
    assert len(seen) >= 10  # the run advanced through the kills
    r = _cli("train", "--config", _cfg(tmp_path / "c2", steps=int(ck.stem.split("_")[1]) + 512,
             ckpt=512), "--out", out, "--resume", "latest", timeout=600)  # fmt: skip
    assert r.returncode == 0, r.stderr


# -- output folders ------------------------------------------------------------------------------
def test_a_second_job_on_a_locked_out_is_refused_with_the_holders_pid(tmp_path):
    held = claim_out_dir(tmp_path / "o", "swm-gym train")
    r = _cli("evaluate", "--policies", "pd", "--scenario", "clean_step_to_5deg", "--episodes", 1,
             "--out", tmp_path / "o", timeout=120)  # fmt: skip
    assert r.returncode == 2 and f"pid {os.getpid()}" in r.stderr and "in use" in r.stderr
    held.release()
    claim_out_dir(tmp_path / "o", "again").release()  # free again once released


def test_symlinks_and_foreign_folders_are_refused(tmp_path):
    outside = tmp_path / "precious.txt"
    outside.write_text("keep me")
    out = tmp_path / "out"
    out.mkdir()
    (out / "results.json").symlink_to(outside)
    r = _cli("evaluate", "--policies", "pd", "--scenario", "clean_step_to_5deg", "--episodes", 1,
             "--out", out, "--overwrite", timeout=120)  # fmt: skip
    assert r.returncode == 2 and "symlink" in r.stderr and outside.read_text() == "keep me"
    with pytest.raises(ValueError, match="symlink"):
        atomic_write(out / "results.json", lambda f: f.write(b"x"))
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "progress.csv").write_text("my,own\n1,2\n")
    with pytest.raises(ValueError, match="not written by swm-gym.*--overwrite"):
        claim_out_dir(mine, "swm-gym train")
    assert (mine / "progress.csv").read_text() == "my,own\n1,2\n"
    claim_out_dir(mine, "swm-gym train", overwrite=True).release()


# -- signals ----------------------------------------------------------------------------------
@pytest.mark.slow  # a training process, signalled
def test_sigterm_during_train_saves_a_checkpoint(tmp_path):
    pytest.importorskip("stable_baselines3")
    cfg = _cfg(tmp_path / "cfg", steps=10**7, ckpt=10**6)
    out = tmp_path / "run"
    p = subprocess.Popen([*CLI, "train", "--config", str(cfg), "--out", str(out)],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)  # fmt: skip
    t0 = time.time()
    while time.time() - t0 < 120 and not (
        (out / "progress.csv").exists() and len((out / "progress.csv").read_text().splitlines()) > 3
    ):
        time.sleep(0.1)
    p.send_signal(signal.SIGTERM)
    _stdout, stderr = p.communicate(timeout=120)
    assert p.returncode == 130, stderr
    from swm_baselines.checkpoint import latest_checkpoint

    assert latest_checkpoint(out) is not None and "SIGTERM" in stderr


def test_sigint_during_benchmark_writes_the_finished_scenarios_marked_partial(tmp_path):
    suite = tmp_path / "s.yaml"
    suite.write_text(
        "name: s\ndefaults: {episode_steps: 200, steady_window_s: 0.05}\nscenarios:\n"
        "  - {name: first}\n  - {name: second, episode_steps: 1000000, steady_window_s: 1}\n"
    )
    out = tmp_path / "out"

    # SIGINT as a terminal's Ctrl-C delivers it, also where this suite runs as a background job
    # (which starts its children with SIGINT ignored, and Python then keeps it ignored)
    def ctrl_c_reaches_it():
        signal.signal(signal.SIGINT, signal.SIG_DFL)

    p = subprocess.Popen([*CLI, "benchmark", "--suite", str(suite), "--policies", "pd",
                          "--episodes", "2", "--out", str(out)],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                         preexec_fn=ctrl_c_reaches_it)  # fmt: skip
    # the benchmark says when a scenario is done: interrupt right after the first (the second
    # runs 10^6 steps), whatever the machine's load
    lines = []
    for line in p.stderr:
        lines.append(line)
        if "scenario 1/2 'first' done" in line:
            break
    assert p.poll() is None, "".join(lines)
    p.send_signal(signal.SIGINT)
    _stdout, rest = p.communicate(timeout=300)
    assert p.returncode == 130, rest
    said = rest.strip().splitlines()
    assert "Traceback" not in rest and said[-1].startswith("interrupted:"), rest
    assert all(x.startswith("benchmark: scenario") for x in said[:-1]), rest
    board = json.loads((out / "leaderboard.json").read_text())
    assert "second" in board["partial"] and list(board["scenarios"]) == ["first"]
    assert (out / "leaderboard.md").read_text().startswith("**PARTIAL**")


def test_a_parallel_scenario_is_stored_before_its_done_line(monkeypatch):
    """The parallel loop stores a scenario before it says "done": an interrupt right after
    the line (what a user's Ctrl-C on seeing it gives) keeps that scenario."""
    from types import SimpleNamespace

    from swm_gym.experiments import suite_run as R

    class Interrupting:
        def __init__(self, *a, **k):
            pass

        def __enter__(self):
            return self

        def __exit__(self, *exc):
            return False

        def advance(self, msg):
            if "'first' done" in msg:
                raise KeyboardInterrupt

    scenarios = [SimpleNamespace(name="first"), SimpleNamespace(name="second")]
    units = [(0, ({"policies": {}}, [SimpleNamespace(name="pd")])),
             (1, ({"policies": {}}, [SimpleNamespace(name="pd")]))]  # fmt: skip
    monkeypatch.setattr(R, "Progress", Interrupting)
    monkeypatch.setattr(R, "run_units", lambda *a: iter(units))
    monkeypatch.setattr(R, "_merge", lambda parts, n: ([], {"from": "first"}))
    board: dict = {"scenarios": {}}

    def store(board, sc, infos, res):
        board["scenarios"][sc.name] = res

    R.run_parallel(board, scenarios, ["pd"], 1, 0, False, False, store,
                   lambda b, name: b["scenarios"].pop(name, None), 2, None)  # fmt: skip
    assert list(board["scenarios"]) == ["first"]
    assert "1 of 2 scenarios finished" in board["partial"]


@pytest.mark.parametrize("where", ["make_policies", "evaluate", "_store"])
def test_an_interrupt_anywhere_in_a_scenario_keeps_the_finished_ones(tmp_path, monkeypatch, where):
    """Deterministically, wherever in the second scenario the interrupt lands."""
    from swm_gym.experiments import suite as S

    f = tmp_path / "s.yaml"
    f.write_text(
        "name: s\ndefaults: {episode_steps: 200, steady_window_s: 0.05}\nscenarios:\n"
        "  - {name: first}\n  - {name: second}\n  - {name: third}\n"
    )
    real, calls = getattr(S, where), []

    def hit(*a, **kw):
        calls.append(1)
        if len(calls) == 2:
            raise KeyboardInterrupt
        return real(*a, **kw)

    monkeypatch.setattr(S, where, hit)
    board = S.run_benchmark("spin-only", str(f), 1, 7, clean=False)
    assert list(board["scenarios"]) == ["first"] and list(board["_traces"]) == ["first"]
    assert "'second'" in board["partial"] and "1 of 3" in board["partial"]
    assert set(board["groups"]) == set(board["scenarios"]["first"]["policies"])


def test_a_costly_warm_start_says_what_it_costs(monkeypatch):
    """SWMPhysical-v0(control_period=1e-5) spent 23-31 s in its warm start, silent."""
    from swm_gym.envs import spin_schedule as task

    monkeypatch.setattr(task, "WARM_WARN_PERIODS", 500)  # 1 ms: ~1,260 periods
    task.warm_state.cache_clear()  # computed once per config and process: compute it anew
    with pytest.warns(UserWarning, match=r"warm start at control_period = 0.001 s runs 1,\d+"):
        gym.make("SWMPhysical-v0")
