"""What every result of jacserve is: a frozen dataclass of labelled values (:class:`Result`), and its JSON.

Each result type (:mod:`jacserve.core.results` names them all) is a frozen dataclass on
:class:`_Result`, exported as ``Result``: ``==`` by value, not hashable, a short ``repr``, the
labelled table of ``print``, ``to_dict()`` (the JSON of the CLI's ``--json`` and of the HTTP
service, through :func:`jsonable`) and ``warnings``. Array fields say their shape in their type:
:data:`Vector` (a list of numbers) or :data:`Matrix` (a list of lists); optional extras whose
metadata says :data:`OMIT_NONE` are left out of the JSON when unset.
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from typing import Annotated, Any

import numpy as np

from .display import Table
from .tables import table_of

__all__ = ["OMIT_NONE", "Matrix", "Result", "Shown", "Vector", "jsonable"]

#: A 1-D float array; JSON: a list of numbers (``null`` for an infinite entry).
Vector = Annotated[np.ndarray, "vector"]
#: A 2-D float array; JSON: a list of rows.
Matrix = Annotated[np.ndarray, "matrix"]
#: Field metadata: leave the field out of the JSON while it is ``None``.
OMIT_NONE = {"omit_none": True}


def jsonable(value: Any, nested: bool = False) -> Any:
    """Convert NumPy arrays and scalars, tuples and nested dataclasses into JSON-ready values.

    ``nested``: ``value`` is part of a result (a field of one), whose own parts show their
    ``warnings`` only when they have some; a result itself always shows them.
    """
    if isinstance(value, np.ndarray):
        return (
            jsonable(value.tolist())
            if value.dtype.kind == "f" and not np.all(np.isfinite(value))
            else value.tolist()
        )
    if isinstance(value, float) and not np.isfinite(value):
        return None  # JSON has no inf/nan: null means infinite (e.g. the condition number at a singularity)
    if isinstance(value, (np.floating, np.integer, np.bool_)):
        return jsonable(value.item())
    if isinstance(value, dict):
        return {k: jsonable(v, nested) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [jsonable(v, nested) for v in value]
    if isinstance(value, _Result) and nested:  # a part of a result: its warnings only when it has some
        out = value.to_dict()
        if not out.get("warnings"):
            out.pop("warnings", None)
        return out
    if hasattr(value, "to_dict"):
        return value.to_dict()
    if hasattr(value, "value") and hasattr(type(value), "__members__"):  # an Enum
        return value.value
    return value


class Shown:
    """How a result shows itself (:mod:`jacserve.core.tables`): ``print``, IPython, notebooks, pandas."""

    def as_table(self) -> Table:
        """The result as a labelled table: title with its conventions, row and column labels."""
        return table_of(self)

    def __str__(self) -> str:
        """The labelled table as text (``print(robot.jacobian(q))``)."""
        return self.as_table().text()

    def _repr_pretty_(self, p, cycle: bool) -> None:
        """IPython's pretty printer: the labelled table."""
        p.text(f"{type(self).__name__}(...)" if cycle else str(self))

    def _repr_html_(self) -> str:
        """A notebook's rich display: the labelled table as HTML."""
        return self.as_table().html()

    def to_dataframe(self):
        """The labelled table as a pandas DataFrame (needs the extra ``jacserve[pandas]``)."""
        return self.as_table().dataframe()


class _Warnings:
    """The ``warnings`` field of every result: a tuple of lines, or, until first read, their recipe.

    A result may hold, in place of the tuple, a callable that computes the lines from the result
    itself (``recipe(result) -> lines``): the single Jacobian calls leave their warnings so
    (:mod:`jacserve.kinematics.single`), to keep the cost out of a call whose warnings are rarely
    read. The first read computes them and keeps the tuple; :meth:`_Result.to_dict`, ``==``,
    ``repr``, pickling and :func:`dataclasses.replace` all read the field, so they see the lines.
    """

    def __get__(self, result, owner=None):
        if result is None:  # the class's attribute: the field's default (none)
            return ()
        values = result.__dict__
        lines = values.get("warnings", ())
        if type(lines) is not tuple:  # a recipe: computed once, kept
            lines = values["warnings"] = tuple(lines(result))
        return lines

    def __set__(self, result, lines) -> None:
        result.__dict__["warnings"] = lines  # only the dataclass __init__ gets here: results are frozen


def _same(a: Any, b: Any) -> bool:
    """Value equality of two field values (see :meth:`_Result.__eq__`)."""
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        if not (isinstance(a, np.ndarray) and isinstance(b, np.ndarray)) or a.shape != b.shape:
            return False
        nan_aware = a.dtype.kind in "fc" and b.dtype.kind in "fc"
        return bool(np.array_equal(a, b, equal_nan=nan_aware))
    if isinstance(a, (tuple, list)) and isinstance(b, (tuple, list)):
        return type(a) is type(b) and len(a) == len(b) and all(map(_same, a, b))
    if isinstance(a, dict) and isinstance(b, dict):
        return a.keys() == b.keys() and all(_same(a[k], b[k]) for k in a)
    if isinstance(a, float) and isinstance(b, float) and a != a and b != b:
        return True  # NaN equals NaN here, as in the arrays
    return bool(a == b)


def _shape(array: np.ndarray) -> str:
    return "×".join(str(size) for size in array.shape) or "scalar"


def _labels(names: tuple) -> str:
    """Row or joint labels, short: ``vx,vy`` or ``vx..wz``."""
    return ",".join(names) if len(names) <= 3 else f"{names[0]}..{names[-1]}"


def _summary(name: str, value: Any) -> str | None:
    """One field of :meth:`_Result.__repr__`: an array shape, a short string, labels, a scalar (or None)."""
    if isinstance(value, np.ndarray):
        return f"{name} {_shape(value)}"
    if isinstance(value, str):
        return f"{name} {value!r}" if len(value) <= 40 else None
    if isinstance(value, tuple) and value and all(isinstance(v, str) and len(v) <= 40 for v in value):
        return f"{name} {_labels(value)}"  # labels (rows, joints), not sentences (notes)
    if isinstance(value, (bool, np.bool_)):
        return f"{name} {bool(value)}"
    if isinstance(value, (int, float, np.integer, np.floating)):  # the scalars that matter most
        return (
            f"{name} {float(value):.6g}"
            if isinstance(value, (float, np.floating))
            else f"{name} {int(value)}"
        )
    return None


@dataclass(frozen=True, kw_only=True, eq=False, repr=False)
class _Result(Shown):
    """The base of every result: the fields below come after each result's own, by keyword only.

    Results are values: ``==`` compares the type and every field by value (arrays by shape and
    element by element, exactly; NaN equals NaN at the same place, so that a result equals its
    copy and its pickled round trip; nested results and tuples recursively). They hold arrays, so
    they are not hashable: ``hash(result)`` raises ``TypeError``, as for a list. ``repr`` is a short
    summary (the type, each array's shape, the short fields and the scalars); ``print`` shows the
    labelled table.
    Every result pickles and copies by its fields (its warnings computed first).

    Attributes:
        warnings: one-line warnings about the result (q outside the joint limits, near a
            singularity, damping applied, …); empty when there is none. In the JSON of a top-level
            result always; in a nested part only when it has some. (See :class:`_Warnings`.)
    """

    warnings: tuple[str, ...] = _Warnings()  # type: ignore[assignment]

    def __init_subclass__(cls, **kwargs: Any) -> None:
        """Every result type compares, hashes and shows itself as :class:`_Result` does.

        Set before the ``@dataclass`` decorator runs, which then leaves them alone (it writes its
        own ``__eq__``, ``__hash__`` and ``__repr__`` only where the class has none). The result types
        here are declared ``@dataclass(frozen=True, eq=False, repr=False)``: the decorator would compile
        an ``__eq__`` and a ``__repr__`` only to discard them, a third of its work at import.
        """
        super().__init_subclass__(**kwargs)
        for name in ("__eq__", "__hash__", "__repr__"):
            if name not in cls.__dict__:
                setattr(cls, name, getattr(_Result, name))

    def __eq__(self, other: object) -> bool:
        """Same type and every field equal by value (see the class docstring)."""
        if type(other) is not type(self):
            return NotImplemented
        return all(_same(getattr(self, f.name), getattr(other, f.name)) for f in fields(self))

    def __hash__(self) -> int:
        """Results are not hashable (they hold arrays): ``TypeError``."""
        raise TypeError(f"unhashable type: {type(self).__name__!r} (a result holds arrays)")

    def __repr__(self) -> str:
        """A short summary: the type, each array's shape, the short strings and labels, the warnings.

        E.g. ``JacobianResult(matrix 6×6, rows vx..wz, joints shoulder_pan_joint..wrist_3_joint, form
        'conventional', frame 'tool0', …)``; ``print`` gives the numbers in a labelled table.
        """
        parts = [
            part
            for f in fields(self)
            if f.name != "warnings" and (part := _summary(f.name, getattr(self, f.name))) is not None
        ]
        count = len(self.warnings)
        if count:
            parts.append(f"{count} warning{'s' if count > 1 else ''}")
        return f"{type(self).__name__}({', '.join(parts)})"

    def __getstate__(self) -> dict[str, Any]:
        """The fields by name, warnings computed (what pickle and :mod:`copy` keep)."""
        return {f.name: getattr(self, f.name) for f in fields(self)}

    def to_dict(self) -> dict[str, Any]:
        """The JSON-ready form: field name -> value, arrays as nested lists (``warnings`` last)."""
        out = {}
        for f in fields(self):  # type: ignore[arg-type]
            if f.name == "warnings":
                continue
            value = getattr(self, f.name)
            if value is None and f.metadata.get("omit_none"):
                continue
            out[f.name] = jsonable(value, nested=True)
        out["warnings"] = list(self.warnings)
        return out

    def with_warnings(self, *lines: str):
        """A copy with ``lines`` added to its warnings (each once, in order)."""
        merged = tuple(dict.fromkeys((*self.warnings, *(line for line in lines if line))))
        return self if merged == self.warnings else self.with_(warnings=merged)

    def __getitem__(self, name: str) -> Any:
        """Field access by name (``result["kind"]``), as for the JSON dicts these results replaced."""
        if name not in self.__dataclass_fields__:  # type: ignore[attr-defined]
            raise KeyError(name)
        return getattr(self, name)

    def with_(self, **changes: Any):
        """A copy with some fields replaced (the result itself stays frozen)."""
        values = {f.name: getattr(self, f.name) for f in fields(self)}  # type: ignore[arg-type]
        values.update(changes)
        return type(self)(**values)


#: The base class of every result, for analyses declared outside jacserve (``warnings``, ``to_dict``,
#: the labelled table); a subclass is a frozen dataclass like the ones of :mod:`jacserve.core.results`.
Result = _Result
