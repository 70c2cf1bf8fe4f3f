"""The HTTP status of each library error code: the service's one mapping of domain errors to HTTP.

Imported by the server and by the worker processes (no FastAPI here).
"""

from __future__ import annotations

from ..core.errors import JacserveError

__all__ = ["STATUS", "status_of"]

#: HTTP status of each library error code (:mod:`jacserve.core.errors`); any other code is 422.
STATUS: dict[str, int] = {
    "model_not_found": 404,
    "invalid_urdf": 422,
    "unsupported_model": 422,
    "unknown_frame": 422,
    "invalid_configuration": 422,
    "invalid_input": 422,
    "singular": 422,
}


def status_of(exc: JacserveError) -> int:
    """The HTTP status answering a library error."""
    return STATUS.get(exc.code, 422)
