"""Bounded readers: what a crafted, torn or absurd file holds is refused with one line.

- :func:`load_yaml` / :func:`parse_yaml`: ``yaml.SafeLoader`` (no object tags) that also
  refuses anchors and aliases (a 487-byte alias bomb expanded to 312 MB), explicit tags,
  duplicate keys (the last one silently won), nesting deeper than :data:`MAX_DEPTH` and
  texts over :data:`MAX_YAML_BYTES`.
- :func:`load_json`: at most ``max_bytes``, nesting at most :data:`MAX_DEPTH`.
- :func:`load_npz`: an ``.npz`` read without pickle whose every array's declared size is the
  size of the data actually stored (a 1e12-element header is refused before any allocation),
  within a total budget; empty, truncated and corrupt archives are errors naming the file.

Every error is a ``ValueError`` whose message starts with the file's name.
"""

from __future__ import annotations

import json
import math
import zipfile
import zlib
from pathlib import Path
from typing import Any

import numpy as np
import yaml

__all__ = ["MAX_DEPTH", "MAX_YAML_BYTES", "load_json", "load_npz", "load_yaml", "parse_yaml"]

MAX_DEPTH = 32  # nesting of mappings and lists (our files need 6)
MAX_YAML_BYTES = 1 << 20  # 1 MiB: a config, scenario, suite, sweep or preset is a few kB
MAX_JSON_BYTES = 256 << 20


class _Refused(yaml.YAMLError):
    pass


def _where(ev: Any) -> str:
    mark = getattr(ev, "start_mark", None)
    return f"line {mark.line + 1}: " if mark is not None else ""


class _StrictLoader(yaml.SafeLoader):
    """SafeLoader without anchors, aliases, tags or duplicate keys, and with a depth bound."""

    _depth = 0

    def compose_node(self, parent, index):
        ev = self.peek_event()
        if isinstance(ev, yaml.AliasEvent):
            raise _Refused(f"{_where(ev)}aliases (*{ev.anchor}) are not allowed")
        if getattr(ev, "anchor", None):
            raise _Refused(f"{_where(ev)}anchors (&{ev.anchor}) are not allowed")
        if getattr(ev, "tag", None) is not None:
            raise _Refused(f"{_where(ev)}tags ({ev.tag}) are not allowed")
        self._depth += 1
        if self._depth > MAX_DEPTH:
            raise _Refused(f"{_where(ev)}nested deeper than {MAX_DEPTH} levels")
        try:
            return super().compose_node(parent, index)
        finally:
            self._depth -= 1

    def construct_mapping(self, node, deep=False):
        seen: set[Any] = set()
        for key_node, _ in node.value:
            if key_node.tag == "tag:yaml.org,2002:merge":
                raise _Refused(f"{_where(key_node)}merge keys (<<) are not allowed")
            key = self.construct_object(key_node, deep=True)
            try:
                dup = key in seen
            except TypeError:
                raise _Refused(f"{_where(key_node)}a mapping key must be a scalar") from None
            if dup:
                raise _Refused(f"{_where(key_node)}duplicate key {key!r}")
            seen.add(key)
        return super().construct_mapping(node, deep=deep)


def parse_yaml(text: str, where: str) -> Any:
    """``text`` (from ``where``, named in errors) parsed by the strict loader."""
    if len(text.encode("utf-8", "surrogatepass")) > MAX_YAML_BYTES:
        raise ValueError(f"{where}: larger than {MAX_YAML_BYTES >> 20} MiB; not a config file")
    try:
        return yaml.load(text, Loader=_StrictLoader)
    except yaml.YAMLError as e:
        msg = " ".join(str(e).split())
        raise ValueError(f"{where}: not accepted as YAML: {msg}") from None


def load_yaml(path: str | Path) -> Any:
    """The YAML file ``path`` through :func:`parse_yaml` (a missing file is an error)."""
    p = Path(path)
    if not p.is_file():
        raise ValueError(f"{p}: no such file")
    if p.stat().st_size > MAX_YAML_BYTES:
        raise ValueError(f"{p}: larger than {MAX_YAML_BYTES >> 20} MiB; not a config file")
    try:
        text = p.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as e:
        raise ValueError(f"{p}: cannot read: {e}") from None
    return parse_yaml(text, str(p))


def _depth(obj: Any) -> int:
    deepest, stack = 0, [(obj, 1)]
    while stack:
        x, d = stack.pop()
        if isinstance(x, dict | list):
            deepest = max(deepest, d)
            if deepest > MAX_DEPTH:
                return deepest
            stack.extend((v, d + 1) for v in (x.values() if isinstance(x, dict) else x))
    return deepest


def load_json(path: str | Path, max_bytes: int = MAX_JSON_BYTES) -> Any:
    """The JSON file ``path``; ValueError naming the file for a missing, oversized,
    malformed or too deeply nested one."""
    p = Path(path)
    try:
        size = p.stat().st_size
        if size > max_bytes:
            raise ValueError(f"{p}: {size:,} bytes, more than the {max_bytes:,} allowed")
        text = p.read_bytes().decode("utf-8")
    except FileNotFoundError:
        raise ValueError(f"{p}: no such file") from None
    except (OSError, UnicodeDecodeError) as e:
        raise ValueError(f"{p}: cannot read: {e}") from None
    try:
        obj = json.loads(text)
    except RecursionError:
        raise ValueError(f"{p}: not valid JSON: nested too deeply") from None
    except ValueError as e:
        raise ValueError(f"{p}: not valid JSON (empty or torn?): {e}") from None
    if _depth(obj) > MAX_DEPTH:
        raise ValueError(f"{p}: not valid JSON here: nested deeper than {MAX_DEPTH} levels")
    return obj


def _header(f: Any) -> tuple[tuple[int, ...], np.dtype]:
    fmt = np.lib.format
    version = fmt.read_magic(f)
    if version == (1, 0):
        shape, _, dtype = fmt.read_array_header_1_0(f)
    elif version == (2, 0):
        shape, _, dtype = fmt.read_array_header_2_0(f)
    else:
        raise ValueError(f"npy format version {version} is not supported")
    return tuple(int(n) for n in shape), np.dtype(dtype)


def load_npz(path: str | Path, max_bytes: int = 1 << 30) -> dict[str, np.ndarray]:
    """Every array of the ``.npz`` ``path`` (no pickle), each checked before it is read.

    Raises:
        ValueError: starting with the file's name: empty, truncated or corrupt archive,
            object arrays, a declared size that the stored data does not match, more than
            ``max_bytes`` in all.
    """
    p = Path(path)
    if not p.is_file():
        raise ValueError(f"{p}: no such file")
    out: dict[str, np.ndarray] = {}
    total = 0
    try:
        with zipfile.ZipFile(p) as zf:
            for info in zf.infolist():
                name = info.filename
                if not name.endswith(".npy"):
                    raise ValueError(f"member {name!r} is not an array")
                with zf.open(info) as f:
                    shape, dtype = _header(f)
                    offset = f.tell()
                if dtype.hasobject:
                    raise ValueError(f"{name}: object arrays are not allowed")
                declared = math.prod(shape) * dtype.itemsize
                if declared != info.file_size - offset:
                    raise ValueError(
                        f"{name}: the header declares {shape} {dtype} ({declared:,} bytes) but "
                        f"{info.file_size - offset:,} bytes are stored"
                    )
                total += declared
                if total > max_bytes:
                    raise ValueError(f"more than {max_bytes:,} bytes of arrays")
                with zf.open(info) as f:
                    out[name[: -len(".npy")]] = np.lib.format.read_array(f, allow_pickle=False)
    except (zipfile.BadZipFile, zlib.error, EOFError, OSError, ValueError) as e:
        kind = "empty" if p.stat().st_size == 0 else "not a valid .npz (torn or corrupt?)"
        msg = str(e) if isinstance(e, ValueError) else f"{type(e).__name__}: {e}"
        raise ValueError(f"{p}: {kind}: {msg}") from None
    return out
