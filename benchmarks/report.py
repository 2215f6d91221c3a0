"""The table every benchmark script prints: one row a figure, its target and PASS/MISS."""

from __future__ import annotations

from collections.abc import Callable
from typing import NamedTuple


class Row(NamedTuple):
    name: str
    value: float
    unit: str
    target: str  # "" when the row has no target
    status: str  # "PASS", "MISS" or "" (no target)


def format_table(rows: list[Row], value: Callable[[Row], str]) -> str:
    """The rows as aligned text under a header; `value` formats each row's number."""
    header = Row("benchmark (median)", 0.0, "unit", "target", "status")
    width = max(len(r.name) for r in [header, *rows])
    lines = [f"{header.name:<{width}}  {'value':>10}  {header.unit:<8}  {header.target:<9}  {header.status}"]
    lines.append("-" * len(lines[0]))
    for r in rows:
        lines.append(f"{r.name:<{width}}  {value(r):>10}  {r.unit:<8}  {r.target:<9}  {r.status}".rstrip())
    return "\n".join(lines)
