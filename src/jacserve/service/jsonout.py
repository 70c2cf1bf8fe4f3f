r"""Answer bodies as JSON bytes, by orjson: the document the standard library's encoding gives.

The service's answers were ``json.dumps(jsonable(body), allow_nan=False)``; for a batch of
results most of that time was :func:`jacserve.core.results.jsonable` walking every number in
Python and ``json.dumps`` writing them. :func:`encode` writes the same *document* (decoded, equal
value for value; floats in shortest round-trip form by both, so each decodes to the same double)
with orjson:

* **non-finite floats** are ``null``, as before: ``jsonable`` turns NaN and ±inf into ``None``
  (``null`` means infinite, e.g. a condition number at a singularity), and orjson writes a NaN or
  ±inf float (or float64 array element) as ``null``. No non-finite number reached
  ``allow_nan=False`` before either, so no answer turns from 200 into an error or back;
* **everything orjson does not write itself** (NumPy scalars and arrays, results, enums, any
  object with ``to_dict``) goes through ``jsonable``, as before; dataclasses too
  (``OPT_PASSTHROUGH_DATACLASS``: a result's JSON form is its ``to_dict()``, not its fields), and
  datetimes (``OPT_PASSTHROUGH_DATETIME``); only a ``uuid.UUID``, which no answer holds, would be
  written by orjson where the standard library refused it;
* **anything orjson refuses** (non-string keys, integers past 64 bits, a string with lone
  surrogates, nesting past its limit) is encoded by the standard library as before, so its answer
  (and its error, if any) is exactly what it was.

:class:`ArrayDocument` marks a body whose NumPy arrays are all float64 (the batched Jacobian
documents of :mod:`jacserve.usecases.jacobian_batch`): orjson writes those arrays directly
(``OPT_SERIALIZE_NUMPY``), the numbers ``tolist()`` gives. Other bodies keep NumPy out of orjson's
hands, since it would write a float32 array in float32's shortest form where ``tolist()`` widens
each element to the double it is.

The bytes differ from the standard library's: no spaces, and text other than ASCII as UTF-8
rather than ``\u`` escapes (the content type stays ``application/json``, whose encoding is UTF-8).

:func:`decode` is the way in: orjson's parse, with the standard library's where orjson refuses
a text that ``json.loads`` takes (``NaN`` and ``Infinity`` literals, lone surrogates, UTF-16) or
reads it otherwise (an integer past 64 bits orjson makes a float: any integer of 19 digits or
more goes to the standard library), so it accepts and refuses exactly what ``json.loads`` does, with
the same values.
"""

from __future__ import annotations

import json

import numpy as np
import orjson

from ..core.results import jsonable

__all__ = ["ArrayDocument", "Encoded", "decode", "encode", "encode_columns", "encode_stdlib"]

# Dataclasses and datetimes to _default (jsonable), as the standard library would have them.
_OPTIONS = orjson.OPT_PASSTHROUGH_DATACLASS | orjson.OPT_PASSTHROUGH_DATETIME
_ARRAY_OPTIONS = _OPTIONS | orjson.OPT_SERIALIZE_NUMPY


#: Every digit as ``d`` (a C-speed pass), to find runs of 19 digits or more with ``bytes.find``.
_DIGITS = bytes.maketrans(b"0123456789", b"dddddddddd")
#: 19 digits: the start of an integer orjson would read as a float (18 digits always fit in 64
#: bits), or a fraction's or an exponent's digits (``0.0012345678901234567``).
_RUN = b"d" * 19


def _long_integer(raw: bytes) -> bool:
    """Whether JSON text ``raw`` may hold an integer of 19 digits or more (in a string too)."""
    marked = raw.translate(_DIGITS)
    i = marked.find(_RUN)
    while i >= 0:
        before = raw[i - 1 : i]
        if before == b"-":  # a sign: an integer's, unless an exponent's
            if raw[i - 2 : i - 1] not in (b"e", b"E"):
                return True
        elif before not in (b".", b"e", b"E", b"+"):
            return True
        end = i + len(_RUN)
        while marked[end : end + 1] == b"d":  # the rest of this run
            end += 1
        i = marked.find(_RUN, end)
    return False


class ArrayDocument(dict):
    """A JSON body (a dict) whose NumPy arrays are all float64, C-contiguous: written directly."""


class Encoded:
    """A body encoded already (``data``, JSON bytes): :func:`encode` gives ``data`` as it is."""

    __slots__ = ("data",)

    def __init__(self, data: bytes) -> None:
        self.data = data


def _default(value):
    """What orjson cannot write itself, as :func:`jsonable` makes it (a result: its ``to_dict()``)."""
    out = jsonable(value)
    if out is value:  # jsonable knows no better: let orjson say so (then the standard library does)
        raise TypeError(f"Type is not JSON serializable: {type(value).__name__}")
    return out


def encode_stdlib(body) -> bytes:
    """The standard library's encoding (the service's answers before :func:`encode`)."""
    return json.dumps(jsonable(body), allow_nan=False, separators=(",", ":")).encode()


def encode(body) -> bytes:
    """``body`` as JSON bytes: the document :func:`encode_stdlib` gives (see the module docstring).

    Raises:
        ValueError, TypeError: what the standard library raises for a body it cannot encode.
    """
    if type(body) is Encoded:
        return body.data
    try:
        return orjson.dumps(
            body, default=_default, option=_ARRAY_OPTIONS if isinstance(body, ArrayDocument) else _OPTIONS
        )
    except orjson.JSONEncodeError:  # a TypeError: refused, the standard library decides
        return encode_stdlib(body)


def decode(data: bytes | bytearray | memoryview | str):
    """The value of JSON text ``data``, as ``json.loads`` gives it (see the module docstring).

    Raises:
        ValueError, RecursionError: what ``json.loads`` raises for text it refuses.
    """
    if isinstance(data, str):
        raw = data.encode("utf-8", "surrogatepass")
    else:
        raw = data if isinstance(data, bytes) else bytes(data)
    if not _long_integer(raw):
        try:
            return orjson.loads(data)
        except orjson.JSONDecodeError:  # a ValueError: refused, the standard library decides
            pass
    return json.loads(bytes(data) if isinstance(data, memoryview) else data)


def encode_columns(key: str, template: dict, columns: dict) -> bytes:
    """``encode(ArrayDocument({key: documents}))``, the same bytes, for documents held by column.

    Every document has ``template``'s fields in its order, with the values of ``template`` but for
    the fields of ``columns``: document ``k``'s value of field ``f`` is ``columns[f][k]``, each
    column a float64 array ``(N, ...)`` (row ``k``: a document's array) or a list of ``N`` values.

    The constant fields are encoded once; each array column in one orjson call, cut into its rows
    at the separators orjson writes between them (``],[`` one level down: no number holds one); the
    pieces are joined once. Non-finite floats are ``null``, as orjson writes them in an array.

    Raises:
        ValueError, TypeError: a column that is not one of those, or of another length.
    """
    names = [name for name in template if name in columns]
    if len(names) != len(columns) or not names:
        raise ValueError("every column must be a field of the template")
    pieces = [_column(columns[name]) for name in names]
    N = len(pieces[0])
    if any(len(p) != N for p in pieces):
        raise ValueError("the columns differ in length")
    # The constant runs around the column values: run[0] {... "f0":<col 0> run[1] ... run[C] }.
    runs, run, opened = [], [], {}
    for i, (name, value) in enumerate(template.items()):
        field = (b"," if i else b"") + orjson.dumps(name) + b":"
        if name in columns:
            opened[name] = b"[" * (columns[name].ndim - 1) if isinstance(columns[name], np.ndarray) else b""
            runs.append(b"".join([*run, field, opened[name]]))
            run = [opened[name].replace(b"[", b"]")]
        else:
            run.append(field + _dumps(value))
    runs[0] = b"{" + runs[0]
    tail = b"".join(run) + b"}"
    stride = 2 * len(names) + 1
    flat: list = [None] * (N * stride)
    for c, column in enumerate(pieces):
        flat[2 * c :: stride] = [runs[c]] * N
        flat[2 * c + 1 :: stride] = column
    flat[stride - 1 :: stride] = [tail + b","] * N
    if N:
        flat[-1] = tail
    return b"".join([b"{" + orjson.dumps(key) + b":[", *flat, b"]}"])


def _dumps(value) -> bytes:
    """``value`` as :func:`encode` writes it inside an :class:`ArrayDocument`."""
    return orjson.dumps(value, default=_default, option=_ARRAY_OPTIONS)


def _column(column) -> list[bytes]:
    """Each row's JSON text of an array column (less its outer brackets), or each value's of a list."""
    if isinstance(column, np.ndarray):
        if column.dtype != np.float64 or column.ndim < 1:
            raise TypeError(f"an array column must be float64, not {column.dtype}")
        if column.shape[0] == 0:
            return []
        depth = column.ndim - 1
        text = orjson.dumps(np.ascontiguousarray(column), option=orjson.OPT_SERIALIZE_NUMPY)
        inner = text[depth + 1 : len(text) - depth - 1]
        return inner.split(b"]" * depth + b"," + b"[" * depth)
    if isinstance(column, list):
        return [b"[]" if type(v) is list and not v else _dumps(v) for v in column]
    raise TypeError(f"a column must be an array or a list, not {type(column).__name__}")
