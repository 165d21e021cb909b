"""Every quotation of the paper in the docs and the code is verbatim.

The convention (docs/index.md, "Conventions"): a passage of the paper is quoted in curly
double quotes, “like this”, and nothing else is. Each is checked against
../shared/paper/IMECE2007-42347.txt with all whitespace removed on both sides (the text's
tables are split by tabs and line breaks: "Offse\\tt of mass centre"). A user's clone has no
paper beside it: the test skips there, with the reason; CI has it.
"""

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PAPER = ROOT.parent / "shared" / "paper" / "IMECE2007-42347.txt"
QUOTE = re.compile(r"“([^”]*)”", re.S)


def _squash(text: str) -> str:
    return "".join(text.split())


def _sources() -> list[Path]:
    files = [ROOT / "README.md", ROOT / "CHANGELOG.md"]
    for folder, pattern in (("docs", "*.md"), ("docs", "*.ipynb"), ("swm_gym", "*.py"),
                            ("baselines", "*.py"), ("scripts", "*.py")):  # fmt: skip
        files += sorted((ROOT / folder).rglob(pattern))
    return [f for f in files if f.is_file()]


def _quotes() -> list[tuple[str, int, str]]:
    out = []
    for f in _sources():
        text = f.read_text(encoding="utf-8", errors="replace")
        for m in QUOTE.finditer(text):
            line = text.count("\n", 0, m.start()) + 1
            out.append((str(f.relative_to(ROOT)), line, m.group(1)))
    return out


@pytest.mark.skipif(
    not PAPER.is_file(), reason=f"the paper's text is not beside the repo ({PAPER})"
)
def test_every_quotation_of_the_paper_is_verbatim():
    paper = _squash(PAPER.read_text(encoding="utf-8"))
    quotes = _quotes()
    assert len(quotes) >= 10, "the docs quote the paper; the scan found too few quotations"
    bad = [f"{f}:{line}: “{q}”" for f, line, q in quotes if _squash(q) not in paper]
    assert not bad, "not in the paper verbatim:\n" + "\n".join(bad)


def test_unbalanced_quotation_marks_are_caught():
    """An opening mark without its closing one would hide the rest of a file from the check."""
    for f in _sources():
        text = f.read_text(encoding="utf-8", errors="replace")
        assert text.count("“") == text.count("”"), f
