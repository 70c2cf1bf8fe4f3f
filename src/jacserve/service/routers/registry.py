"""``GET /v1/registry``: the model names ``POST /v1/models`` accepts (no model is loaded)."""

from __future__ import annotations

from fastapi import APIRouter

from ...model.registry import BUNDLED, EXAMPLE_ROBOT_DATA, NOT_ARMS
from ..schemas import RegistryOut

__all__ = ["router"]

router = APIRouter(prefix="/v1/registry", tags=["models"])


@router.get("", response_model=RegistryOut, summary="Bundled and example-robot-data model names")
def registry() -> dict:
    """Names, sources, summaries and default frames; and the robots not served by name, with why."""
    return {
        "models": [
            {"name": e.name, "source": e.source, "summary": e.summary, "default_frame": e.default_frame}
            for e in (*BUNDLED, *EXAMPLE_ROBOT_DATA)
        ],
        "not_served": [{"name": k, "reason": v} for k, v in NOT_ARMS.items()],
    }
