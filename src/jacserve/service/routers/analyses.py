"""``/v1/models/{id}/…``: the analyses, each the CLI command of the same name, run in a worker.

One route per declared analysis (:mod:`jacserve.usecases.declarations`), generated from its
declaration: ``POST /v1/models/{id}/<name>`` takes the request model built from its parameters
(:func:`jacserve.service.schemas.request_model`) and answers exactly the CLI's ``--json`` output
for one configuration, or ``{"results": [...]}`` for a batch (``q`` a list of lists). The body is
checked here (schema, the settings' batch and sample bounds, the model's existence) and the
analysis itself runs in a worker process, whose JSON answer is relayed unparsed. ``check`` (not
an analysis at a configuration) is written out below.

(No ``from __future__ import annotations`` here: FastAPI reads the generated handlers'
annotations, which name the generated request models, as objects.)
"""

import inspect

from fastapi import APIRouter, Request, Response

from ...core.errors import InputError
from ...usecases.catalog import analyses
from ...usecases.declarations import Analysis, words
from ..deps import PoolDep, SettingsDep, StoreDep
from ..schemas import CheckOut, CheckRequest, answer_models, request_model
from .common import ERRORS, NOT_FOUND
from .dispatch import run_analysis
from .fastbatch import fast_path
from .jsonbody import JsonBodyRoute
from .models import ModelId

__all__ = ["add_route", "router"]

router = APIRouter(
    prefix="/v1/models/{model_id}",
    tags=["analyses"],
    responses={**ERRORS, **NOT_FOUND},
    route_class=JsonBodyRoute,  # the body the JSON guard parsed, not parsed again; fast batches
)


def add_route(target: APIRouter, analysis: Analysis) -> None:
    """Add ``POST /<analysis.name>`` to ``target``: its request, response models and worker dispatch."""
    body_model = request_model(analysis)
    one, batch = answer_models(analysis)
    batched = tuple(p.name for p in analysis.http_params() if p.per_configuration)
    name = analysis.name

    def handler(
        model_id: ModelId, body, request: Request, store: StoreDep, pool: PoolDep, settings: SettingsDep
    ) -> Response:
        return run_analysis(
            request, model_id, name, body, store, pool, settings, batched, analysis.cost_exponent
        )

    # The signature FastAPI reads: the body is this analysis's generated request model.
    parameters = list(inspect.signature(handler).parameters.values())
    parameters[1] = parameters[1].replace(annotation=body_model)
    handler.__signature__ = inspect.signature(handler).replace(parameters=parameters)
    handler.__name__ = handler.__qualname__ = name.replace("-", "_")
    handler.__doc__ = f"``jacserve {name}``: {words(analysis.description or analysis.summary, 'http')}"
    if analysis.batch is not None:  # a JSON batch it computes as one: q as one array (fastbatch)
        handler.fast = fast_path(analysis, batched)
    target.add_api_route(
        f"/{name}",
        handler,
        methods=["POST"],
        response_model=one | batch,
        summary=words(analysis.summary, "http"),
    )


for _analysis in analyses().values():
    add_route(router, _analysis)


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
    return run_analysis(request, model_id, "check", body, store, pool, settings, ())
