"""Package boundaries (issue 9): layers import only downwards, the library never imports the RL
package, and a wheel installed outside the checkout holds every module and data file of the
checkout and serves gym.make, named scenarios, the shipped agents and ``swm-gym evaluate``."""

from __future__ import annotations

import ast
import os
import re
import subprocess
import sys
import tomllib
import venv
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
LAYERS = ["files", "physics", "envs", "control", "experiments"]  # each imports only those before


def _imports(path: Path) -> set[str]:
    out: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            out.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module:
            out.add(node.module)
    return out


def test_layers_import_only_downwards_and_never_the_rl_package():
    for path in (ROOT / "swm_gym").rglob("*.py"):
        rel = path.relative_to(ROOT / "swm_gym").parts
        layer = rel[0] if rel[0] in LAYERS else None
        for mod in _imports(path):
            # only the command line (its parser and its handlers) reaches the RL package
            cli = rel in (("cli.py",), ("commands.py",))
            assert not mod.startswith(("swm_baselines", "baselines")) or cli, (
                path,
                mod,
            )
            parts = mod.split(".")
            if parts[0] != "swm_gym" or len(parts) < 2 or layer is None:
                continue
            if parts[1] in LAYERS:
                assert LAYERS.index(parts[1]) <= LAYERS.index(layer), f"{path}: imports {mod}"
            else:
                assert parts[1] in ("data",) or mod == "swm_gym", f"{path}: imports {mod}"


def test_importing_the_library_needs_no_torch():
    code = (
        "import sys, gymnasium as gym, swm_gym; "
        "from swm_gym.experiments import harness, reproduce; "
        "gym.make('SWM-v0').reset(seed=0); "
        "from swm_gym.experiments.policies import pretrained_agents; pretrained_agents(); "
        "assert 'torch' not in sys.modules, 'torch imported'"
    )
    subprocess.run([sys.executable, "-c", code], check=True, cwd="/")


@pytest.mark.slow
def test_wheel_outside_the_checkout(tmp_path):
    """Build the wheel, install it into a fresh venv (CPU torch first, as .ci/run does) and run
    the user-facing jobs from a folder that is not the checkout."""
    wheels = tmp_path / "wheels"
    built = subprocess.run(
        [sys.executable, "-m", "build", "--wheel", "--outdir", str(wheels), str(ROOT)],
        check=True,
        capture_output=True,
        text=True,
    )
    # no packaging warnings (every data folder is a declared package)
    log = built.stdout + built.stderr
    assert "BuildBackendWarning" not in log and "absent from the `packages`" not in log, log[-3000:]
    (whl,) = wheels.glob("swm_gym-*.whl")
    env_dir = tmp_path / "venv"
    venv.create(env_dir, with_pip=True)
    py = env_dir / "bin" / "python"
    pip = [str(py), "-m", "pip", "install", "-q"]
    subprocess.run([*pip, "torch==2.13.0"], check=True)
    subprocess.run([*pip, f"{whl}[train]"], check=True)
    work = tmp_path / "elsewhere"
    work.mkdir()
    run_env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH",)}
    exe = env_dir / "bin" / "swm-gym"

    def run(*args: str) -> str:
        r = subprocess.run(args, cwd=work, env=run_env, capture_output=True, text=True, check=False)
        assert r.returncode == 0, r.stdout + r.stderr
        return r.stdout

    out = run(
        str(py),
        "-c",
        "import swm_gym, swm_baselines, gymnasium as gym; gym.make('SWM-v0').reset(seed=0); "
        "from swm_gym.experiments.scenarios import scenario_names; print(scenario_names()); "
        "print(swm_gym.__file__); print(swm_baselines.__file__)",
    )
    assert "paper_fig9" in out and str(ROOT) not in out
    # every module and package-data file of the checkout is in the installed packages (the
    # jobs that read them, reproduce and benchmark included, are tested in the checkout)
    lib, rl = (Path(line).parent for line in out.strip().splitlines()[-2:])
    data = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
    for pkg, src, dst in (
        ("swm_gym", ROOT / "swm_gym", lib),
        ("swm_baselines", ROOT / "baselines", rl),
    ):
        wanted = {f for f in src.rglob("*.py") if "__pycache__" not in f.parts}
        for pattern in data["package-data"][pkg]:
            wanted |= set(src.glob(pattern))
        missing = sorted(
            str(f.relative_to(src)) for f in wanted if not (dst / f.relative_to(src)).is_file()
        )
        assert not missing, f"{pkg}: not in the wheel: {missing}"
    out = run(
        str(exe), "evaluate", "--scenario", "paper_fig9", "--policies", "spin-only,ppo",
        "--episodes", "1", "--out", str(work / "ev"),
    )  # fmt: skip
    # (spin-only, not pid: a classical controller's first act compiles its kernel, 80 s here;
    # the controllers are tested in the checkout, the wheel's part is the agents and the CLI)
    assert "| spin-only |" in out and "| ppo |" in out
    assert "--fast" in run(str(exe), "reproduce", "--help")


def test_version_module_entry_and_list():
    """`swm-gym --version`, `python -m swm_gym`, `swm-gym list` (env ids, every controller
    and shipped agent, scenarios, suites), and the licence declared in the metadata."""
    import json
    from importlib.metadata import metadata

    import swm_gym
    from swm_gym.control.registry import CONTROLLERS
    from swm_gym.experiments.policies import pretrained_agents

    r = subprocess.run([sys.executable, "-m", "swm_gym", "--version"], capture_output=True,
                       text=True, check=True)  # fmt: skip
    assert r.stdout.strip() == f"swm-gym {swm_gym.__version__}"
    r = subprocess.run([sys.executable, "-m", "swm_gym", "list", "--json"], capture_output=True,
                       text=True, check=True)  # fmt: skip
    cat = json.loads(r.stdout)
    assert list(cat["envs"]) == list(swm_gym.ENV_IDS)
    assert cat["variants"] == list(swm_gym.VARIANT_IDS) and "SWM-amp_0p5-v0" in cat["variants"]
    assert set(CONTROLLERS) <= set(cat["controllers"]) and "spin-only" in cat["controllers"]
    assert cat["agents"] == pretrained_agents() and "standard" in cat["suites"]
    assert "paper_fig9" in cat["scenarios"]
    meta = metadata("swm-gym")
    assert meta["License-Expression"] == "MIT" or meta["License"] == "MIT"
    assert (ROOT / "LICENSE").read_text().startswith("MIT License")
    assert (ROOT / "swm_gym" / "py.typed").is_file()
    import yaml

    cff = yaml.safe_load((ROOT / "CITATION.cff").read_text())
    paper = cff["references"][0]
    assert paper["number"] == "IMECE2007-42347"
    assert [a["family-names"] for a in paper["authors"]] == ["Son", "Lee"]


@pytest.mark.slow  # builds the docs site twice
def test_docs_build_strict_and_fail_on_a_broken_reference(tmp_path):
    """The docs site builds in strict mode (as CI's `make docs`), and a broken link or API
    reference fails the build."""
    import shutil

    pytest.importorskip("mkdocs")
    site = tmp_path / "site"
    for f in ("mkdocs.yml",):
        shutil.copy(ROOT / f, tmp_path / f)
    (tmp_path / "scripts").mkdir()
    shutil.copy(ROOT / "scripts" / "mkdocs_hooks.py", tmp_path / "scripts" / "mkdocs_hooks.py")
    shutil.copytree(ROOT / "docs", tmp_path / "docs")
    (tmp_path / "swm_gym").symlink_to(ROOT / "swm_gym")
    env = {**os.environ, "NO_MKDOCS_2_WARNING": "1"}

    def build() -> int:
        # not --quiet: it hides the warnings that --strict counts (a broken link passes)
        cmd = [sys.executable, "-m", "mkdocs", "build", "--strict", "-d", str(site)]
        r = subprocess.run(cmd, cwd=tmp_path, env=env, capture_output=True, text=True)
        last_log[0] = r.stdout + r.stderr
        return r.returncode

    last_log = [""]

    assert build() == 0
    api_html = (site / "api" / "index.html").read_text()
    assert "SWMVectorEnv" in api_html
    # rendered, not raw: no docstring template holes, no Sphinx roles as text (outside code)
    text = re.sub(r'<div class="highlight">.*?</div>', "", api_html, flags=re.S)
    text = re.sub(r"<[^>]+>", "", text)
    assert not re.findall(r"\{[A-Z][A-Z_]{3,}\}", text), "a docstring template hole"
    roles = re.findall(r":(?:mod|class|func|meth|data|attr|obj|exc):", text)
    assert not roles, f"{len(roles)} Sphinx roles shown as text"
    assert "tilt angle alpha (XYZ Euler" in text  # the filled observation table
    # every page is in the nav
    assert 'not included in the "nav"' not in last_log[0], last_log[0]
    rl = tmp_path / "docs" / "rl.md"
    good = rl.read_text()
    rl.write_text(good + "\n[a broken link](no_such_page.md)\n")
    assert build() != 0
    rl.write_text(good)
    api = tmp_path / "docs" / "api.md"
    api.write_text(api.read_text() + "\n::: swm_gym.no_such_module\n")
    assert build() != 0
