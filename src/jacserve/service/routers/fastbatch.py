"""JSON batches without a Python step per number: ``q`` checked as one array, sent to the worker raw.

A JSON batch (``{"q": [[...], ...], ...}``) of an analysis with a batch path (the plain Jacobian,
:mod:`jacserve.usecases.jacobian_batch`) went number by number through FastAPI's parse, pydantic's
validation and ``model_dump``, then ``json.dumps`` to the worker and a parse there: about 7 ms of a
1000-configuration request's server time for 6000 numbers. :func:`fast_path` answers such a
request from the body the JSON guard parsed (:mod:`.jsonbody`) instead:

* ``q`` is taken only when it is certainly valid, by the schema's own rules: a list of 1 to
  :data:`~jacserve.service.schemas.HARD_MAX_BATCH` lists, all of one length from 1 to
  :data:`~jacserve.service.schemas.HARD_MAX_DOF`, of JSON numbers only (ints and floats, no bool:
  the item types are found at C speed), finite and within the joint bound. It becomes one float64
  array (a strict float field takes an int as the float it is, as pydantic does);
* every other field is validated by the analysis's request model, as FastAPI would, with ``q``
  standing in as the batch's first configuration (the request models' rules that tie fields
  together look at no other configuration: only analyses whose other per-configuration fields are
  absent or single vectors are taken);
* the batch cap, the worker pool and the answer are :func:`~.dispatch.run_analysis`'s, with the
  array as raw bytes after the task.

Anything else (a body the guard did not parse, another content type, a malformed model id, a
field that does not validate, a ``q`` with a string, bool, NaN or ragged row) is left to FastAPI's
own handling: ``None``, and the request is validated and answered exactly as before — the same
answers and the same errors.
"""

from __future__ import annotations

import re
from itertools import chain

import anyio.to_thread
import numpy as np
from fastapi import Request, Response
from pydantic import ValidationError

from ...usecases.declarations import Analysis
from ..deps import get_store
from ..jsonguard import NUMERIC_BATCHES
from ..schemas import HARD_MAX_BATCH, HARD_MAX_DOF, JOINT_BOUND, request_model
from .dispatch import run_analysis
from .jsonbody import parsed_body

__all__ = ["batch_array", "fast_path"]

_MODEL_ID = re.compile(r"[0-9a-f]{64}")  # the route's pattern, matched whole (fullmatch)
_NUMBERS = frozenset({int, float})


def batch_array(q, typed: bool = False) -> np.ndarray | None:
    """``q`` as an ``(N, n)`` float64 array when the schema certainly takes it as a batch, else ``None``.

    Args:
        q: the parsed JSON value of ``q``.
        typed: the JSON guard found already that ``q`` is a list of lists of ``int`` and ``float``
            items (:data:`~jacserve.service.jsonguard.NUMERIC_BATCHES`): their types are not
            looked at again.
    """
    if type(q) is not list or not 1 <= len(q) <= HARD_MAX_BATCH:
        return None
    if not typed and set(map(type, q)) != {list}:
        return None
    lengths = set(map(len, q))
    if len(lengths) != 1 or not 1 <= next(iter(lengths)) <= HARD_MAX_DOF:
        return None
    if not typed and not set(map(type, chain.from_iterable(q))) <= _NUMBERS:
        return None
    n = next(iter(lengths))
    try:  # each item as float() makes it, as np.array(q, dtype=float64) does: ints rounded to nearest
        Q = np.fromiter(chain.from_iterable(q), dtype=np.float64, count=len(q) * n).reshape(len(q), n)
    except (OverflowError, ValueError, TypeError):  # an integer past float64's range
        return None
    if not np.isfinite(Q).all() or not (np.abs(Q) <= JOINT_BOUND).all():
        return None
    return Q


def _others_valid(analysis: Analysis, data: dict, q0: list) -> dict | None:
    """The validated request (``model_dump()``) with ``q`` a batch of its first configuration, or ``None``."""
    for p in analysis.http_params()[1:]:  # another per-configuration field given as a batch: not here
        value = data.get(p.name)
        if p.per_configuration and isinstance(value, list) and value and isinstance(value[0], list):
            return None
    try:
        return request_model(analysis).model_validate({**data, "q": [q0]}).model_dump()
    except ValidationError:
        return None


def _run(request: Request, analysis: Analysis, data: dict, batched: tuple[str, ...]) -> Response | None:
    q = data.get("q")
    Q = batch_array(q, typed=id(q) in request.scope.get("state", {}).get(NUMERIC_BATCHES, ()))
    if Q is None:
        return None
    params = _others_valid(analysis, data, data["q"][0])
    if params is None:
        return None
    params["q"] = Q
    state = request.app.state
    return run_analysis(
        request,
        request.path_params["model_id"],
        analysis.name,
        params,
        get_store(request),
        state.pool,
        state.settings,
        batched,
        analysis.cost_exponent,
    )


def fast_path(analysis: Analysis, batched: tuple[str, ...]):
    """The ``fast`` attribute of ``analysis``'s route (:class:`.jsonbody.JsonBodyRoute`)."""

    async def fast(request: Request) -> Response | None:
        data = parsed_body(request)
        if type(data) is not dict or type(data.get("q")) is not list:
            return None
        ctype = request.headers.get("content-type", "").split(";")[0].strip().lower()
        if ctype != "application/json" or not _MODEL_ID.fullmatch(request.path_params.get("model_id", "")):
            return None
        # The checks, the store lookup and the wait for a worker: off the event loop, in one hop.
        return await anyio.to_thread.run_sync(_run, request, analysis, data, batched)

    return fast
