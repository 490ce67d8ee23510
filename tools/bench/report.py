"""Text tables for ``canrig bench``."""

from __future__ import annotations

from collections.abc import Sequence

__all__ = ["grid"]


def grid(title: str, head: Sequence[str], body: Sequence[Sequence[str]], foot: str = "", left: int = 2) -> str:
    """A titled text table: the first *left* columns left-aligned, the rest right-aligned."""
    rows = [tuple(head), *(tuple(r) for r in body)]
    widths = [max(len(row[i]) for row in rows) for i in range(len(head))]
    lines = [title]
    for row in rows:
        lines.append(
            "  ".join(c.ljust(w) if i < left else c.rjust(w) for i, (c, w) in enumerate(zip(row, widths))).rstrip()
        )
    if foot:
        lines.append(foot)
    return "\n".join(lines)
