"""The one exceptions module of jacserve.

Every error a user can cause derives from :class:`JacserveError`. Its message is a
single line that says what is wrong and what would be valid; the CLI prints it to
stderr and exits non-zero, the service turns it into a 4xx JSON body. Nothing else
in the package formats user errors.
"""

from __future__ import annotations

from collections.abc import Iterable

__all__ = [
    "ConfigurationError",
    "FrameError",
    "InputError",
    "JacserveError",
    "ModelNotFoundError",
    "SingularError",
    "URDFError",
    "UnsupportedModelError",
    "choices",
]


def choices(names: Iterable[str], limit: int = 40) -> str:
    """Render valid choices for an error message, shortened past ``limit`` names."""
    names = list(names)
    shown = ", ".join(names[:limit])
    if len(names) > limit:
        shown += f", … ({len(names) - limit} more)"
    return shown


class JacserveError(Exception):
    """Base class of every user-facing error; ``code`` names it in JSON bodies."""

    code = "jacserve_error"
    http_status = 400

    def __init__(self, message: str) -> None:
        # One line, always: newlines from wrapped library messages are folded.
        super().__init__(" ".join(str(message).split()))

    @property
    def message(self) -> str:
        """The one-line message."""
        return str(self)


class ModelNotFoundError(JacserveError):
    """A MODEL spec is neither a URDF path, a bundled name nor an example-robot-data name."""

    code = "model_not_found"
    http_status = 404


class URDFError(JacserveError):
    """The URDF text is malformed, unsafe or structurally invalid."""

    code = "invalid_urdf"
    http_status = 422


class UnsupportedModelError(JacserveError):
    """The URDF is valid but outside what jacserve analyses (e.g. a floating base)."""

    code = "unsupported_model"
    http_status = 422


class FrameError(JacserveError):
    """An unknown frame name, or a frame that cannot serve the request."""

    code = "unknown_frame"
    http_status = 422


class ConfigurationError(JacserveError):
    """A joint configuration or rate vector of the wrong length or with non-finite values."""

    code = "invalid_configuration"
    http_status = 422


class InputError(JacserveError):
    """Any other malformed argument: a row name, a form, a wrench, a pose."""

    code = "invalid_input"
    http_status = 422


class SingularError(JacserveError):
    """A request that has no well-defined answer at a singular configuration."""

    code = "singular"
    http_status = 422
