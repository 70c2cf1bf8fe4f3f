"""Running one analysis request in a worker: the batch caps, the heavy lane, the relayed answer.

Shared by the first-order (:mod:`.analyses`) and second-order (:mod:`.second_order`) routers:
each body field that may hold a batch is checked against the server's ``max_batch``, and the
request goes to the pool with its :class:`~jacserve.service.fairness.Cost`: its kind (the
analysis, the model and the options that are not per configuration), its configurations and its
declared work, configurations × ``n ** cost_exponent``. The pool keeps a request off the last
free worker when its kind has been measured slow, or, not measured yet, when its declared work is
large (:class:`~jacserve.service.fairness.CostBook`).
"""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np
from fastapi import Request, Response
from pydantic import BaseModel

from ...core.errors import InputError
from ..fairness import Cost
from ..schemas import batch_size
from ..settings import Settings
from .common import relay
from .models import lookup

__all__ = ["run_analysis"]


def run_analysis(
    request: Request,
    model_id: str,
    analysis: str,
    body: BaseModel | dict,
    store,
    pool,
    settings: Settings,
    batched: Iterable[str],
    cost_exponent: int = 1,
) -> Response:
    """Check ``body``'s batch fields (``batched``) against the cap, run ``analysis`` in a worker, relay it.

    ``body`` is the validated request, or its ``model_dump()`` whose ``q`` may be an ``(N, n)``
    float64 array (:mod:`.fastbatch`): then ``q`` goes to the worker as raw bytes after the task
    (``q_shape`` in the task), not as JSON numbers.

    The pool decides whether the request is heavy (kept off the last free worker) from what its
    kind has cost so far, or, not measured yet, from its work: configurations times
    ``n ** cost_exponent`` (the analysis's declared growth with the number of joints n; × 10 for
    ``check``).

    Raises:
        InputError: a batch field holds more than ``settings.max_batch`` configurations.
    """
    model = lookup(store, model_id)
    params = body if isinstance(body, dict) else body.model_dump()
    payload = None
    if isinstance(params.get("q"), np.ndarray):  # a checked (N, n) float64 batch: raw on the pipe
        Q = params["q"]
        params = {**params, "q": None, "q_shape": list(Q.shape)}
        payload = np.ascontiguousarray(Q, dtype="<f8").data
    configurations = 1
    for key in batched:
        size = batch_size(params.get(key)) if key != "q" or payload is None else params["q_shape"][0]
        if size is not None and size > settings.max_batch:
            raise InputError(
                f"{key} is a batch of {size}; this server takes at most {settings.max_batch} per request"
            )
        configurations = max(configurations, size or 1)
    if analysis == "check":
        configurations = int(params.get("samples") or 1)
    n = max(1, int(model.info.get("n") or 1))
    work = configurations * n**cost_exponent * (10 if analysis == "check" else 1)
    per_configuration = {*batched, "samples"} if analysis == "check" else {*batched, "q_shape"}
    options = {k: v for k, v in params.items() if k not in per_configuration}
    cost = Cost.of(analysis, model.id, options, configurations, work)
    task = {"op": "analyse", "analysis": analysis, "model": model.task_model(), "params": params}
    if payload is None:
        return relay(request, pool.run(task, cost=cost))
    return relay(request, pool.run(task, cost=cost, payload=payload))
