"""``/v1/models``: upload or name a model, list the stored models, describe one, delete one.

``POST /v1/models`` takes ``{"urdf": "<robot …>"}`` or ``{"name": "ur5"}`` (optional ``frame``,
the default end-effector frame, and ``lock``, joints held fixed). The URDF is parsed, validated
and built *in a worker process* (:mod:`jacserve.service.worker`); the server process only stores
the canonical text the worker returns. A named model's URDF is read here from the installed
registry (bundled models or example-robot-data): a name is looked up in the registry, never
taken as a path. The answer is ``Robot.info()`` (the CLI's ``info`` JSON) with the model's
``id``; ``201`` when the model is new, ``200`` when the same model was already stored — for this
API key: with ``--api-keys`` each key has its own models (:mod:`jacserve.service.auth`).

``DELETE /v1/models/{id}`` removes the model for the request's owner (``204``; ``404`` if the
owner holds no such model, another key's included): the store forgets it for every replica on the
same database, so ``GET`` and every analysis answer ``404`` next, on every replica (each request
reads the store before a worker is asked, so a worker's cached build is never reached). A model
two keys uploaded stays for the other key. ``GET /v1/models`` pages by ``offset`` or by
``cursor``: each answer's ``next_cursor`` (``null`` on the last page) continues after its last
row, stable under concurrent uploads and deletes (:meth:`SQLStore.page`).

Names are checked here too: ``frame`` and the ``lock`` joint names may not hold control,
format (bidi, zero-width) or separator characters (:func:`jacserve.model.urdf.check_name`, the
rule the URDF's own names follow).
"""

from __future__ import annotations

import base64
import binascii
import math
import re
import time
from typing import Annotated

from fastapi import APIRouter, Path, Query, Request
from fastapi.responses import JSONResponse, Response

from ...core.errors import InputError, ModelNotFoundError, UnsupportedModelError, URDFError, choices
from ...model.registry import (
    BUNDLED,
    EXAMPLE_ROBOT_DATA,
    NOT_ARMS,
    bundled_dir,
    example_robot_data_dir,
    find_entry,
)
from ...model.urdf import check_name
from ..deps import PoolDep, StoreDep
from ..errors import StoreFullError
from ..schemas import ModelCreate, ModelList, ModelOut
from ..store import OwnedStore, StoredModel, model_id
from ..store import StoreFullError as _StoreFull
from .common import ERRORS, NOT_FOUND, error_doc, relay
from .jsonbody import JsonBodyRoute  # the body the JSON guard parsed, not parsed again

__all__ = ["ModelId", "decode_cursor", "encode_cursor", "lookup", "model_out", "router"]

router = APIRouter(prefix="/v1/models", tags=["models"], responses=ERRORS, route_class=JsonBodyRoute)

#: The ``{model_id}`` path parameter: 64 lowercase hex digits.
ModelId = Annotated[str, Path(pattern=r"^[0-9a-f]{64}$", description="model id (POST /v1/models answers it)")]


def model_out(model: StoredModel) -> dict:
    """The JSON description of a stored model."""
    return {
        "id": model.id,
        "name": model.name,
        **model.info,
        "source": model.source,
        "urdf_sha256": model.urdf_sha256,
        "created_at": model.created_at,
    }


def lookup(store: OwnedStore, id: str) -> StoredModel:
    """The stored model ``id``; raise a 404 :class:`ModelNotFoundError` if there is none.

    ``store`` is the request owner's view: another API key's model is "none" too (no leak).
    """
    model = store.get(id)
    if model is None:
        raise _not_found(id)
    return model


def _not_found(id: str) -> ModelNotFoundError:
    return ModelNotFoundError(
        f"no model with id {id}; upload one with POST /v1/models, list them with GET /v1/models"
    )


_CURSOR_ID = re.compile(r"^[0-9a-f]{64}$")


def encode_cursor(created_at: float, id: str) -> str:
    """The opaque cursor of a listing row: URL-safe base64 of ``1:<created_at>:<id>``."""
    return base64.urlsafe_b64encode(f"1:{float(created_at)!r}:{id}".encode()).decode().rstrip("=")


def decode_cursor(cursor: str) -> tuple[float, str]:
    """``(created_at, id)`` of a cursor :func:`encode_cursor` wrote.

    Raises:
        InputError: not such a cursor (``field="cursor"``).
    """
    try:
        text = base64.urlsafe_b64decode(cursor + "=" * (-len(cursor) % 4)).decode("ascii")
        version, created, id = text.split(":")
        created_at = float(created)
    except (ValueError, binascii.Error, UnicodeDecodeError):
        created_at, version, id = math.nan, "", ""
    if version != "1" or not math.isfinite(created_at) or not _CURSOR_ID.match(id):
        raise InputError(
            "cursor is not a cursor this server wrote; pass the next_cursor of a GET /v1/models answer",
            field="cursor",
        )
    return created_at, id


def _check_names(body: ModelCreate) -> None:
    """Refuse a ``frame`` or ``lock`` name with a control, format or separator character (422)."""
    names = [("frame", "the frame", body.frame)] if body.frame is not None else []
    names += [("lock", "the locked joint", joint) for joint in body.lock or {}]
    for field, what, name in names:
        try:
            check_name(name, what)
        except URDFError as exc:
            raise InputError(str(exc), field=field) from None


def _registry_task(body: ModelCreate) -> dict:
    entry = find_entry(body.name)
    if entry is None:
        key = body.name.strip().lower().replace("-", "_")
        if key in NOT_ARMS:
            raise UnsupportedModelError(
                f"{body.name!r} is {NOT_ARMS[key]}; jacserve analyses fixed-base arms. To treat its root "
                "link as fixed anyway, upload its URDF"
            )
        names = [e.name for e in (*BUNDLED, *EXAMPLE_ROBOT_DATA)]
        raise ModelNotFoundError(f"unknown model name {body.name!r}; names: {choices(names)}")
    if entry.source == "bundled":
        path = bundled_dir() / entry.path
    else:
        erd = example_robot_data_dir()
        if erd is None:
            raise ModelNotFoundError(
                f"{entry.name!r} is an example-robot-data model, which this server lacks"
            )
        path = erd / entry.path
    try:
        text = path.read_text(encoding="utf-8", errors="replace")
    except OSError:
        raise ModelNotFoundError(
            f"the registry file of {entry.name!r} cannot be read on this server"
        ) from None
    lock = dict(entry.lock)
    lock.update(body.lock or {})
    return {
        "op": "build",
        "urdf": text,
        "name": entry.name,
        "frame": body.frame if body.frame is not None else entry.default_frame,
        "lock": lock,
        "rows": getattr(entry, "default_rows", None),
        "source": "registry",
    }


@router.post(
    "",
    response_model=ModelOut,
    status_code=201,
    responses={
        200: {"model": ModelOut, "description": "the same model was already stored"},
        409: error_doc("the model store is full"),
        **NOT_FOUND,
    },
    summary="Upload a URDF or name a model",
)
def create_model(body: ModelCreate, request: Request, pool: PoolDep, store: StoreDep) -> Response:
    """Validate, build and store a model; answer its description and id."""
    _check_names(body)
    if body.urdf is not None:
        task = {
            "op": "build",
            "urdf": body.urdf,
            "name": None,
            "frame": body.frame,
            "lock": body.lock,
            "rows": None,
            "source": "upload",
        }
    else:
        task = _registry_task(body)
    reply = pool.run(task)
    if reply.status != 200:
        return relay(request, reply)
    built = reply.json()
    id = model_id(built["urdf"], built["name"], built["default_frame"], built["default_rows"])
    record = StoredModel(
        id,
        built["name"],
        built["urdf"],
        built["default_frame"],
        built["default_rows"],
        built["info"],
        task["source"],
        time.time(),
    )
    try:
        stored, new = store.put(record)
    except _StoreFull as exc:
        raise StoreFullError(str(exc)) from None
    return JSONResponse(
        model_out(stored), status_code=201 if new else 200, headers={"Location": f"/v1/models/{id}"}
    )


@router.get("", response_model=ModelList, summary="List the stored models")
def list_models(
    store: StoreDep,
    limit: Annotated[int, Query(ge=1, le=1000, description="at most this many")] = 100,
    offset: Annotated[int, Query(ge=0, le=10**9, description="skip this many")] = 0,
    cursor: Annotated[
        str | None,
        Query(
            min_length=1,
            max_length=200,
            pattern=r"^[A-Za-z0-9_\-]+$",
            description="continue after the last row of a page: that page's next_cursor (with offset 0)",
        ),
    ] = None,
) -> dict:
    """Stored models, oldest first (read from the store's index: no URDF is read).

    Page with ``cursor`` (each answer's ``next_cursor``) to see every model exactly once while
    others are uploaded or deleted; ``offset`` pages shift when an earlier model is deleted.
    """
    after = None
    if cursor is not None:
        if offset:
            raise InputError(
                "give cursor or offset, not both (a cursor page starts after its row)", field="offset"
            )
        after = decode_cursor(cursor)
    page = store.page(limit, offset=offset, after=after)
    models, total = page.models, page.total
    last = models[-1] if models and page.more else None
    return {
        "models": [
            {
                "id": m.id,
                "name": m.name,
                "n": m.n,
                "default_frame": m.default_frame,
                "source": m.source,
                "created_at": m.created_at,
            }
            for m in models
        ],
        "total": total,
        "limit": limit,
        "offset": offset,
        "next_cursor": encode_cursor(last.created_at, last.id) if last is not None else None,
    }


@router.get("/{model_id}", response_model=ModelOut, responses=NOT_FOUND, summary="Describe a stored model")
def get_model(model_id: ModelId, store: StoreDep) -> Response:
    """Joints, frames, defaults and notes of a stored model."""
    return JSONResponse(model_out(lookup(store, model_id)))


@router.delete(
    "/{model_id}",
    status_code=204,
    response_class=Response,
    responses={204: {"description": "deleted: GET and analyses of this id answer 404 from now"}, **NOT_FOUND},
    summary="Delete a stored model",
)
def delete_model(model_id: ModelId, store: StoreDep) -> Response:
    """Forget the model for this API key (or for everyone without ``--api-keys``), on every replica."""
    if not store.delete(model_id):  # none, or another key's: the same 404 (no leak)
        raise _not_found(model_id)
    return Response(status_code=204)


@router.get(
    "/{model_id}/urdf",
    response_class=Response,
    responses={
        200: {
            "content": {"application/xml": {"schema": {"type": "string"}}},
            "description": "the canonical URDF",
        },
        **NOT_FOUND,
    },
    summary="The canonical URDF of a stored model",
)
def get_model_urdf(model_id: ModelId, store: StoreDep) -> Response:
    """The validated, canonical URDF text both Pinocchio and the native path read."""
    return Response(lookup(store, model_id).urdf, media_type="application/xml")
