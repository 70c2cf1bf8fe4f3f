"""A batch of ``jacserve jacobian`` results as JSON documents, computed as one batch.

:func:`jacobian_documents` answers what ``[commands.jacobian(robot, q, ...).to_dict() for q in Q]``
answers — the same fields in the same order, the same numbers to rounding, the same warnings —
for the plain conventional Jacobian (no cross-check, no point, no analytical form), without a
result object per configuration:

* the matrices by the compiled batched kernel (:meth:`Robot.jacobians`, ``method="fast"``), equal
  to the single call's to rounding (<= 1e-15 scaled; the service's documented tolerance is 1e-12,
  scaled, against Pinocchio's per-configuration ``computeFrameJacobian``), except where the
  warnings' screen cannot prove a configuration far from the damping threshold: there (and for
  the first configuration) the single call's own matrix (:meth:`Robot.jacobian_matrix`), so that
  every warning is decided and worded from the numbers the single call has;
* the warnings by :func:`jacserve.analysis.batch_warnings.warnings_by_index` (the lines of
  :func:`~jacserve.analysis.batch_warnings.jacobian_warnings`, for the configurations that have any);
* the labels (rows, joints, form, frame, expressed-in frame, reference point, model) once, from
  the first configuration's result computed the single way — which also checks the batch: if its
  matrix or warnings are not the batch's first, the batch is not used.

Each document's ``matrix`` and ``q`` are float64 NumPy rows of the batch's arrays (C-contiguous),
for an encoder that writes arrays directly; :func:`jacserve.core.results.jsonable` turns them into
the lists ``to_dict`` gives. :func:`jacobian_columns` (the service's batch path) keeps them by
column instead (:class:`DocumentColumns`: the shared fields once, ``matrix`` and ``q`` as the
batch's arrays, the warnings as a list), so that the answer is encoded without a dict per
configuration (:func:`jacserve.service.jsonout.encode_columns`, the same bytes).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..analysis.batch_warnings import warnings_by_index
from ..core.conventions import Form
from ..core.errors import JacserveError
from ..robot import Robot
from . import commands

__all__ = ["DocumentColumns", "batch_documents", "jacobian_columns", "jacobian_documents"]


@dataclass(frozen=True)
class DocumentColumns:
    """``N`` JSON documents held by column: the fields they share once, the others as arrays.

    Attributes:
        template: every field of a document, in order; the per-configuration ones hold the first
            document's values.
        columns: the per-configuration fields: ``matrix`` ``(N, m, n)`` and ``q`` ``(N, n)`` float64
            arrays (row ``k``: document ``k``'s), ``warnings`` a list of ``N`` lists of lines.
    """

    template: dict
    columns: dict

    def __len__(self) -> int:
        return len(self.columns["warnings"])

    def documents(self) -> list[dict]:
        """The documents as dicts (``matrix`` and ``q`` as rows of the arrays: C-contiguous views)."""
        out = []
        J, Q, W = self.columns["matrix"], self.columns["q"], self.columns["warnings"]
        for m, q, w in zip(J, Q, W):
            document = self.template.copy()  # the keys keep the template's order
            document["matrix"], document["q"], document["warnings"] = m, q, list(w)
            out.append(document)
        return out


def jacobian_documents(
    robot: Robot, Q, frame=None, form="conventional", expressed_in=None, rows=None
) -> list[dict] | None:
    """The ``to_dict()`` of each configuration's conventional Jacobian result, or ``None``.

    Args:
        robot: the model.
        Q: ``(N, n)`` joint positions [rad or m] (nested lists or an array).
        frame: end-effector frame {n} (default: the model's).
        form: ``conventional`` (any other form: ``None``).
        expressed_in: the frame whose axes the rows use (default the base).
        rows: task-row selection, e.g. ``"vx,vy"`` (default the model's).

    Returns:
        One document per configuration, in order; ``None`` when this is not a batch it covers (a
        form other than ``conventional``, a ragged or invalid ``Q``): the caller then runs the
        single path, which also words any error.
    """
    columns = jacobian_columns(robot, Q, frame, form, expressed_in, rows)
    return None if columns is None else columns.documents()


_NO_LINES: list[str] = []  # the warnings of a configuration without any (shared: only read)


def jacobian_columns(
    robot: Robot, Q, frame=None, form="conventional", expressed_in=None, rows=None
) -> DocumentColumns | None:
    """:func:`jacobian_documents` held by column (:class:`DocumentColumns`), or ``None`` (same arguments)."""
    if form not in ("conventional", Form.CONVENTIONAL):
        return None
    try:
        Q = np.array(Q, dtype=np.float64)  # a copy: the documents keep their own q
        if Q.ndim != 2 or Q.shape[0] == 0 or Q.shape[1] != robot.n or not np.isfinite(Q).all():
            return None
        first = commands.jacobian(robot, Q[0], frame, form, expressed_in, rows)
        # The compiled batched kernel (its last bits may differ from the single call's, <= 1e-15
        # scaled), then the single call's own matrices wherever the warnings' screen cannot decide
        # alone: the warnings there are computed, and worded, from the single call's numbers.
        J = robot.jacobians(Q, frame, form, expressed_in, rows, method="fast")
        J[0] = first.matrix
        # annotate() passes the expressed-in frame on only when it is one of the model's frames.
        named = first.expressed_in if first.expressed_in in robot.frames else None
        matrix = robot.jacobian_matrix  # the single call's own path: one computeFrameJacobian each
        exact = lambda k: matrix(Q[k], frame, form, expressed_in, rows)  # noqa: E731
        lines = warnings_by_index(robot, Q, J, first.frame, tuple(first.rows), named, exact=exact)
    except (JacserveError, ValueError, TypeError):
        return None
    template = first.to_dict()
    if template["warnings"] != lines.get(0, []):
        return None
    warnings = [_NO_LINES] * Q.shape[0]
    for k, w in lines.items():
        warnings[k] = w
    return DocumentColumns(template, {"matrix": J, "q": Q, "warnings": warnings})


def batch_documents(robot: Robot, params: dict) -> DocumentColumns | None:
    """The ``jacobian`` declaration's batch path: :func:`jacobian_columns` for a request ``params``.

    ``params`` is the JSON request (``q`` a batch, the other fields by name); ``None`` where the
    batch path does not cover it (a cross-check, a point, the analytical form, or what
    :func:`jacobian_columns` declines): the caller then runs one configuration at a time.
    """
    if params.get("crosscheck") or params.get("point") is not None or params.get("orientation") is not None:
        return None
    return jacobian_columns(
        robot,
        params["q"],
        params.get("frame"),
        params.get("form") or "conventional",
        params.get("expressed_in"),
        params.get("rows"),
    )
