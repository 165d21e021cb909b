"""Output folders (``--out``) that are ours, locked while a job writes, and free of links out.

:func:`claim_out_dir` is called by every command that writes a folder, before the long work:

- a path that is a file, or a folder that cannot be written, is an error (a write probe);
- a non-empty folder that swm-gym did not make (no ``.swm-gym`` marker) is refused unless
  ``overwrite``: a job never mixes its files with a user's (``train`` once appended to an
  unrelated ``progress.csv``);
- a symlink anywhere inside the folder is refused: nothing is written through a link
  (``evaluate`` once overwrote a file outside ``--out`` through one);
- with ``lock`` an exclusive ``flock`` on ``.swm-gym.lock`` is held until :meth:`OutDir.release`
  (or the process ends, however it ends: the OS drops the lock of a killed process); a second
  job on the same folder is refused with the holder's pid and command.
"""

from __future__ import annotations

import fcntl
import json
import os
import time
from pathlib import Path

__all__ = ["MARKER", "OutDir", "claim_out_dir"]

MARKER = ".swm-gym"
LOCK = ".swm-gym.lock"
_SCAN_LIMIT = 200_000  # entries looked at for links (a bigger folder is scanned that far)


class OutDir:
    """A claimed output folder: ``path``; holds the lock (if taken) until :meth:`release`."""

    def __init__(self, path: Path, fd: int | None):
        self.path = path
        self._fd = fd

    def release(self) -> None:
        if self._fd is not None:
            try:
                fcntl.flock(self._fd, fcntl.LOCK_UN)
            finally:
                os.close(self._fd)
                self._fd = None

    def __enter__(self) -> OutDir:
        return self

    def __exit__(self, *exc) -> None:
        self.release()

    def __del__(self) -> None:  # a forgotten release still frees the folder
        try:
            self.release()
        except Exception:
            pass


def _links_inside(p: Path) -> list[str]:
    links, seen = [], 0
    for root, dirs, files in os.walk(p, followlinks=False):
        for name in dirs + files:
            seen += 1
            full = Path(root) / name
            if full.is_symlink():
                links.append(f"{full} -> {os.readlink(full)}")
            if seen > _SCAN_LIMIT or len(links) >= 3:
                return links
    return links


def _take_lock(p: Path, command: str) -> int:
    lock = p / LOCK
    if lock.is_symlink():
        raise ValueError(f"--out: {lock} is a symlink; remove it")
    fd = os.open(lock, os.O_RDWR | os.O_CREAT | os.O_NOFOLLOW, 0o644)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        try:
            holder = json.loads(os.pread(fd, 4096, 0).decode() or "{}")
        except (ValueError, UnicodeDecodeError):
            holder = {}
        os.close(fd)
        who = f"pid {holder.get('pid', '?')}: {holder.get('command', 'another swm-gym job')}"
        raise ValueError(
            f"--out: {p} is in use by another swm-gym job ({who}); wait for it to finish or "
            "choose another --out"
        ) from None
    info = json.dumps({"pid": os.getpid(), "command": command, "since": time.time()})
    os.ftruncate(fd, 0)
    os.pwrite(fd, info.encode(), 0)
    return fd


def claim_out_dir(
    out: str | Path, command: str = "swm-gym", overwrite: bool = False, lock: bool = True
) -> OutDir:
    """Create (or reuse) the output folder ``out`` for ``command`` (see the module doc).

    Raises:
        ValueError: naming the problem (a file in the way, no permission, a foreign
            non-empty folder without ``overwrite``, a symlink inside, a folder in use).
    """
    p = Path(out)
    if p.exists() and not p.is_dir():
        raise ValueError(f"--out: {str(out)!r} is a file, not a folder")
    try:
        p.mkdir(parents=True, exist_ok=True)
        probe = p / ".swm_gym_write_probe"
        probe.unlink(missing_ok=True)
        fd = os.open(probe, os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_NOFOLLOW, 0o644)
        os.close(fd)
        probe.unlink()
    except OSError as e:
        raise ValueError(f"--out: cannot write into {str(out)!r}: {e.strerror or e}") from None
    links = _links_inside(p)
    if links:
        raise ValueError(
            f"--out: {p} holds symlinks ({'; '.join(links)}); swm-gym never writes through a "
            "link: remove them or choose another --out"
        )
    marker = p / MARKER
    foreign = [x.name for x in p.iterdir() if x.name not in (MARKER, LOCK)]
    if foreign and not marker.is_file() and not overwrite:
        shown = ", ".join(sorted(foreign)[:5]) + (", ..." if len(foreign) > 5 else "")
        raise ValueError(
            f"--out: {p} is not empty and was not written by swm-gym ({shown}); choose an empty "
            "or new folder, or pass --overwrite to write into it anyway"
        )
    lock_fd = _take_lock(p, command) if lock else None
    if not marker.is_file():
        from swm_gym.files.atomic import write_json

        write_json(marker, {"written_by": "swm-gym", "first_command": command})
    return OutDir(p, lock_fd)
