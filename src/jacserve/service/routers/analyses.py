"""``/v1/models/{id}/…``: the analyses, each the CLI command of the same name, run in a worker.

Every endpoint answers exactly the CLI's ``--json`` output for one configuration, or
``{"results": [...]}`` for a batch (``q`` a list of lists). The body is checked here (schema, the
settings' batch and sample bounds, the model's existence) and the analysis itself runs in a
worker process, whose JSON answer is relayed unparsed.
"""

from __future__ import annotations

from fastapi import APIRouter, Request, Response
from pydantic import BaseModel

from ...core.errors import InputError
from ..deps import PoolDep, SettingsDep, StoreDep
from ..schemas import (
    CapacityOut,
    CheckOut,
    CheckRequest,
    InverseStaticsOut,
    InverseVelocityOut,
    InverseVelocityRequest,
    JacobianOut,
    JacobianRequest,
    SingularityOut,
    SingularityRequest,
    StaticsOut,
    StaticsRequest,
    VelocityOut,
    VelocityRequest,
)
from ..schemas import InverseVelocityBatchOut as _IVBatch
from ..schemas import JacobianBatchOut as _JBatch
from ..schemas import SingularityBatchOut as _SBatch
from ..schemas import StaticsBatchOut as _StBatch
from ..schemas import VelocityBatchOut as _VBatch
from ..settings import Settings
from .common import ERRORS, NOT_FOUND
from .dispatch import run_analysis
from .models import ModelId

__all__ = ["router"]

router = APIRouter(prefix="/v1/models/{model_id}", tags=["analyses"], responses={**ERRORS, **NOT_FOUND})

_BATCHED = ("q", "qdot", "twist", "wrench", "tau")


def _run(
    request: Request, model_id: str, analysis: str, body: BaseModel, store, pool, settings: Settings
) -> Response:
    return run_analysis(request, model_id, analysis, body, store, pool, settings, _BATCHED)


@router.post("/jacobian", response_model=JacobianOut | _JBatch, summary="The Jacobian in a chosen form")
def jacobian(
    model_id: ModelId,
    body: JacobianRequest,
    request: Request,
    store: StoreDep,
    pool: PoolDep,
    settings: SettingsDep,
) -> Response:
    """``jacserve jacobian``: the m×n Jacobian with its row and column labels."""
    return _run(request, model_id, "jacobian", body, store, pool, settings)


@router.post("/velocity", response_model=VelocityOut | _VBatch, summary="Direct velocity: twist = J q̇")
def velocity(
    model_id: ModelId,
    body: VelocityRequest,
    request: Request,
    store: StoreDep,
    pool: PoolDep,
    settings: SettingsDep,
) -> Response:
    """``jacserve velocity``: the end-effector twist and every link's velocity."""
    return _run(request, model_id, "velocity", body, store, pool, settings)


@router.post(
    "/inverse-velocity",
    response_model=InverseVelocityOut | _IVBatch,
    summary="Inverse velocity: joint rates for a twist",
)
def inverse_velocity(
    model_id: ModelId,
    body: InverseVelocityRequest,
    request: Request,
    store: StoreDep,
    pool: PoolDep,
    settings: SettingsDep,
) -> Response:
    """``jacserve inverse-velocity``: by the m-vs-n case, damped near a singularity."""
    return _run(request, model_id, "inverse-velocity", body, store, pool, settings)


@router.post(
    "/statics",
    response_model=StaticsOut | InverseStaticsOut | CapacityOut | _StBatch,
    summary="Statics: tau = JᵀF, inverse statics, or the force capacity",
)
def statics(
    model_id: ModelId,
    body: StaticsRequest,
    request: Request,
    store: StoreDep,
    pool: PoolDep,
    settings: SettingsDep,
) -> Response:
    """``jacserve statics``: τ for a tip wrench, the wrench a τ balances, or (capacity) the force capacity."""
    return _run(request, model_id, "statics", body, store, pool, settings)


@router.post("/singularity", response_model=SingularityOut | _SBatch, summary="Singularity analysis")
def singularity(
    model_id: ModelId,
    body: SingularityRequest,
    request: Request,
    store: StoreDep,
    pool: PoolDep,
    settings: SettingsDep,
) -> Response:
    """``jacserve singularity``: rank, measures, lost directions, null motions, boundary or interior."""
    return _run(request, model_id, "singularity", body, store, pool, settings)


@router.post(
    "/check", response_model=CheckOut, summary="Cross-check Pinocchio, native and finite differences"
)
def check(
    model_id: ModelId,
    body: CheckRequest,
    request: Request,
    store: StoreDep,
    pool: PoolDep,
    settings: SettingsDep,
) -> Response:
    """``jacserve check``: ``jacserve.crosscheck.check(robot, samples, seed)``."""
    if body.samples > settings.max_check_samples:
        raise InputError(f"samples is {body.samples}; this server takes at most {settings.max_check_samples}")
    return _run(request, model_id, "check", body, store, pool, settings)
