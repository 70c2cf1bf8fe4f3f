"""``/v1/models/{id}/jacobian-dot``, ``/acceleration``, ``/inverse-acceleration``: the second-order analyses.

Each endpoint answers exactly the CLI's ``--json`` output of the command of the same name for one
configuration, or ``{"results": [...]}`` for a batch (``q`` a list of lists; ``qdot``, ``qddot``
and ``acceleration`` one vector for all or one per configuration). The body is checked here and
the analysis runs in a worker, whose JSON answer is relayed unparsed.
"""

from __future__ import annotations

from fastapi import APIRouter, Request, Response
from pydantic import BaseModel

from ..deps import PoolDep, SettingsDep, StoreDep
from ..schemas import (
    AccelerationBatchOut,
    AccelerationOut,
    AccelerationRequest,
    InverseAccelerationBatchOut,
    InverseAccelerationOut,
    InverseAccelerationRequest,
    JacobianDotBatchOut,
    JacobianDotOut,
    JacobianDotRequest,
)
from ..settings import Settings
from .common import ERRORS, NOT_FOUND
from .dispatch import run_analysis
from .models import ModelId

__all__ = ["router"]

router = APIRouter(prefix="/v1/models/{model_id}", tags=["analyses"], responses={**ERRORS, **NOT_FOUND})

_BATCHED = ("q", "qdot", "qddot", "acceleration")


def _run(
    request: Request, model_id: str, analysis: str, body: BaseModel, store, pool, settings: Settings
) -> Response:
    return run_analysis(request, model_id, analysis, body, store, pool, settings, _BATCHED)


@router.post(
    "/jacobian-dot",
    response_model=JacobianDotOut | JacobianDotBatchOut,
    summary="J̇: the Jacobian's time derivative along q̇",
)
def jacobian_dot(
    model_id: ModelId,
    body: JacobianDotRequest,
    request: Request,
    store: StoreDep,
    pool: PoolDep,
    settings: SettingsDep,
) -> Response:
    """``jacserve jacobian-dot``: ``J̇ = d/dt J_form(q + t q̇)`` with the Jacobian's labels."""
    return _run(request, model_id, "jacobian-dot", body, store, pool, settings)


@router.post(
    "/acceleration",
    response_model=AccelerationOut | AccelerationBatchOut,
    summary="Acceleration: [a; α] = J q̈ + J̇ q̇",
)
def acceleration(
    model_id: ModelId,
    body: AccelerationRequest,
    request: Request,
    store: StoreDep,
    pool: PoolDep,
    settings: SettingsDep,
) -> Response:
    """``jacserve acceleration``: the classical acceleration of the frame origin and the angular one."""
    return _run(request, model_id, "acceleration", body, store, pool, settings)


@router.post(
    "/inverse-acceleration",
    response_model=InverseAccelerationOut | InverseAccelerationBatchOut,
    summary="Inverse acceleration: joint accelerations for [a; α]",
)
def inverse_acceleration(
    model_id: ModelId,
    body: InverseAccelerationRequest,
    request: Request,
    store: StoreDep,
    pool: PoolDep,
    settings: SettingsDep,
) -> Response:
    """``jacserve inverse-acceleration``: ``J q̈ = [a; α] - J̇ q̇`` by the m-vs-n case."""
    return _run(request, model_id, "inverse-acceleration", body, store, pool, settings)
