"""Unique display names: entity-path-safe, and a numeric suffix for each repeat."""

from __future__ import annotations

import re
from typing import Sequence

UNSAFE = re.compile(r"[^A-Za-z0-9_.-]+")


def safe_name(name: str) -> str:
    return UNSAFE.sub("_", name).strip("_") or "unnamed"


def unique_names(names: Sequence[str]) -> list[str]:
    """`names` made safe; the second "roar" becomes "roar_2", the third "roar_3"."""
    seen: dict[str, int] = {}
    unique = []
    for name in map(safe_name, names):
        seen[name] = seen.get(name, 0) + 1
        candidate = name if seen[name] == 1 else f"{name}_{seen[name]}"
        while candidate in unique:
            seen[name] += 1
            candidate = f"{name}_{seen[name]}"
        unique.append(candidate)
    return unique
