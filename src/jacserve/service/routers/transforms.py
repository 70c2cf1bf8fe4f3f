"""``POST /v1/transforms``: the 6×6 twist or wrench transform of a pose, as ``jacserve transform``.

Pure NumPy on a few bounded numbers (:mod:`jacserve.core.spatial`, no model, no XML): it runs in the
server process, not in a worker.
"""

from __future__ import annotations

from fastapi import APIRouter
from fastapi.responses import JSONResponse

from ...usecases import commands
from ..schemas import TransformOut, TransformRequest
from .common import ERRORS
from .jsonbody import JsonBodyRoute  # the body the JSON guard parsed, not parsed again

__all__ = ["router", "transform"]

router = APIRouter(prefix="/v1/transforms", tags=["transforms"], responses=ERRORS, route_class=JsonBodyRoute)


def transform(body: TransformRequest) -> dict:
    """The CLI's ``transform`` JSON for a request."""
    return commands.transform(body.pose, body.matrix, body.twist, body.wrench, body.order).to_dict()


@router.post("", response_model=TransformOut, summary="6×6 twist or wrench transform of a pose T_a_b")
def post_transform(body: TransformRequest) -> JSONResponse:
    """``X`` with ``twist_a = X twist_b`` (or ``wrench_a = X wrench_b``), applied to a given vector."""
    return JSONResponse(transform(body))
