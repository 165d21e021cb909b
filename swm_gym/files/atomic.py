"""Atomic writes: a file is either its old content or its new one, never torn.

Every artifact is written to a temporary file in the same folder, flushed, ``fsync``-ed and
renamed over the target (``os.replace``, atomic on POSIX), and the folder is ``fsync``-ed so
the rename survives a power cut. A kill at any point leaves the old file (or none) and at
most a ``.NAME.*.tmp`` file, which readers ignore. A full disk (``ENOSPC``, ``EDQUOT``)
raises :class:`DiskFullError` naming the file, after the temporary file is removed: the old
file stays as it was. A target that is a symlink is refused: a write never follows a link.
"""

from __future__ import annotations

import errno
import json
import os
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import IO, Any

__all__ = ["DiskFullError", "atomic_write", "fsync_dir", "save_figure", "write_json", "write_text"]

_FULL = {errno.ENOSPC, errno.EDQUOT, errno.EFBIG}


class DiskFullError(OSError):
    """No space left while writing a file; the file's previous content is kept."""


def fsync_dir(folder: Path) -> None:
    """Make a rename in ``folder`` durable (best effort where the OS cannot open folders)."""
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def atomic_write(path: str | Path, write: Callable[[IO[bytes]], Any]) -> Path:
    """Write ``path`` atomically: ``write(f)`` fills a binary file object (``f.write``,
    ``np.savez(f, ...)``, ``torch.save(obj, f)``, ``fig.savefig(f, format="png")``).

    Raises:
        ValueError: ``path`` is a symlink or a folder (nothing is written).
        DiskFullError: the disk filled up (the old file is kept, the temporary one removed).
    """
    path = Path(path)
    if path.is_symlink():
        raise ValueError(f"{path}: is a symlink; refusing to write through it")
    if path.is_dir():
        raise ValueError(f"{path}: is a folder, not a file")
    folder = path.parent
    folder.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=folder)
    try:
        with os.fdopen(fd, "wb") as f:
            write(f)
            f.flush()
            os.fsync(f.fileno())
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    except BaseException as e:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        if isinstance(e, OSError) and e.errno in _FULL:
            raise DiskFullError(
                e.errno,
                f"no space left on the device writing {path} (its previous content is kept)",
            ) from None
        raise
    fsync_dir(folder)
    return path


def write_text(path: str | Path, text: str) -> Path:
    """:func:`atomic_write` of UTF-8 text."""
    data = text.encode("utf-8")
    return atomic_write(path, lambda f: f.write(data))


def write_json(path: str | Path, obj: Any, indent: int | None = 1) -> Path:
    """:func:`atomic_write` of ``obj`` as JSON (a trailing newline). Values JSON cannot hold
    raise TypeError: nothing is silently turned into a string."""
    return write_text(path, json.dumps(obj, indent=indent, allow_nan=True) + "\n")


def save_figure(fig: Any, path: str | Path, dpi: int = 110) -> Path:
    """:func:`atomic_write` of a matplotlib figure (the format from the suffix)."""
    fmt = Path(path).suffix.lstrip(".") or "png"
    return atomic_write(path, lambda f: fig.savefig(f, format=fmt, dpi=dpi))


def use_file_backend(matplotlib: Any) -> None:
    """Draw figures for files: matplotlib's Agg backend (no window on a desktop), unless a
    notebook's inline backend is active: switching that would stop the notebook's own
    figures from showing after a job (a training run, a benchmark) drew its plots."""
    if "inline" not in str(matplotlib.get_backend()).lower():
        matplotlib.use("Agg")
