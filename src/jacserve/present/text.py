"""Plain-text rendering for the terminal: aligned, labelled tables. Used by the CLI only."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

__all__ = ["fmt", "kv", "matrix_table", "table", "vector"]


def fmt(x: float, digits: int = 6) -> str:
    """A number with ``digits`` significant digits; tiny round-off shown as 0."""
    x = float(x)
    if abs(x) < 1e-12:
        x = 0.0
    return f"{x:.{digits}g}"


def vector(v: Sequence[float], digits: int = 6) -> str:
    """``(a, b, c)`` with :func:`fmt` entries."""
    return "(" + ", ".join(fmt(x, digits) for x in v) + ")"


def table(headers: Sequence[str], rows: Sequence[Sequence[str]], align_right: bool = True) -> str:
    """An aligned table: the first column left-aligned, the others right-aligned."""
    cells = [list(map(str, headers))] + [list(map(str, r)) for r in rows]
    widths = [max(len(r[i]) for r in cells) for i in range(len(headers))]
    lines = []
    for k, r in enumerate(cells):
        parts = [r[0].ljust(widths[0])]
        for i in range(1, len(r)):
            parts.append(r[i].rjust(widths[i]) if align_right else r[i].ljust(widths[i]))
        lines.append("  ".join(parts).rstrip())
        if k == 0:
            lines.append("  ".join("-" * w for w in widths))
    return "\n".join(lines)


def matrix_table(M: np.ndarray, row_labels: Sequence[str], col_labels: Sequence[str], digits: int = 6) -> str:
    """A matrix with labelled rows and columns."""
    M = np.atleast_2d(np.asarray(M, dtype=float))
    rows = [[row_labels[i], *(fmt(x, digits) for x in M[i])] for i in range(M.shape[0])]
    return table(["", *col_labels], rows)


def kv(pairs: Sequence[tuple[str, object]]) -> str:
    """``key: value`` lines with aligned colons."""
    width = max(len(k) for k, _ in pairs)
    return "\n".join(f"{k.ljust(width)} : {v}" for k, v in pairs)
