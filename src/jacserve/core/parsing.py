"""Numbers and vectors written as text: ``0.5``, ``-1e-3``, ``pi/2``, ``-2*pi``, comma- or space-separated.

The one reader of the text forms users type (the CLI's ``--q 0.3,pi/4``, a sweep's
``joint1=-pi:pi:121``); errors name the argument (``what``) and show what would be valid.

A vector may be written as jacserve prints one, or as Python or JSON would: ``(0.3, 0.9)``,
``[0.3,0.9]``, ``0.3 0.9`` and ``0.3,0.9,`` (one trailing comma) all read as the same two numbers.
Angles are in radians unless ``degrees`` is asked (the CLI's ``--deg``), which converts the
entries named in ``angular`` from degrees to radians.
"""

from __future__ import annotations

import re

import numpy as np

from .errors import InputError

__all__ = ["parse_number", "parse_vector"]

_PI_TERM = re.compile(r"^([+-]?)(\d*\.?\d*)\*?pi(?:/(\d+\.?\d*))?$")


def _error(what: str, message: str) -> InputError:
    """The error about argument ``what`` (``--q`` or ``q``: its field is ``q``)."""
    return InputError(message, field=what.lstrip("-"))


def parse_number(token: str, what: str) -> float:
    """One number, or a multiple or fraction of ``pi``; :class:`InputError` (field ``what``) if not."""
    token = token.strip().lower()
    try:
        value = float(token)
    except ValueError:
        m = _PI_TERM.match(token)
        if not m:
            raise InputError(
                field=what.lstrip("-"),
                message=f"{what}: {token!r} is not a number (write e.g. 0.5, -1e-3, pi/2)",
            ) from None
        sign, factor, divisor = m.groups()
        if divisor is not None and float(divisor) == 0.0:
            raise _error(what, f"{what}: {token!r} divides by zero") from None
        value = (float(factor) if factor else 1.0) * np.pi / (float(divisor) if divisor else 1.0)
        value = -value if sign == "-" else value
    if not np.isfinite(value):
        raise _error(what, f"{what}: {token!r} is not a finite number")
    return value


_BRACKETS = {"(": ")", "[": "]"}


def _unbracketed(text: str, what: str) -> str:
    """``text`` without one pair of enclosing brackets and one trailing comma."""
    body = text.strip()
    if body[:1] in _BRACKETS:
        if body[-1:] != _BRACKETS[body[0]]:
            raise _error(what, f"{what}: {text.strip()!r} opens {body[0]!r} without closing it")
        body = body[1:-1].strip()
    elif body[-1:] in (")", "]"):
        raise _error(what, f"{what}: {text.strip()!r} closes {body[-1]!r} without opening it")
    if body.endswith(","):
        body = body[:-1].rstrip()
    return body


def parse_vector(
    text: str, what: str, size: int | None = None, degrees: bool = False, angular=None
) -> np.ndarray:
    """Comma- or space-separated numbers (``pi`` multiples allowed) as a float array.

    Args:
        text: e.g. ``0.3,pi/4``, ``(0.3, 0.9)``, ``[0.3,0.9]`` or ``0.3 0.9,``.
        what: the argument's name, for errors (``--q``).
        size: the number of values required, if any.
        degrees: the values are in degrees: those flagged in ``angular`` (all, when ``None``)
            are converted to radians.
        angular: booleans, one per value: which values are angles (the others, e.g. prismatic
            joints in metres, are left as they are).
    """
    body = _unbracketed(text, what) if text.strip() else ""
    tokens = re.split(r"\s*,\s*|\s+", body)
    if not body:
        raise _error(what, f"{what}: no numbers given")
    if any(not t for t in tokens):
        raise InputError(
            field=what.lstrip("-"),
            message=f"{what}: an empty value in {text.strip()!r} (write numbers separated by commas)",
        )
    values = np.array([parse_number(t, what) for t in tokens])
    if size is not None and values.size != size:
        raise InputError(
            field=what.lstrip("-"), message=f"{what}: expected {size} numbers, got {values.size}"
        )
    if degrees:
        mask = np.ones(values.size, bool) if angular is None else np.asarray(angular, bool)
        if mask.size == values.size:  # a wrong count is the caller's configuration error to report
            values = np.where(mask, np.deg2rad(values), values)
    return values
