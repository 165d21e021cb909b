"""The parameters' one validation helper: a ValueError that names the parameter."""

from __future__ import annotations

__all__ = ["require"]


def require(cond: bool, name: str, msg: str) -> None:
    """ValueError(f"{name}: {msg}") unless ``cond``."""
    if not cond:
        raise ValueError(f"{name}: {msg}")
