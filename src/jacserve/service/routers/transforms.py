"""``POST /v1/transforms``: the 6×6 twist or wrench transform of a pose, as ``jacserve transform``.

Pure NumPy on a few bounded numbers (:mod:`jacserve.spatial`, no model, no XML): it runs in the
server process, not in a worker.
"""

from __future__ import annotations

import numpy as np
from fastapi import APIRouter
from fastapi.responses import JSONResponse

from ...core.conventions import Order, parse_order
from ...core.results import jsonable
from ...core.spatial import as_pose, twist_transform, wrench_transform
from ..schemas import TransformOut, TransformRequest
from .common import ERRORS

__all__ = ["router", "transform"]

router = APIRouter(prefix="/v1/transforms", tags=["transforms"], responses=ERRORS)


def transform(body: TransformRequest) -> dict:
    """The CLI's ``transform`` JSON for a request."""
    pose = as_pose(np.array(body.matrix if body.matrix is not None else body.pose, dtype=float))
    order = parse_order(body.order)
    lin = order is Order.LINEAR_FIRST
    data: dict = {
        "pose": {"matrix": pose.matrix(), "xyz": pose.p, "rpy": pose.xyz_rpy()[1]},
        "order": order.value,
    }
    if body.wrench is not None:
        X = wrench_transform(pose, order)
        labels = ("fx", "fy", "fz", "nx", "ny", "nz") if lin else ("nx", "ny", "nz", "fx", "fy", "fz")
        kind, vec = "wrench", np.array(body.wrench, dtype=float)
    else:
        X = twist_transform(pose, order)
        labels = ("vx", "vy", "vz", "wx", "wy", "wz") if lin else ("wx", "wy", "wz", "vx", "vy", "vz")
        kind = "twist"
        vec = None if body.twist is None else np.array(body.twist, dtype=float)
    data.update(kind=kind, rows=labels, matrix=X)
    if vec is not None:
        data.update(input=vec, result=X @ vec)
    return jsonable(data)


@router.post("", response_model=TransformOut, summary="6×6 twist or wrench transform of a pose T_a_b")
def post_transform(body: TransformRequest) -> JSONResponse:
    """``X`` with ``twist_a = X twist_b`` (or ``wrench_a = X wrench_b``), applied to a given vector."""
    return JSONResponse(transform(body))
