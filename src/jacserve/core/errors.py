"""The one exceptions module of jacserve.

Every error a user can cause derives from :class:`JacserveError`. Its message is a
single line, in the words of the domain ("the rank tolerance must be positive"), that says
what is wrong and what would be valid. When the error is about one argument, ``field`` names
it as the Python API does (``tol``, ``qdot``, ``rows``): each front end maps that name to its own
words — the CLI to its flag (``--tol``), the service to the JSON field — and maps ``code`` to its
exit status or HTTP status, each in one place. Nothing here knows about HTTP or the command line.
"""

from __future__ import annotations

from collections.abc import Iterable

__all__ = [
    "ConfigurationError",
    "FrameError",
    "InputError",
    "JacserveError",
    "MJCFError",
    "MissingDependencyError",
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
    """Base class of every user-facing error.

    Attributes:
        code: a stable name of the kind of error (the service's ``error.code``).
        field: the argument the error is about, by its Python API name (``None``: no single one).
    """

    code = "jacserve_error"

    def __init__(self, message: str, *, field: str | None = None) -> None:
        # One line, always: newlines from wrapped library messages are folded.
        super().__init__(" ".join(str(message).split()))
        self.field = field

    @property
    def message(self) -> str:
        """The one-line message."""
        return str(self)


class ModelNotFoundError(JacserveError):
    """A MODEL spec is neither a URDF path, a bundled name nor an example-robot-data name."""

    code = "model_not_found"


class URDFError(JacserveError):
    """The URDF text is malformed, unsafe or structurally invalid."""

    code = "invalid_urdf"


class MJCFError(URDFError):
    """The MJCF text is malformed, unsafe, reads a file outside its folder, or is not read exactly.

    Exactly: as MuJoCo compiles it. An invalid model text, as a bad URDF (422 over HTTP).
    """


class UnsupportedModelError(JacserveError):
    """The URDF is valid but outside what jacserve analyses (e.g. a floating base)."""

    code = "unsupported_model"


class FrameError(JacserveError):
    """An unknown frame name, or a frame that cannot serve the request."""

    code = "unknown_frame"


class ConfigurationError(JacserveError):
    """A joint configuration or rate vector of the wrong length or with non-finite values."""

    code = "invalid_configuration"


class InputError(JacserveError):
    """Any other malformed argument: a row name, a form, a wrench, a pose."""

    code = "invalid_input"


class SingularError(JacserveError):
    """A request that has no well-defined answer at a singular configuration."""

    code = "singular"


class MissingDependencyError(JacserveError):
    """An optional dependency a feature needs is not installed (say which extra brings it)."""

    code = "missing_dependency"
