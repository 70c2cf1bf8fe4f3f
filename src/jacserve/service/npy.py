"""Binary batches: ``.npy`` arrays in and out of ``POST /v1/models/{id}/jacobians``.

The JSON batch endpoints spend most of their time formatting and parsing decimal text; for large
sweeps the service also takes the configurations as one NumPy ``.npy`` array (``application/x-npy``)
and answers the Jacobians as another. The format (NumPy's ``.npy`` version 1.0-3.0): the magic
byte ``0x93`` then ``NUMPY``, a version, a header length, a Python-literal header ``{'descr', 'fortran_order',
'shape'}``, then the raw C-order data.

Server side, :func:`parse_request` checks the array *before* anything runs: ``descr`` must be
little-endian float64 (``<f8``), C order, two dimensions ``(N, n)`` with ``n`` the model's joint
variables and ``1 <= N <= max_rows``, and exactly ``N * n * 8`` data bytes (a truncated or padded
body is refused). The header is read with :func:`ast.literal_eval` (literals only, never code),
bounded to :data:`MAX_HEADER_BYTES`. Worker side, :func:`compute` runs the batched Jacobians
(``Robot.jacobians``, the compiled fast path) on the array as it arrived (no copy) and answers
the ``(N, m, n)`` array's ``.npy`` bytes plus the labels echoed in the response headers.
A configuration holding NaN or infinity is refused (422, naming its row).

Second order (:data:`QUANTITIES`): with ``quantity=jacobian_dot`` the body is ``(N, 2n)``, each row
a configuration and its joint rates ``[q | qdot]`` [rad or m | rad/s or m/s], and the answer the
``(N, m, n)`` ``J̇`` of the form (``Robot.jacobians_dot``); with ``quantity=acceleration`` it is
``(N, 3n)``, ``[q | qdot | qddot]`` (joint accelerations in rad/s² or m/s²), and the answer the
``(N, m)`` ``[a; α]`` [m/s², rad/s²] (``Robot.accelerations``, conventional, rows ``ax … alphaz``).
Both take a ``point`` (x, y, z [m] in the frame's coordinates). ``quantity=jacobian``, the default,
is the first-order endpoint as it always was: an existing client sends and gets what it did.

The labels travel in ``X-Jacserve-*`` response headers (:func:`label_headers`), each value
percent-encoded UTF-8 (RFC 3986, :func:`header_value`): a header line holds visible ASCII only, so a
legal non-ASCII frame name (``gelenk_ü``) goes out as ``gelenk_%C3%BC`` and any name, however
odd, can never break the answer's head. A name of visible ASCII without ``%`` reads as it is;
``urllib.parse.unquote`` recovers every name exactly.
"""

from __future__ import annotations

import ast
import re
import struct
from urllib.parse import quote

__all__ = [
    "LABELS",
    "MAGIC",
    "MAX_HEADER_BYTES",
    "QUANTITIES",
    "NpyError",
    "compute",
    "header_value",
    "label_headers",
    "npy_header",
    "parse_request",
]

MAGIC = b"\x93NUMPY"
#: Longest ``.npy`` header accepted [bytes] (NumPy writes 128 for a 2-D float64 array).
MAX_HEADER_BYTES = 4096
_FLOAT64_LE = "<f8"
#: The labels :func:`compute` answers, in the order of their ``X-Jacserve-*`` headers.
LABELS = ("form", "frame", "rows", "expressed_in", "reference_point", "shape", "quantity")
#: What the endpoint computes, and the blocks of ``n`` columns each request row holds for it.
QUANTITIES = {"jacobian": ("q",), "jacobian_dot": ("q", "qdot"), "acceleration": ("q", "qdot", "qddot")}
#: Characters a header value keeps as they are: visible ASCII and the space, but not ``%``.
_HEADER_SAFE = "".join(chr(c) for c in range(0x20, 0x7F) if chr(c) != "%")
_EDGE_SPACES = re.compile(r"^ +| +$")


class NpyError(ValueError):
    """A request array that is not what the endpoint takes; the message says what is valid."""


def npy_header(shape: tuple[int, ...], descr: str = _FLOAT64_LE) -> bytes:
    """A version 1.0 ``.npy`` header for a C-order array of ``shape`` (padded to 64 bytes)."""
    text = f"{{'descr': '{descr}', 'fortran_order': False, 'shape': {tuple(shape)!r}, }}"
    pad = 64 - (len(MAGIC) + 4 + len(text) + 1) % 64
    text = text + " " * (pad % 64) + "\n"
    return MAGIC + b"\x01\x00" + struct.pack("<H", len(text)) + text.encode("latin-1")


def header_value(text: str) -> str:
    """``text`` as a header value: percent-encoded UTF-8 of everything but visible ASCII and ``%``.

    Controls (CR, LF), non-ASCII characters and ``%`` itself become ``%XX`` escapes, and so do
    spaces at either end (a parser would drop them); ``urllib.parse.unquote`` undoes it. A
    lone surrogate (not encodable as UTF-8) is written as ``?`` rather than failing the answer.
    """
    encoded = quote(text, safe=_HEADER_SAFE, errors="replace")
    return _EDGE_SPACES.sub(lambda m: "%20" * len(m.group()), encoded)


def label_headers(labels: dict) -> dict[str, str]:
    """The ``X-Jacserve-*`` response headers of a worker's labels (:func:`compute`), values encoded.

    ``frame`` becomes ``X-Jacserve-Frame``, ``expressed_in`` ``X-Jacserve-Expressed-In``, and so on.
    """
    return {
        f"X-Jacserve-{key.replace('_', '-').title()}": header_value(str(labels[key]))
        for key in LABELS
        if key in labels
    }


def parse_request(body: bytes, n: int, max_rows: int, quantity: str = "jacobian") -> tuple[int, int]:
    """Check a request body and return ``(N, data_offset)``.

    Args:
        body: the raw body.
        n: the model's joint variables.
        max_rows: most configurations.
        quantity: a key of :data:`QUANTITIES`: each row holds that many blocks of ``n`` values.

    Raises:
        NpyError: not a ``.npy`` array of ``(N, n)`` little-endian float64 in C order, ``N`` out of
            range, or the data not exactly ``N * n * 8`` bytes.
    """
    if len(body) < 10 or not body.startswith(MAGIC):
        raise NpyError("the body is not a .npy array (numpy.save's format)")
    major = body[6]
    if major == 1:
        size, start = struct.unpack("<H", body[8:10])[0], 10
    elif major in (2, 3):
        if len(body) < 12:
            raise NpyError("the .npy header is truncated")
        size, start = struct.unpack("<I", body[8:12])[0], 12
    else:
        raise NpyError(f".npy format version {major} is not known; versions 1.0-3.0 are")
    if size > MAX_HEADER_BYTES or start + size > len(body):
        raise NpyError(f"the .npy header is truncated or longer than {MAX_HEADER_BYTES} bytes")
    try:
        header = ast.literal_eval(body[start : start + size].decode("latin-1"))
    except (ValueError, SyntaxError, MemoryError, RecursionError):
        raise NpyError("the .npy header is not a valid header dictionary") from None
    if not isinstance(header, dict) or not {"descr", "fortran_order", "shape"} <= set(header):
        raise NpyError("the .npy header lacks descr, fortran_order or shape")
    descr, fortran, shape = header["descr"], header["fortran_order"], header["shape"]
    if descr != _FLOAT64_LE:
        raise NpyError(f"the array's dtype is {descr!r}; send little-endian float64 ('<f8', numpy.float64)")
    if fortran:
        raise NpyError("the array is in Fortran order; send a C-order array (numpy.ascontiguousarray)")
    if not (isinstance(shape, tuple) and len(shape) == 2 and all(isinstance(d, int) for d in shape)):
        raise NpyError(f"the array's shape is {shape!r}; send a 2-D array (N, {n}) of configurations")
    rows, cols = shape
    blocks = QUANTITIES[quantity]
    if cols != n * len(blocks):
        if len(blocks) == 1:
            raise NpyError(f"the array has {cols} columns; this model has {n} joint variables: send (N, {n})")
        raise NpyError(
            f"the array has {cols} columns; quantity={quantity} takes rows [{' | '.join(blocks)}] of this "
            f"model's {n} joint variables each: send (N, {n * len(blocks)})"
        )
    if not 1 <= rows <= max_rows:
        raise NpyError(f"the array has {rows} configurations; this server takes 1 to {max_rows} per request")
    offset = start + size
    expected = rows * cols * 8
    if len(body) - offset != expected:
        raise NpyError(
            f"the array data is {len(body) - offset} bytes; a ({rows}, {cols}) float64 array is {expected} "
            "(truncated or padded body)"
        )
    return rows, offset


def compute(robot, params: dict, payload: memoryview) -> tuple[bytearray, dict[str, str]]:
    """The Jacobians of a checked request array (runs in a worker).

    Args:
        robot: the built model (a :class:`jacserve.Robot`).
        params: ``rows`` (N), ``offset`` (data offset), ``form``, ``frame``, ``rows_sel``, ``expressed_in``.
        payload: the request body.

    Returns:
        The ``(N, m, n)`` ``.npy`` bytes and the labels to echo (``form``, ``frame``, ``rows``,
        ``expressed_in``, ``reference_point``, ``shape``).
    """
    import numpy as np

    N, offset = int(params["rows"]), int(params["offset"])
    quantity = params.get("quantity") or "jacobian"
    width = robot.n * len(QUANTITIES[quantity])
    A = np.frombuffer(payload, dtype="<f8", count=N * width, offset=offset).reshape(N, width)
    kw = {k: params[k] for k in ("frame", "form", "expressed_in") if params.get(k) is not None}
    if params.get("rows_sel") is not None:
        kw["rows"] = params["rows_sel"]
    bad = ~np.isfinite(A).all(axis=1)
    if bad.any():
        from ..core.errors import ConfigurationError

        k = int(np.flatnonzero(bad)[0])
        raise ConfigurationError(f"configuration {k} of the array holds NaN or infinity; send finite values")
    if quantity != "jacobian":
        return _second_order(robot, A, quantity, kw, params.get("point"))
    Q = A
    first = robot.jacobian(Q[0], **kw)  # the labels of every row of the answer
    shape = (N, len(first.rows), robot.n)
    header = npy_header(shape)
    answer = bytearray(len(header) + 8 * shape[0] * shape[1] * shape[2])
    answer[: len(header)] = header
    # The kernel writes straight into the answer's data block: no copy of the (N, m, n) array.
    out = np.frombuffer(answer, dtype="<f8", offset=len(header)).reshape(shape)
    J = robot.jacobians(Q, out=out, **kw)
    if J is not out:  # pragma: no cover - a path that ignored the buffer
        out[...] = J
    labels = {
        "form": str(first.form),
        "frame": str(first.frame),
        "rows": ",".join(first.rows),
        "expressed_in": str(first.expressed_in),
        "reference_point": str(first.reference_point),
        "shape": ",".join(str(d) for d in J.shape),
        "quantity": quantity,
    }
    return answer, labels


def _answer(shape: tuple[int, ...]):
    """The ``.npy`` answer buffer of ``shape`` (header written) and a float64 view of its data block."""
    import numpy as np

    header = npy_header(shape)
    answer = bytearray(len(header) + 8 * int(np.prod(shape)))
    answer[: len(header)] = header
    return answer, np.frombuffer(answer, dtype="<f8", offset=len(header)).reshape(shape)


def _second_order(robot, A, quantity: str, kw: dict, point) -> tuple[bytearray, dict[str, str]]:
    """``J̇`` ``(N, m, n)`` or accelerations ``(N, m)`` of a checked ``[q | qdot (| qddot)]`` array."""
    n = robot.n
    Q, Qd = A[:, :n], A[:, n : 2 * n]
    if quantity == "jacobian_dot":
        first = robot.jacobian_dot(Q[0], Qd[0], point=point, **kw)  # the labels of every row
        answer, out = _answer((A.shape[0], len(first.rows), n))
        robot.jacobians_dot(Q, Qd, point=point, out=out, **kw)
        form = first.form
    else:
        if kw.pop("form", "conventional") != "conventional":
            from ..core.errors import InputError

            raise InputError(
                "quantity=acceleration is the conventional [a; α] of the frame; leave form out "
                "(or form=conventional)",
                field="form",
            )
        Qdd = A[:, 2 * n :]
        first = robot.acceleration(Q[0], Qd[0], Qdd[0], point=point, **kw)
        answer, out = _answer((A.shape[0], len(first.rows)))
        out[...] = robot.accelerations(Q, Qd, Qdd, point=point, **kw)
        form = "conventional"
    labels = {
        "form": form,
        "frame": str(first.frame),
        "rows": ",".join(first.rows),
        "expressed_in": str(first.expressed_in),
        "reference_point": str(first.reference_point),
        "shape": ",".join(str(d) for d in out.shape),
        "quantity": quantity,
    }
    return answer, labels
