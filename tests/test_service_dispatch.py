"""Every analysis router (first and second order) caps its batches and sends big ones as heavy."""

from __future__ import annotations

import types
from typing import ClassVar

import pytest
from pydantic import BaseModel

from jacserve.core.errors import InputError
from jacserve.service.fairness import HEAVY_WORK, CostBook, is_heavy
from jacserve.service.routers import analyses
from jacserve.service.routers.dispatch import run_analysis
from jacserve.service.schemas import request_model
from jacserve.usecases.catalog import analyses as declared


class _Body(BaseModel):
    q: list[list[float]] | list[float]
    qdot: list[float] | None = None


class _Model:
    id = "m"
    info: ClassVar[dict] = {"n": 7}

    def task_model(self):
        return {"id": "m"}


class _Store:
    def get(self, model_id):
        return _Model() if model_id == "m" else None


class _Pool:
    def __init__(self):
        self.calls = []

    def run(self, task, heavy=False, cost=None):
        if cost is not None:  # the pool's own judgement, on a fresh book (no kind measured yet)
            book = CostBook()
            heavy = book.admit(cost)
            book.release(cost)
        self.calls.append((task, heavy))
        return types.SimpleNamespace(code=None, body=b"{}", status=200)


def _request():
    return types.SimpleNamespace(state=types.SimpleNamespace())


def _route(name):
    return next(r for r in analyses.router.routes if r.path.endswith(f"/{name}"))


@pytest.mark.parametrize("name", list(declared()))
def test_heavy_lane_and_cap_for_every_declared_route(name):
    """Through each generated route's own endpoint: a big batch goes heavy, one configuration does not."""
    analysis = declared()[name]
    endpoint = _route(name).endpoint
    body_model = request_model(analysis)
    settings = types.SimpleNamespace(max_batch=HEAVY_WORK)
    pool = _Pool()
    work = 7**analysis.cost_exponent
    big = HEAVY_WORK // work + 1  # configurations x 7 joints (to the declared power) past the heavy line
    required = {p.name: [0.0] * 7 for p in analysis.http_params()[1:] if p.required}
    endpoint(
        "m", body_model.model_construct(q=[[0.0] * 7] * big, **required), _request(), _Store(), pool, settings
    )
    endpoint("m", body_model.model_construct(q=[0.0] * 7, **required), _request(), _Store(), pool, settings)
    assert [heavy for _, heavy in pool.calls] == [is_heavy(big, work), is_heavy(1, work)] == [True, False]
    assert pool.calls[0][0]["analysis"] == name and pool.calls[0][0]["model"] == {"id": "m"}
    small = types.SimpleNamespace(max_batch=3)
    with pytest.raises(InputError, match="q is a batch of 4; this server takes at most 3 per request"):
        endpoint(
            "m", body_model.model_construct(q=[[0.0] * 7] * 4, **required), _request(), _Store(), pool, small
        )
    assert len(pool.calls) == 2


def test_heaviness_grows_with_the_declared_cost():
    """A singularity batch of 19 on a 100-joint chain (an SVD each: ~n^3) is heavy; a Jacobian of 4 is not.

    (A Jacobian batch of 19 on it is heavy too until measured: unmeasured work over
    ``UNMEASURED_WORK``.)
    """
    pool = _Pool()

    class _Big(_Model):
        info: ClassVar[dict] = {"n": 100}

    store = types.SimpleNamespace(get=lambda model_id: _Big())
    settings = types.SimpleNamespace(max_batch=1000)
    for name, size in (("singularity", 19), ("jacobian", 4)):
        body = request_model(declared()[name]).model_construct(q=[[0.0] * 100] * size)
        _route(name).endpoint("m", body, _request(), store, pool, settings)
    assert [heavy for _, heavy in pool.calls] == [True, False]


def test_check_counts_its_samples():
    pool = _Pool()
    settings = types.SimpleNamespace(max_batch=10)

    class _Check(BaseModel):
        q: list[float] | None = None
        samples: int = 1

    run_analysis(_request(), "m", "check", _Check(samples=400), _Store(), pool, settings, ("q",))
    run_analysis(_request(), "m", "check", _Check(samples=2), _Store(), pool, settings, ("q",))
    assert [heavy for _, heavy in pool.calls] == [is_heavy(400, 7, check=True), is_heavy(2, 7, check=True)]
    assert pool.calls[0][1] and not pool.calls[1][1]
