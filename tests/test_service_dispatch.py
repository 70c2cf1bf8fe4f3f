"""Every analysis router (first and second order) caps its batches and sends big ones as heavy."""

from __future__ import annotations

import types
from typing import ClassVar

import pytest
from pydantic import BaseModel

from jacserve.core.errors import InputError
from jacserve.service.fairness import HEAVY_WORK, is_heavy
from jacserve.service.routers import analyses, second_order
from jacserve.service.routers.dispatch import run_analysis


class _Body(BaseModel):
    q: list[list[float]] | list[float]
    qdot: list[float] | None = None


class _Model:
    info: ClassVar[dict] = {"n": 7}

    def task_model(self):
        return {"id": "m"}


class _Store:
    def get(self, model_id):
        return _Model() if model_id == "m" else None


class _Pool:
    def __init__(self):
        self.calls = []

    def run(self, task, heavy=False):
        self.calls.append((task, heavy))
        return types.SimpleNamespace(code=None, body=b"{}", status=200)


def _request():
    return types.SimpleNamespace(state=types.SimpleNamespace())


@pytest.mark.parametrize("router", [second_order, analyses], ids=["second_order", "analyses"])
def test_heavy_lane_and_cap_for_every_router(router):
    """Through each router's own entry: a big batch goes heavy, one configuration does not."""
    run = router._run
    settings = types.SimpleNamespace(max_batch=HEAVY_WORK)
    pool = _Pool()
    big = HEAVY_WORK // 7 + 1  # configurations x 7 joints past the heavy line
    run(_request(), "m", "acceleration", _Body(q=[[0.0] * 7] * big), _Store(), pool, settings)
    run(_request(), "m", "acceleration", _Body(q=[0.0] * 7), _Store(), pool, settings)
    assert [heavy for _, heavy in pool.calls] == [is_heavy(big, 7), is_heavy(1, 7)] == [True, False]
    assert pool.calls[0][0]["analysis"] == "acceleration" and pool.calls[0][0]["model"] == {"id": "m"}
    small = types.SimpleNamespace(max_batch=3)
    with pytest.raises(InputError, match="q is a batch of 4; this server takes at most 3 per request"):
        run(_request(), "m", "jacobian", _Body(q=[[0.0] * 7] * 4), _Store(), pool, small)
    assert len(pool.calls) == 2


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
