r"""The warnings of a batch of conventional Jacobians, as :func:`result_warnings.annotate` gives each.

:func:`jacobian_warnings` answers, for ``N`` configurations and their conventional Jacobians, the
``warnings`` that :func:`jacserve.analysis.result_warnings.annotate` adds to each one's
:class:`~jacserve.core.results.JacobianResult`, line for line, without building a result per
configuration:

* **q outside the joint limits**: one vectorised comparison with the limits widened by
  :data:`~jacserve.core.numerics.LIMIT_SLACK` (the test :func:`~result_warnings.limits_warning`
  makes per configuration, element for element); the line itself comes from
  :func:`~result_warnings.limits_warning` for the configurations outside;
* **near a singularity**: the singular values of every scaled, dimensionless ``J_s`` (the
  characteristic-length scaling of :mod:`jacserve.core.numerics`) in one batched SVD — LAPACK's
  routine on each matrix, as the single call runs it on its one matrix: the same values to the
  bit — then, for each configuration whose ``σ_min`` is below the damping threshold
  ``DAMPING_RTOL · max(1, σ_max)``, the line from :func:`~result_warnings.singularity_line`, the
  function the single call words it with. Above the threshold no line is due: the rank is full
  there too, since the rank tolerance ``RANK_RTOL · max(1, σ_max)`` is smaller.

No result carries a damping line (a Jacobian has no damping).
"""

from __future__ import annotations

import numpy as np

from ..core import numerics
from ..core.conventions import Form, select_rows
from ..core.errors import JacserveError
from . import result_warnings

__all__ = ["jacobian_warnings"]


def jacobian_warnings(
    model, Q: np.ndarray, J: np.ndarray, frame: str, rows: tuple[str, ...], expressed_in: str | None
) -> list[list[str]]:
    """The ``warnings`` of each conventional Jacobian result of a batch.

    Args:
        model: the kinematic model (a :class:`~jacserve.robot.Robot`).
        Q: ``(N, n)`` configurations [rad or m], checked.
        J: ``(N, m, n)`` their conventional Jacobians of ``frame``, task rows ``rows`` (labels), rows
            expressed in ``expressed_in``'s axes (``None``: the base).
        frame: the end-effector frame {n}.
        rows: the results' row labels (``vx`` … ``wz``), in ``J``'s row order.
        expressed_in: as the results name it when it is a frame of the model, else ``None``
            (as :func:`~result_warnings.annotate` passes it on).

    Returns:
        One list of lines per configuration, in :func:`~result_warnings.annotate`'s order.
    """
    lo, hi = model.limits()
    slack = numerics.LIMIT_SLACK
    outside = ((Q < lo - slack) | (Q > hi + slack)).any(axis=1)
    _, labels = select_rows(rows, Form.CONVENTIONAL)
    try:
        scale = model.scaling(labels, frame)
        s = np.linalg.svd(scale.matrix(J), compute_uv=False)  # (N, min(m, n)), descending
    except (JacserveError, ValueError, np.linalg.LinAlgError):
        s = None  # the single call decides, one configuration at a time
    if s is not None:
        smax, smin = s[:, 0], s[:, -1]
        near = ~(smin >= numerics.DAMPING_RTOL * np.maximum(1.0, smax))  # NaN included
    else:
        near = np.ones(Q.shape[0], dtype=bool)
    out: list[list[str]] = [[] for _ in range(Q.shape[0])]
    for k in np.flatnonzero(outside | near).tolist():
        lines = []
        if outside[k]:
            lines.append(result_warnings.limits_warning(model, Q[k]))
        if near[k] and s is not None:
            lines.append(result_warnings.singularity_line(s[k], labels, frame))
        elif near[k]:
            try:
                line = result_warnings.singularity_warning(model, Q[k], frame, rows, expressed_in, J[k])
                lines.append(line)
            except JacserveError:  # as annotate: no verdict rather than a failure
                pass
        out[k] = list(dict.fromkeys(line for line in lines if line))
    return out
