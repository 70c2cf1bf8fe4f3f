"""How a result shows itself: a labelled table as text (``print``), HTML (notebooks) or a DataFrame.

Every result in :mod:`jacserve.core.results` can describe itself as a :class:`Table` (a title, row
labels, column labels, cells, notes); this module renders a table three ways:

* :meth:`Table.text`: aligned plain text, what ``print(result)`` and IPython's pretty printer show;
* :meth:`Table.html`: an HTML table, what a notebook shows (``_repr_html_``);
* :meth:`Table.dataframe`: a pandas DataFrame (pandas is the optional extra ``jacserve[pandas]``).

Numbers show 6 significant digits; round-off below :data:`ROUND_OFF` (in the result's own SI units)
and ``-0`` show as 0, an infinite value as ``inf``. The DataFrame keeps the exact numbers.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .errors import MissingDependencyError

__all__ = ["ROUND_OFF", "Table", "cell"]

#: A value below this in magnitude is round-off and shows as 0 (the DataFrame keeps it).
ROUND_OFF = 1e-12


def cell(value: Any, digits: int = 6) -> str:
    """One cell as text: numbers to ``digits`` significant digits, round-off as 0, vectors in brackets."""
    if value is None:
        return "-"
    if isinstance(value, (bool, np.bool_)):
        return str(bool(value))
    if isinstance(value, (int, np.integer)):
        return str(int(value))
    if isinstance(value, (float, np.floating)):
        x = float(value)
        if not np.isfinite(x):
            return "nan" if np.isnan(x) else ("inf" if x > 0 else "-inf")
        return "0" if abs(x) < ROUND_OFF else f"{x:.{digits}g}"
    if isinstance(value, np.ndarray) or (
        isinstance(value, (list, tuple)) and value and not isinstance(value[0], str)
    ):
        flat = np.asarray(value, dtype=float).ravel()
        return "[" + ", ".join(cell(x, digits) for x in flat) + "]"
    if isinstance(value, (list, tuple)):
        return ",".join(map(str, value))
    return str(value)


@dataclass(frozen=True)
class Table:
    """A labelled table.

    Attributes:
        title: one line saying what the table is (with its conventions: form, frame, units).
        index: the row labels; ``index_name`` the header of their column.
        columns: the column labels.
        cells: one list per row, one value per column (numbers, strings, None).
        notes: lines printed under the table.
        scientific: columns shown in scientific notation (errors, residuals: tiny values stay visible).
    """

    title: str
    index: tuple[str, ...]
    columns: tuple[str, ...]
    cells: list[list[Any]]
    index_name: str = ""
    notes: tuple[str, ...] = field(default=())
    scientific: tuple[str, ...] = field(default=())

    def _cell(self, column: int, value: Any) -> str:
        """A cell as text; errors and residuals (``scientific`` columns) as ``1.11e-16``, never 0."""
        if self.columns[column] in self.scientific and isinstance(value, (float, np.floating)):
            return f"{float(value):.2e}"
        return cell(value)

    def text(self) -> str:
        """Aligned plain text: the title, the header, a rule, one line per row, the notes."""
        rows = [[self.index_name, *self.columns]] + [
            [str(i), *(self._cell(k, v) for k, v in enumerate(row))] for i, row in zip(self.index, self.cells)
        ]
        widths = [max(len(r[k]) for r in rows) for k in range(len(rows[0]))]
        lines = [self.title] if self.title else []
        for n, r in enumerate(rows):
            lines.append(
                "  ".join([r[0].ljust(widths[0]), *(c.rjust(w) for c, w in zip(r[1:], widths[1:]))]).rstrip()
            )
            if n == 0:
                lines.append("  ".join("-" * w for w in widths))
        return "\n".join(lines + list(self.notes))

    def html(self) -> str:
        """An HTML table with the title as its caption and the notes under it."""
        from html import escape as esc  # on use: a terminal's command never writes HTML

        head = "".join(f"<th>{esc(str(c))}</th>" for c in (self.index_name, *self.columns))
        body = "".join(
            f"<tr><th>{esc(str(i))}</th>"
            + "".join(f"<td>{esc(self._cell(k, v))}</td>" for k, v in enumerate(row))
            + "</tr>"
            for i, row in zip(self.index, self.cells)
        )
        notes = "".join(f"<p>{esc(n)}</p>" for n in self.notes)
        return (
            f'<table class="jacserve"><caption style="text-align:left">{esc(self.title)}</caption>'
            f"<thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>{notes}"
        )

    def dataframe(self):
        """A pandas DataFrame: index and columns labelled, the exact values."""
        try:
            import pandas as pd
        except ImportError:
            raise MissingDependencyError(
                "to_dataframe() needs pandas, which is not installed; pip install 'jacserve[pandas]'"
            ) from None
        frame = pd.DataFrame(self.cells, index=list(self.index), columns=list(self.columns))
        frame.index.name = self.index_name or None
        frame.attrs["title"] = self.title
        return frame
