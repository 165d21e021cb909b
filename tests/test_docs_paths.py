"""The docs name only what exists: every repository path in backticks (`swm_gym/envs/task.py`,
`configs/ppo_v1_generalist{,_residual}.yaml` with its braces expanded) and every dotted name of
the packages (`swm_gym.physics.spin.max_spin_torque`) in the docs and READMEs resolves today.
Upper-case segments are placeholders (`baselines/pretrained/NAME.pt`); generated leaderboards
and run tables are left out (they quote the runs they record)."""

import importlib
import itertools
import re
import warnings
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PATH = re.compile(r"`((?:swm_gym|baselines|scripts|tests|configs|docs)/[A-Za-z0-9_./{},*-]+)")
DOTTED = re.compile(r"\b((?:swm_gym|swm_baselines)(?:\.[A-Za-z_][A-Za-z0-9_]*)+)")
# names that are not import paths: the entry-point group the RL package registers under
NOT_MODULES = {"swm_gym.agents"}
GENERATED = ("bench_", "rl_goals", "rl_runs")


def _pages() -> list[Path]:
    pages = [ROOT / "README.md", ROOT / "baselines" / "README.md"]
    pages += sorted((ROOT / "docs").rglob("*.md"))
    return [p for p in pages if not any(g in str(p.relative_to(ROOT)) for g in GENERATED)]


def _expand(path: str) -> list[str]:
    """Shell-style braces: a{,_b}c -> ac, a_bc."""
    parts = re.split(r"(\{[^{}]*\})", path)
    options = [p[1:-1].split(",") if p.startswith("{") else [p] for p in parts]
    return ["".join(c) for c in itertools.product(*options)]


def _resolves(name: str) -> bool:
    parts = name.split(".")
    for i in range(len(parts), 0, -1):
        try:
            obj = importlib.import_module(".".join(parts[:i]))
        except ImportError:
            continue
        for attr in parts[i:]:
            if not hasattr(obj, attr):
                return False
            obj = getattr(obj, attr)
        return True
    return False


def test_every_path_named_in_the_docs_exists():
    missing = []
    for page in _pages():
        for m in PATH.finditer(page.read_text(encoding="utf-8")):
            raw = m.group(1).rstrip(".,:;)").split("::")[0]
            if "*" in raw or any(seg.isupper() for seg in re.split(r"[/._-]", raw) if seg):
                continue
            for path in _expand(raw):
                if not (ROOT / path).exists():
                    missing.append(f"{page.relative_to(ROOT)}: {path}")
    assert not missing, "named in the docs, not in the repository:\n" + "\n".join(missing)


def test_every_dotted_name_in_the_docs_resolves():
    pytest.importorskip("stable_baselines3")  # swm_baselines' modules import it
    warnings.simplefilter("ignore")
    bad = []
    for page in _pages():
        for m in DOTTED.finditer(page.read_text(encoding="utf-8")):
            name = m.group(1).rstrip(".")
            if name not in NOT_MODULES and not _resolves(name):
                bad.append(f"{page.relative_to(ROOT)}: {name}")
    assert not bad, "named in the docs, not importable:\n" + "\n".join(sorted(set(bad)))


def test_the_check_catches_a_stale_path(tmp_path):
    assert _expand("configs/ppo{,_a}.yaml") == ["configs/ppo.yaml", "configs/ppo_a.yaml"]
    assert not (ROOT / "swm_gym/dynamics.py").exists()  # the layout before the sub-packages
    assert not _resolves("swm_gym.spin.max_spin_torque")
    assert _resolves("swm_gym.physics.spin.max_spin_torque")


COMMAND = re.compile(r"swm-gym[ \t]+([a-z][a-z-]*)((?:[ \t]+[^\s`|]+)*)")
CODE = re.compile(r"```.*?```|`[^`\n]+`", re.S)


def _commands(text: str):
    """(subcommand, flags) of every ``swm-gym SUB ...`` shown as code (fenced blocks and
    inline spans; continued lines joined)."""
    for code in CODE.findall(text):
        code = re.sub(r"\\\n\s*", " ", code)
        for m in COMMAND.finditer(code):
            yield m.group(1), re.findall(r"(?<![\w-])(--[a-z][a-z0-9-]*)", m.group(2))


def test_every_cli_flag_named_in_the_docs_exists():
    from swm_gym.cli import build_parser

    parser = build_parser()
    subs = next(a for a in parser._actions if a.dest == "cmd").choices  # argparse's own map
    bad = []
    for page in _pages():
        for sub, flags in _commands(page.read_text(encoding="utf-8")):
            if sub not in subs:
                bad.append(f"{page.relative_to(ROOT)}: swm-gym {sub}: no such command")
                continue
            known = {o for a in subs[sub]._actions for o in a.option_strings}
            bad += [f"{page.relative_to(ROOT)}: swm-gym {sub} {f}" for f in flags if f not in known]
    assert not bad, "named in the docs, not accepted by the CLI:\n" + "\n".join(sorted(set(bad)))


# a page that reads as a log: "session 8", "this round", "(issue 14)", "before issue 12"
LOG = re.compile(
    r"\b(sessions? \d+|this round|last round|(before|after|since) issue \d+)\b|\(issue \d+\)",
    re.I,
)


def test_the_docs_describe_the_present():
    """History goes to CHANGELOG.md; the docs say what is (generated leaderboards quote the
    runs they record and are left out)."""
    found = [
        f"{page.relative_to(ROOT)}:{i}: {m.group(0)}"
        for page in _pages()
        for i, line in enumerate(page.read_text(encoding="utf-8").splitlines(), 1)
        for m in LOG.finditer(line)
    ]
    assert not found, "history in the docs (move it to CHANGELOG.md):\n" + "\n".join(found)
    assert LOG.search("as measured in session 8") and LOG.search("(issue 14)")


# a page of the site named as a path ("docs/benchmark.md", or `benchmark.md` in code) where a
# link would take the reader there
MENTION = re.compile(r"(?<!\]\()(?<![/\w`])(`?)(?:docs/)?([\w/.-]+\.md)(#[\w-]+)?\1(?![\]\w])")


def test_every_docs_page_mention_is_a_link():
    """On the site's pages, "docs/X.md" (or `X.md` in code) for a page X of the site is a
    Markdown link, outside code blocks and outside the tables generated from the code's
    declarations (scripts/docs_tables.py: they keep the docstrings' wording, which the API
    page shows too)."""
    docs = ROOT / "docs"
    site_pages = {p.relative_to(docs).as_posix() for p in docs.rglob("*.md")}
    bad = []
    for page in sorted(docs.rglob("*.md")):
        text = re.sub(r"```.*?```", "", page.read_text(), flags=re.S)
        text = re.sub(r"<!-- generated: (\S+) -->.*?<!-- end: \1 -->", "", text, flags=re.S)
        for m in MENTION.finditer(text):
            named = m.group(0).strip("`")
            if m.group(2) in site_pages and (named.startswith("docs/") or m.group(1)):
                bad.append(f"{page.relative_to(ROOT)}: {m.group(0)}")
    assert not bad, "not links:\n" + "\n".join(bad[:40])
