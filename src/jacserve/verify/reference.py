"""The native reimplementation as a reference path: a model's native twin and its batched calls.

:mod:`jacserve.native` recomputes the kinematics without Pinocchio, from its own parse of the same
canonical URDF, so that comparing the two checks one against the other. It is the reference that
verify/ checks against, and the layers that compute the answers (kinematics/, analysis/) never call
it. This module is where the rest of the library reaches it:

* :func:`native_model`: the :class:`~jacserve.native.NativeModel` of a model, built once per
  canonical text (``Robot.native``, and every cross-check);
* :func:`jacobians` and :func:`poses`: the batched native path that
  ``Robot.jacobians(..., method="native")`` and ``Robot.poses(..., method="native")`` run, with the
  arguments checked as on the other batched paths.
"""

from __future__ import annotations

from functools import lru_cache
from typing import TYPE_CHECKING

import numpy as np

from ..core.conventions import Form, natural_frame, parse_form, select_rows
from ..kinematics.buffers import check_out

if TYPE_CHECKING:  # pragma: no cover
    from ..kinematics.model import KinematicModel
    from ..native import NativeModel

__all__ = ["jacobians", "native_model", "poses"]

#: Native models kept, by canonical URDF text (a native model is its parsed tree, nothing else).
_CACHED_MODELS = 64


@lru_cache(maxsize=_CACHED_MODELS)
def _native_of(xml: str) -> NativeModel:
    """The native model of one canonical URDF text, parsed once (:mod:`jacserve.native` imported on use)."""
    from ..native import NativeModel

    return NativeModel(xml)


def native_model(model: KinematicModel) -> NativeModel:
    """The independent native model of ``model``'s canonical URDF (built on first use, then kept)."""
    return _native_of(model.urdf.xml)


def jacobians(
    model: KinematicModel,
    Q: np.ndarray,
    frame: str,
    form=Form.CONVENTIONAL,
    expressed_in: str | None = None,
    rows=None,
    out: np.ndarray | None = None,
    checked: bool = True,
) -> np.ndarray:
    """Batched Jacobians ``(N, m, n)`` of ``frame`` by the native column formulas.

    Args:
        model: the model.
        Q: float64 configurations ``(N, n)`` [rad or m]; checked finite here unless ``checked``.
        frame: end-effector frame {n}, checked.
        form: ``conventional``, ``screw`` or ``body``.
        expressed_in: conventional form only: the frame {k} whose axes the rows use (default {0}).
        rows: task-row selection (:func:`jacserve.core.conventions.select_rows`).
        out: optional ``(N, m, n)`` float64 buffer, overwritten and returned.
        checked: whether ``Q`` is known to be finite.
    """
    form = parse_form(form)
    natural = natural_frame(form, frame, model.base_frame, expressed_in)
    model.frame_id(natural)  # an unknown {k}: a FrameError listing the frames
    idx = list(select_rows(rows, form)[0])
    out = check_out(out, (Q.shape[0], len(idx), model.n))
    if Q.shape[0] == 0:
        return out
    if not checked:
        model.configurations(Q)  # a non-finite value: a ConfigurationError naming it
    in_k = form is Form.CONVENTIONAL and natural != model.base_frame
    J = native_model(model).jacobian(Q, frame, form.value, natural if in_k else None)
    out[...] = J[:, idx]
    return out


def poses(model: KinematicModel, Q: np.ndarray, frame: str) -> tuple[np.ndarray, np.ndarray]:
    """Batched ``T_0_frame`` of checked ``Q`` ``(N, n)``: ``R_0_n`` ``(N, 3, 3)``, ``p_0_n`` ``(N, 3)`` [m].

    The native path of ``Robot.poses(..., method="native")``.
    """
    N = Q.shape[0]
    if N == 0:
        return np.empty((0, 3, 3)), np.empty((0, 3))
    R, p = native_model(model).pose(Q, frame)
    return np.array(R, dtype=float).reshape(N, 3, 3), np.array(p, dtype=float).reshape(N, 3)
