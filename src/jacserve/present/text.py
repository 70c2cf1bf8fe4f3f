"""Plain-text rendering for the terminal: aligned, labelled tables. Used by the CLI only.

Display policy (numbers only; the JSON always carries the full values):

* round-off is not shown: a number below :data:`DISPLAY_ATOL` in magnitude, or below
  :data:`DISPLAY_RTOL` times the largest finite magnitude of its vector, matrix or table column,
  prints as ``0`` (so a Jacobian entry of 4.9e-12 beside entries of 0.3 reads 0); ``-0`` never
  prints;
* an infinite value prints as ``inf`` (e.g. the condition number at a singularity);
* tables fit :data:`WIDTH` columns: a wider table is cut into column blocks, each repeating the
  first (label) column, unless ``wide`` is asked (the CLI's ``--wide``).
"""

from __future__ import annotations

import textwrap
from collections.abc import Sequence

import numpy as np

__all__ = [
    "DISPLAY_ATOL",
    "DISPLAY_RTOL",
    "WIDE",
    "WIDTH",
    "condition",
    "fit",
    "fmt",
    "kv",
    "matrix_table",
    "prose",
    "table",
    "vector",
]

#: Below this magnitude a displayed number is round-off: shown as 0 (units of the number).
DISPLAY_ATOL = 1e-12
#: Below this fraction of the largest magnitude of its vector, matrix or table column: shown as 0.
DISPLAY_RTOL = 1e-9
#: The terminal width tables fit in [characters], unless ``wide``.
WIDTH = 100
#: Whether tables may run wider than :data:`WIDTH` (the CLI's ``--wide`` sets it for one command).
WIDE = False


def _scale(values) -> float:
    """The largest finite magnitude among ``values`` (0 when none)."""
    a = np.abs(np.asarray(values, dtype=float).ravel())
    a = a[np.isfinite(a)]
    return float(a.max()) if a.size else 0.0


def fmt(x: float, digits: int = 6, scale: float = 0.0) -> str:
    """A number with ``digits`` significant digits; round-off (module docstring) shown as 0."""
    x = float(x)
    if abs(x) < max(DISPLAY_ATOL, DISPLAY_RTOL * scale):
        x = 0.0  # also turns -0.0 into 0
    return f"{x:.{digits}g}"


def condition(x: float | None, digits: int = 6) -> str:
    """A condition number as text: ``inf (singular)`` where J is rank deficient.

    The results hold ``inf`` there (``null`` in their JSON, which has no infinity).
    """
    return "inf (singular)" if x is None or x == float("inf") else fmt(x, digits)


def vector(v: Sequence[float], digits: int = 6) -> str:
    """``(a, b, c)`` with :func:`fmt` entries, round-off judged against the vector's largest entry."""
    scale = _scale(v) if len(v) else 0.0
    return "(" + ", ".join(fmt(x, digits, scale) for x in v) + ")"


def _number(cell: str) -> float | None:
    try:
        value = float(cell)
    except ValueError:
        return None
    return value if np.isfinite(value) else None


def _zero_round_off(cells: list[list[str]]) -> None:
    """Numeric cells far below their column's largest magnitude become ``0`` (in place)."""
    for i in range(1, len(cells[0])):
        numbers = [(r, _number(r[i])) for r in cells[1:] if i < len(r)]
        scale = max((abs(v) for _, v in numbers if v is not None), default=0.0)
        for r, v in numbers:
            if v is not None and (v == 0.0 or abs(v) < DISPLAY_RTOL * scale):
                r[i] = "0"


def table(
    headers: Sequence[str],
    rows: Sequence[Sequence[str]],
    align_right: bool = True,
    wide: bool | None = None,
    width: int = WIDTH,
    round_off: bool = False,
) -> str:
    """An aligned table: the first column left-aligned, the others right-aligned (or all left).

    Tables wider than ``width`` are cut into blocks of columns, each led by the first column,
    unless ``wide`` (default: :data:`WIDE`, which the CLI's ``--wide`` sets). With ``round_off``
    (for columns of one quantity in one unit), numeric cells below :data:`DISPLAY_RTOL` times
    their column's largest magnitude show as ``0``.
    """
    cells = [list(map(str, headers))] + [list(map(str, r)) for r in rows]
    wide = WIDE if wide is None else wide
    if round_off:
        _zero_round_off(cells)
    widths = [max(len(r[i]) for r in cells) for i in range(len(headers))]
    blocks = [list(range(1, len(headers)))]
    if not wide and sum(widths) + 2 * (len(widths) - 1) > width and len(headers) > 2:
        blocks, used = [[]], widths[0]
        for i in range(1, len(headers)):
            if blocks[-1] and used + 2 + widths[i] > width:
                blocks.append([])
                used = widths[0]
            blocks[-1].append(i)
            used += 2 + widths[i]
    return "\n\n".join(_block(cells, widths, [0, *b], align_right, None if wide else width) for b in blocks)


def _block(cells, widths, columns, align_right: bool, width: int | None) -> str:
    """The lines of ``columns`` of a table; past ``width``, the widest column's cells wrap."""
    cells = [[r[i] for i in columns] for r in cells]
    widths = [widths[i] for i in columns]
    wrap = None
    excess = sum(widths) + 2 * (len(widths) - 1) - (width or 0)
    if width is not None and excess > 0 and len(widths) > 1:
        wrap = max(range(1, len(widths)), key=lambda i: widths[i])
        widths[wrap] = max(12, widths[wrap] - excess)
    lines = []
    for k, r in enumerate(cells):
        pieces = [[c] for c in r]
        if wrap is not None and k > 0:
            pieces[wrap] = textwrap.wrap(r[wrap], widths[wrap], break_on_hyphens=False) or [""]
        for line in range(max(len(p) for p in pieces)):
            row = [p[line] if line < len(p) else "" for p in pieces]
            parts = [row[0].ljust(widths[0])]
            for i in range(1, len(row)):
                parts.append(row[i].rjust(widths[i]) if align_right else row[i].ljust(widths[i]))
            lines.append("  ".join(parts).rstrip())
        if k == 0:
            lines.append("  ".join("-" * w for w in widths))
    return "\n".join(lines)


def fit(text: str, width: int = WIDTH) -> str:
    """Every line of ``text`` within ``width`` columns (:func:`prose`), unless :data:`WIDE`."""
    if WIDE:
        return text
    return "\n".join(prose(line, width) if len(line) > width else line for line in text.split("\n"))


def matrix_table(M: np.ndarray, row_labels: Sequence[str], col_labels: Sequence[str], digits: int = 6) -> str:
    """A matrix with labelled rows and columns."""
    M = np.atleast_2d(np.asarray(M, dtype=float))
    scale = _scale(M) if M.size else 0.0  # round-off judged against the whole matrix
    rows = [[row_labels[i], *(fmt(x, digits, scale) for x in M[i])] for i in range(M.shape[0])]
    return table(["", *col_labels], rows, round_off=True)


def kv(pairs: Sequence[tuple[str, object]]) -> str:
    """``key: value`` lines with aligned colons."""
    width = max(len(k) for k, _ in pairs)
    return "\n".join(f"{k.ljust(width)} : {v}" for k, v in pairs)


def prose(line: str, width: int = WIDTH) -> str:
    """A sentence wrapped to ``width`` columns (continuation lines indented by two)."""
    if WIDE or len(line) <= width:
        return line
    return textwrap.fill(line, width=width, subsequent_indent="  ", break_on_hyphens=False)
