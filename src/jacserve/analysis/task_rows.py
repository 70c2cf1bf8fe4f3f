"""Which task rows an analysis uses when none are asked, and the note that makes that default visible.

A named planar arm analyses its bundled default rows (``vx,vy``): ``model``. The same URDF loaded
from its path has no such default and analyses all six rows, where a singularity in its plane need
not lower the rank: ``planar``, when the model has no default rows and its Jacobian only ever moves
``vx, vy, wz`` (from its joint axes, once per model:
:meth:`~jacserve.kinematics.model.KinematicModel.moving_rows`). The CLI and the service word the
note each in their own terms (flags or fields).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

if TYPE_CHECKING:  # pragma: no cover
    from ..kinematics.model import KinematicModel

__all__ = ["default_rows_kind", "rows_note"]

_PLANAR_ROWS = ("vx", "vy", "wz")  # what an arm whose joint axes are all along base z can move


def default_rows_kind(model: KinematicModel, rows, frame: str | None = None) -> str | None:
    """Which default the task rows are: ``model``, ``planar`` or ``None`` (``rows`` were given).

    See the module docstring; ``None`` also when the arm is not planar.
    """
    if rows is not None:
        return None
    if model.default_rows is not None:
        return "model"
    # From the joint axes, once per model and frame (no batched Jacobian: a structural fact).
    return "planar" if model.moving_rows(model.resolve_frame(frame)) == _PLANAR_ROWS else None


def rows_note(model: KinematicModel, rows, frame: str | None = None) -> str | None:
    """The note that makes the default task rows visible, in the API's words, or ``None``."""
    kind = default_rows_kind(model, rows, frame)
    if kind == "model":
        return (
            f"rows {model.default_rows}: the default of {model.name!r} (its natural task); rows all for six"
        )
    if kind == "planar":
        return (
            "this arm is planar (it moves only vx, vy, wz) and all six rows are analysed, where a "
            "singularity in its plane need not lower the rank; for its plane use rows vx,vy (the "
            "bundled planar arms' default) or rows planar (vx,vy,wz)"
        )
    return None
