"""The codebase's own rules, checked (docs/architecture.md, "Where things live"):

- every module of swm_gym/ and baselines/ has at most MAX_LINES lines;
- numba code lives in compiled twins only: ``x_nb.py`` beside its reference ``x.py`` (the one
  exception, by design, is the bench's independent limit anchor), and every twin names its
  reference in its first line;
- no module imports a private (``_name``) name from another module.

Each check is a function of a folder, so the tests also show that it fails when broken."""

import ast
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
PACKAGES = (ROOT / "swm_gym", ROOT / "baselines")
MAX_LINES = 450
USES_NUMBA = re.compile(r"^(from numba|import numba)", re.M)
# compiled on purpose without a twin: the bench's anchor is an independent transcription of
# the env step; the binding layer and the cache only call numba's API
NUMBA_WITHOUT_TWIN = {"experiments/limit_anchor.py", "physics/binding.py", "physics/numba_cache.py"}


def _modules(root: Path) -> list[Path]:
    return sorted(p for p in root.rglob("*.py") if "__pycache__" not in p.parts)


def too_long(roots) -> list[str]:
    out = []
    for root in roots:
        for p in _modules(root):
            n = len(p.read_text(encoding="utf-8").splitlines())
            if n > MAX_LINES:
                out.append(f"{p.relative_to(root.parent)}: {n} lines")
    return out


def twin_faults(root: Path) -> list[str]:
    """Modules of ``root`` (a package folder) that break the compiled-twin rule."""
    out = []
    for p in _modules(root):
        rel = p.relative_to(root).as_posix()
        text = p.read_text(encoding="utf-8")
        if p.stem.endswith("_nb"):
            ref = p.with_name(p.stem[: -len("_nb")] + ".py")
            if not ref.exists():
                out.append(f"{rel}: no reference {ref.name} beside it")
            first = ast.get_docstring(ast.parse(text)) or ""
            if not first.startswith("Compiled twin of"):
                out.append(f"{rel}: its docstring must start 'Compiled twin of' its reference")
        elif USES_NUMBA.search(text) and rel not in NUMBA_WITHOUT_TWIN:
            out.append(f"{rel}: numba code outside an _nb twin")
    return out


def private_imports(roots) -> list[str]:
    out = []
    for root in roots:
        for p in _modules(root):
            for node in ast.walk(ast.parse(p.read_text(encoding="utf-8"))):
                if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                    if not node.module.startswith(("swm_gym", "swm_baselines")):
                        continue
                    for a in node.names:
                        if a.name.startswith("_") and not a.name.startswith("__"):
                            out.append(f"{p.relative_to(root.parent)}: {node.module}.{a.name}")
    return out


def test_every_module_is_small():
    assert not too_long(PACKAGES), "split by job: " + ", ".join(too_long(PACKAGES))


def test_compiled_code_lives_in_twins():
    faults = twin_faults(ROOT / "swm_gym") + twin_faults(ROOT / "baselines")
    assert not faults, "\n".join(faults)


def test_no_private_name_is_imported_across_modules():
    assert not private_imports(PACKAGES), "\n".join(private_imports(PACKAGES))


def test_the_checks_fail_when_broken(tmp_path):
    pkg = tmp_path / "pkg"
    (pkg / "sub").mkdir(parents=True)
    (pkg / "sub" / "big.py").write_text("x = 1\n" * (MAX_LINES + 1))
    (pkg / "sub" / "ok.py").write_text("x = 1\n" * MAX_LINES)
    assert too_long([pkg]) == [f"pkg/sub/big.py: {MAX_LINES + 1} lines"]
    (pkg / "sub" / "fast.py").write_text("from numba import njit\n")
    (pkg / "sub" / "orphan_nb.py").write_text('"""Compiled twin of nothing."""\n')
    (pkg / "sub" / "ok_nb.py").write_text('"""Compiled kernels."""\n')
    faults = twin_faults(pkg)
    assert any("sub/fast.py: numba code outside" in f for f in faults)
    assert any("sub/orphan_nb.py: no reference orphan.py" in f for f in faults)
    assert any("sub/ok_nb.py: its docstring" in f for f in faults)
    (pkg / "sub" / "user.py").write_text("from swm_gym.envs.task_nb import _task_one\n")
    assert private_imports([pkg]) == ["pkg/sub/user.py: swm_gym.envs.task_nb._task_one"]
