"""The product's face (issue 33): the command line a newcomer meets, progress off a terminal,
the benchmark in parallel, the vector env's frames, videos, the compile notice, headless
rendering and the README's shape."""

import io
import json
import os
import re
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import swm_gym  # noqa: F401
from swm_gym.cli import main

ROOT = Path(__file__).resolve().parent.parent
TINY = (
    "name: tiny\ndefaults: {episode_steps: 200, steady_window_s: 0.05}\nscenarios:\n"
    "  - {name: a, env_kwargs: {disturbance: mixed, disturbance_max: 0.2}}\n"
    "  - {name: b, env_kwargs: {disturbance: mixed, disturbance_max: 0.5, spin_level: 2}}\n"
)


def test_bare_command_prints_a_short_usage(capsys):
    assert main([]) == 0
    out = capsys.readouterr().out
    for cmd in ("benchmark", "evaluate", "list", "reproduce", "train", "warmup"):
        assert re.search(rf"^\s+{cmd}\b", out, re.M), cmd
    assert len(out.splitlines()) <= 15


def test_evaluate_takes_suite_scenario_names_and_lists_them_on_a_miss():
    from swm_gym.experiments.suite_file import find_scenario, load_suite

    quick = {s.name: s for s in load_suite("quick")[1]}
    assert find_scenario("quick:amp_0.5") == quick["amp_0.5"]
    assert find_scenario("mismatch_30").name == "mismatch_30"  # the standard suite's first
    assert find_scenario("random_torques_v1").name == "random_torques_v1"  # a shipped one
    with pytest.raises(ValueError) as e:
        find_scenario("amp_0.7")
    msg = str(e.value)
    assert "amp_0.5" in msg and "quick" in msg and "random_torques" in msg
    with pytest.raises(ValueError, match="no suite 'nope'"):
        find_scenario("nope:amp_0.5")
    with pytest.raises(ValueError, match="no such file"):
        find_scenario("missing/file.yaml")


def test_help_texts_name_paths_that_exist():
    """Every repository path a help text names exists (configs/..., docs/...)."""
    from swm_gym.cli import build_parser

    ap = build_parser()
    texts = [ap.format_help()]
    for action in ap._subparsers._group_actions:
        texts += [p.format_help() for p in action.choices.values()]
    named = set(re.findall(r"\b((?:configs|docs|baselines|scripts)/[\w./*-]+\w)", " ".join(texts)))
    missing = [p for p in named if "*" not in p and not (ROOT / p).exists()]
    assert named and not missing, missing


def test_progress_lines_appear_when_the_stream_is_not_a_terminal():
    from swm_gym.experiments.progress import Progress

    buf = io.StringIO()
    with Progress("job", 3, "run", stream=buf) as p:
        for k in range(3):
            p.running("x", 5, 10)  # nothing off a terminal
            p.advance(f"unit {k} done")
    lines = buf.getvalue().splitlines()
    assert len(lines) == 3 and all("elapsed" in x and "ETA" in x for x in lines), lines
    assert lines[1].startswith("job: unit 1 done (run 2/3)")


def test_benchmark_prints_progress_lines_into_a_pipe(tmp_path):
    suite = tmp_path / "tiny.yaml"
    suite.write_text(TINY)
    r = subprocess.run(
        [sys.executable, "-m", "swm_gym", "benchmark", "--suite", str(suite), "--policies",
         "spin-only,pd", "--episodes", "2", "--workers", "1", "--out", str(tmp_path / "o")],
        capture_output=True, text=True, timeout=600, check=False,
    )  # fmt: skip
    assert r.returncode == 0, r.stderr[-2000:]
    lines = [x for x in r.stderr.splitlines() if x.startswith("benchmark:")]
    assert len(lines) == 2 and all("ETA" in x and "elapsed" in x for x in lines), r.stderr


def _strip(board: dict) -> dict:
    return {k: v for k, v in board.items() if k not in ("wall_time_s", "_traces")}


@pytest.mark.slow  # two worker processes start and load the kernels
def test_parallel_benchmark_equals_the_serial_one_bit_for_bit(tmp_path):
    from swm_gym.experiments.suite import run_benchmark

    suite = tmp_path / "tiny.yaml"
    suite.write_text(TINY)
    pols = "spin-only,pid,ppo-orientation"
    serial = run_benchmark(pols, str(suite), episodes=2, seed=11, workers=1)
    par = run_benchmark(pols, str(suite), episodes=2, seed=11, workers=2)
    assert json.dumps(_strip(serial), sort_keys=True) == json.dumps(_strip(par), sort_keys=True)
    assert list(par["scenarios"]) == ["a", "b"]
    for sc in ("a", "b"):
        for name, rec in serial["_traces"][sc].items():
            other = par["_traces"][sc][name]
            for key in ("ang", "T_d", "cur2"):
                assert np.array_equal(getattr(rec, key), getattr(other, key), equal_nan=True)


def test_vector_env_renders_its_first_env():
    v = gym.make_vec("SWM-v1", num_envs=3, vectorization_mode="vector_entry_point",
                     render_mode="rgb_array")  # fmt: skip
    e = gym.make("SWM-v1", render_mode="rgb_array")
    v.reset(seed=4)
    e.reset(seed=4)
    for _ in range(30):
        v.step(np.zeros((3, 2)))
        e.step(np.zeros(2))
    (frame,) = v.render()  # Gymnasium's vector API: a tuple of frames (here the first env's)
    assert frame.shape == (400, 720, 3) and frame.dtype == np.uint8
    assert np.array_equal(frame, e.render())
    assert v.metadata["render_fps"] == 1000
    with pytest.raises(ValueError, match="rgb_array"):
        gym.make_vec("SWM-v1", num_envs=2, vectorization_mode="vector_entry_point",
                     render_mode="human")  # fmt: skip


def test_video_fps_follows_frame_skip_and_speed():
    from swm_gym.envs.video import video_fps

    assert video_fps(0.001) == pytest.approx(1000)
    assert video_fps(0.001, 10) == pytest.approx(100)
    assert video_fps(0.001, 10, 0.25) == pytest.approx(25)
    for bad in ({"frame_skip": 0}, {"frame_skip": 2.5}, {"speed": 0}, {"speed": float("nan")}):
        with pytest.raises(ValueError):
            video_fps(0.001, **bad)


@pytest.mark.slow  # writes a video (moviepy: the video extra)
def test_record_video_with_frame_skip_plays_at_the_chosen_speed(tmp_path):
    pytest.importorskip("moviepy")
    from moviepy import VideoFileClip

    from swm_gym.envs.video import RecordVideo

    env = RecordVideo(gym.make("SWM-v1", render_mode="rgb_array", max_episode_steps=300),
                      str(tmp_path), frame_skip=10, speed=0.25)  # fmt: skip
    env.reset(seed=0)
    done = False
    while not done:
        *_, te, tr, _ = env.step(np.zeros(2))
        done = te or tr
    env.close()
    (video,) = tmp_path.glob("*.mp4")
    clip = VideoFileClip(str(video))
    assert clip.fps == pytest.approx(25)
    assert clip.duration == pytest.approx(0.3 / 0.25, abs=0.1)  # 0.3 s of sim, 4x slower
    clip.close()


def test_compile_notice_names_a_long_compile_and_its_time(monkeypatch, capsys):
    import time
    from types import SimpleNamespace

    from swm_gym.physics import compile_notice as N

    monkeypatch.setattr(N, "AFTER_S", 0.05)
    notice = N._Notice()
    disp = SimpleNamespace(py_func=SimpleNamespace(__module__="swm_gym.x", __qualname__="kern"))
    notice.start(disp)
    notice.start(disp)  # a nested compile says nothing of its own
    time.sleep(0.3)
    notice.end()
    notice.end()
    err = capsys.readouterr().err
    assert "compiling swm_gym.x.kern" in err and re.search(r"compiled swm_gym.x.kern in \d", err)
    assert err.count("compiling") == 1
    notice.start(disp)  # a quick one (a cache load) prints nothing
    notice.end()
    assert capsys.readouterr().err == ""
    other = SimpleNamespace(py_func=SimpleNamespace(__module__="numpy", __qualname__="f"))
    notice.start(other)  # not the package's: nothing
    time.sleep(0.2)
    notice.end()
    assert capsys.readouterr().err == ""


def test_human_render_headless_prints_no_xdg_error():
    pytest.importorskip("pygame")
    code = (
        "import warnings, gymnasium as gym, numpy as np, swm_gym\n"
        "env = gym.make('SWM-v1', render_mode='human')\nenv.reset(seed=0)\n"
        "with warnings.catch_warnings(record=True) as w:\n"
        "    warnings.simplefilter('always')\n"
        "    for _ in range(60): env.step(np.zeros(2))\n"
        "print('warned', any('no display' in str(x.message) for x in w))\n"
    )
    drop = ("DISPLAY", "WAYLAND_DISPLAY", "SDL_VIDEODRIVER", "XDG_RUNTIME_DIR")
    env = {k: v for k, v in os.environ.items() if k not in drop}
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env,
                       timeout=600, check=False)  # fmt: skip
    assert r.returncode == 0, r.stderr[-2000:]
    assert "XDG_RUNTIME_DIR" not in r.stderr, r.stderr
    assert "warned True" in r.stdout


def test_table_numbers_have_three_significant_figures_in_plain_notation():
    from swm_gym.experiments.numbers import column, num, plural, with_ci

    assert [num(v) for v in (0.06952, 3.48, 6.96e-08, 0.09996, 123.4, 0.0049, 0, None)] == [
        "0.0695", "3.48", "<0.0001", "0.100", "123", "0.00490", "0", "–"
    ]  # fmt: skip
    assert with_ci(0.505, [0.505, 0.505]) == "0.505 (det.)"
    assert with_ci(0.2, [0.1, 0.3]) == "0.200 [0.100, 0.300]"
    assert plural(1, "episode") == "1 episode" and plural(16, "episode") == "16 episodes"
    assert column("rms_feedback_torque_nm") == "feedback torque [N m]"


def test_leaderboard_markdown_is_plain(tmp_path):
    """Written from a real (tiny) run: no e-notation, no snake_case column, '1 episode'."""
    from swm_gym.experiments.harness import evaluate, load_scenario, make_policies, write_results
    from swm_gym.experiments.suite import run_benchmark, write_leaderboard

    suite = tmp_path / "tiny.yaml"
    suite.write_text(TINY)
    board = run_benchmark("spin-only,pd", str(suite), episodes=1, seed=3)
    write_leaderboard(board, tmp_path / "lb")
    md = (tmp_path / "lb" / "leaderboard.md").read_text()
    assert "1 episode per scenario" in md
    assert not re.search(r"\d\.?\d*e[-+]\d", md), re.findall(r"\S*\de[-+]\d\S*", md)
    sc = load_scenario("clean_step_to_5deg")
    res = evaluate(make_policies("spin-only,pd", sc), sc, episodes=1, seed=3)
    write_results(res, tmp_path / "ev")
    table = (tmp_path / "ev" / "results.md").read_text()
    head = next(x for x in table.splitlines() if x.startswith("| policy"))
    assert "_" not in head and "RMS error [deg]" in head, head
    assert "1 episode," in table


def test_env_page_summary_box_says_what_the_env_is():
    """docs/envs.md's summary box (Gymnasium's env-page shape) against the env itself."""
    text = (ROOT / "docs" / "envs.md").read_text()
    box = text.split("| Vector env |")[0]
    env = gym.make("SWM-v1")
    assert f"`{env.action_space}`" in box
    assert "(13,), float32)` full state" in box and env.observation_space.shape == (13,)
    assert gym.make("SWM-v1", observation_mode="orientation").observation_space.shape == (10,)
    assert f"{env.spec.max_episode_steps} steps" in box and env.unwrapped.dt == 1e-3
    assert f"`render_fps` {env.metadata['render_fps']}" in box
    assert "![" in text.split("| Import |")[0]  # the picture above the box


README = (ROOT / "README.md").read_text()


def _quickstart_commands() -> list[str]:
    block = README.split("## Quickstart", 1)[1].split("```bash", 1)[1].split("```", 1)[0]
    return [line.split("#")[0].strip() for line in block.strip().splitlines()]


def test_readme_is_short_with_a_picture_and_two_commands():
    words = len(re.findall(r"\S+", README))
    assert words <= 800, f"README has {words} words"
    assert re.search(r"!\[[^\]]*\]\((docs/figures/[\w.]+)\)", README)
    pic = re.search(r"!\[[^\]]*\]\((docs/figures/[\w.]+)\)", README).group(1)
    assert (ROOT / pic).is_file()
    first = README.split("\n\n")[1]
    assert len(first.split()) <= 80, "the first paragraph says what and for whom, briefly"
    assert _quickstart_commands() == ["make compare", "make test"]
    assert "MEASURED" not in README  # the times are filled in


def test_readme_test_command_is_what_ci_runs():
    ci = (ROOT / ".ci" / "run").read_text()
    test_cmd = _quickstart_commands()[1]
    assert re.search(rf"^{re.escape(test_cmd)}$", ci, re.M), ci


@pytest.mark.slow  # a benchmark through make, on a tiny suite
def test_readme_main_job_runs_on_a_tiny_suite(tmp_path):
    """`make compare` (the README's main job) with its suite, policies and episodes made
    small: it prints progress and the leaderboard, and writes it."""
    import shutil

    make = shutil.which("make")
    if make is None:
        pytest.skip("no make")
    suite = tmp_path / "tiny.yaml"
    suite.write_text(TINY)
    venv = Path(sys.prefix)
    out = tmp_path / "compare"
    r = subprocess.run(
        [make, "-C", str(ROOT), "compare", f"VENV={venv}", "-o", f"{venv}/.dev",
         f"COMPARE_SUITE={suite}", "COMPARE_POLICIES=spin-only,pd,ppo", "COMPARE_EPISODES=2",
         f"COMPARE_OUT={out}"],
        capture_output=True, text=True, timeout=900, check=False,
    )  # fmt: skip
    assert r.returncode == 0, (r.stdout + r.stderr)[-3000:]
    assert "Leaderboard: suite tiny" in r.stdout
    assert (out / "leaderboard.json").is_file() and (out / "error_by_scenario.png").is_file()
    assert re.search(r"benchmark: scenario 2/2 'b' done.*ETA", r.stderr), r.stderr[-2000:]


def test_benchmark_page_is_generated_from_its_leaderboard():
    """docs/leaderboard.md is scripts/benchmark_page.py's output for the committed board (a
    hand edit or a new board without regenerating fails)."""
    import importlib.util

    spec = importlib.util.spec_from_file_location("bp", ROOT / "scripts" / "benchmark_page.py")
    bp = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(bp)
    src = "docs/bench_quick_v1_leaderboard.json"
    board = json.loads((ROOT / src).read_text())
    page = bp.page(board, "bench_quick_v1_leaderboard.md", src)
    assert (ROOT / "docs" / "leaderboard.md").read_text() == page
    assert all(f"| {n} |" in page for n in board["groups"])


def test_evaluate_prints_a_progress_line_per_policy_into_a_pipe(tmp_path):
    r = subprocess.run(
        [sys.executable, "-m", "swm_gym", "evaluate", "--policies", "spin-only,pd", "--scenario",
         "quick:amp_0.5", "--episodes", "2", "--out", str(tmp_path / "o")],
        capture_output=True, text=True, timeout=600, check=False,
    )  # fmt: skip
    assert r.returncode == 0, r.stderr[-2000:]
    lines = [x for x in r.stderr.splitlines() if x.startswith("evaluate:")]
    assert len(lines) == 2 and "policy 2/2 'pd' done" in lines[1] and "ETA" in lines[1], r.stderr


@pytest.mark.slow  # starts a local Ray cluster
def test_benchmark_on_ray_equals_the_serial_run(tmp_path):
    pytest.importorskip("ray")
    from swm_gym.experiments.suite import run_benchmark

    suite = tmp_path / "tiny.yaml"
    suite.write_text(TINY)
    serial = run_benchmark("spin-only,pd", str(suite), episodes=2, seed=13, workers=1)
    on_ray = run_benchmark("spin-only,pd", str(suite), episodes=2, seed=13, address="local")
    assert json.dumps(_strip(serial), sort_keys=True) == json.dumps(_strip(on_ray), sort_keys=True)
