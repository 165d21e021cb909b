"""The training logs, ``progress.csv`` (SB3's logger) and ``evaluations.csv`` (the periodic
evaluation), written so that a kill leaves them readable and a resume leaves them as an
uninterrupted run would have.

A row is appended with one ``write`` and ``fsync``-ed; a row with new columns rewrites the file
atomically with the union of the columns (in the order they first appeared; SB3's own writer
orders them by a set, which differs between processes). On resume the logs are cut back to
the rows they had when the checkpoint was taken (:func:`cut_to`): the resumed run writes the
later rows again, identically, and the rows cut are kept in ``NAME.superseded_N.csv``.
"""

from __future__ import annotations

import csv
import io
import os
from pathlib import Path
from typing import Any

from swm_gym.files.atomic import write_text

__all__ = ["ProgressCSV", "append_row", "count_rows", "cut_to", "progress_csv", "read_rows"]


def read_rows(path: Path) -> list[dict]:
    """The complete rows of a CSV log (a torn last line, left by a kill, is dropped)."""
    if not path.is_file() or path.stat().st_size == 0:
        return []
    text = path.read_text()
    if not text.endswith("\n"):
        text = text[: text.rfind("\n") + 1]
    return list(csv.DictReader(io.StringIO(text, newline="")))


def count_rows(path: Path) -> int:
    return len(read_rows(path))


def _render(fields: list[str], rows: list[dict]) -> str:
    buf = io.StringIO(newline="")
    w = csv.DictWriter(buf, fieldnames=fields, lineterminator="\n")
    w.writeheader()
    w.writerows(rows)
    return buf.getvalue()


def _header(path: Path) -> list[str]:
    if not path.is_file() or path.stat().st_size == 0:
        return []
    with path.open(newline="") as f:
        return next(csv.reader(f), [])


def _append_line(path: Path, fields: list[str], row: dict) -> None:
    buf = io.StringIO(newline="")
    csv.DictWriter(buf, fieldnames=fields, lineterminator="\n").writerow(row)
    with path.open("a", newline="") as f:
        f.write(buf.getvalue())
        f.flush()
        os.fsync(f.fileno())


def append_row(path: Path, row: dict) -> None:
    """Append ``row`` (a row with new columns rewrites the file with the union of the
    columns, atomically: old rows keep their values, empty in the new columns)."""
    fields = _header(path)
    new = [k for k in row if k not in fields]
    if fields and not new:
        _append_line(path, fields, row)
        return
    write_text(path, _render(fields + new, [*read_rows(path), row]))


def cut_to(path: Path, n: int, tag: str) -> None:
    """Keep the header and the first ``n`` rows of ``path``; the rows after them are moved
    to ``NAME.superseded_TAG.csv`` (nothing is lost)."""
    rows = read_rows(path)
    torn = path.is_file() and path.stat().st_size and not path.read_text().endswith("\n")
    if len(rows) <= n and not torn:
        return
    fields = _header(path)
    if len(rows) > n:
        write_text(path.with_name(f"{path.stem}.superseded_{tag}.csv"), _render(fields, rows[n:]))
    write_text(path, _render(fields, rows[:n]))


class ProgressCSV:
    """SB3's CSV output format on :func:`append_row`: appends to an existing
    ``progress.csv`` instead of truncating it, and never tears it (made an SB3 ``KVWriter``
    by :func:`progress_csv`)."""

    def __init__(self, filename: str | Path):
        self.path = Path(filename)

    def write(self, key_values: dict[str, Any], key_excluded: dict, step: int = 0) -> None:
        row = {}
        for key, value in key_values.items():
            excluded = key_excluded.get(key)
            if excluded is not None and "csv" in excluded:
                continue
            if hasattr(value, "item"):
                value = value.item()
            row[key] = value
        append_row(self.path, row)

    def close(self) -> None:
        return None


def progress_csv(filename: str | Path) -> Any:
    """A :class:`ProgressCSV` that SB3's ``Logger`` accepts (a ``KVWriter``)."""
    from stable_baselines3.common.logger import KVWriter

    class Writer(ProgressCSV, KVWriter):
        pass

    return Writer(filename)
