"""Running one analysis request in a worker: the batch caps, the heavy lane, the relayed answer.

Shared by the first-order (:mod:`.analyses`) and second-order (:mod:`.second_order`) routers:
each body field that may hold a batch is checked against the server's ``max_batch``, and a request
of many configurations times joints goes to the pool as *heavy*
(:func:`jacserve.service.fairness.is_heavy`), so that it never takes the last free worker.
"""

from __future__ import annotations

from collections.abc import Iterable

from fastapi import Request, Response
from pydantic import BaseModel

from ...core.errors import InputError
from ..fairness import is_heavy
from ..schemas import batch_size
from ..settings import Settings
from .common import relay
from .models import lookup

__all__ = ["run_analysis"]


def run_analysis(
    request: Request,
    model_id: str,
    analysis: str,
    body: BaseModel,
    store,
    pool,
    settings: Settings,
    batched: Iterable[str],
    cost_exponent: int = 1,
) -> Response:
    """Check ``body``'s batch fields (``batched``) against the cap, run ``analysis`` in a worker, relay it.

    The request is heavy (kept off the last free worker) by its work: configurations times
    ``n ** cost_exponent`` (the analysis's declared growth with the number of joints n).

    Raises:
        InputError: a batch field holds more than ``settings.max_batch`` configurations.
    """
    model = lookup(store, model_id)
    params = body.model_dump()
    configurations = 1
    for key in batched:
        size = batch_size(params.get(key))
        if size is not None and size > settings.max_batch:
            raise InputError(
                f"{key} is a batch of {size}; this server takes at most {settings.max_batch} per request"
            )
        configurations = max(configurations, size or 1)
    if analysis == "check":
        configurations = int(params.get("samples") or 1)
    n = int(model.info.get("n") or 1)
    heavy = is_heavy(configurations, n**cost_exponent, check=analysis == "check")
    task = {"op": "analyse", "analysis": analysis, "model": model.task_model(), "params": params}
    return relay(request, pool.run(task, heavy=heavy))
