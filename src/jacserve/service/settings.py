"""Service settings: one frozen object, read from ``JACSERVE_*`` environment variables, injectable.

The settings come from the ``lru_cache``'d :func:`get_settings` (the FastAPI docs' settings
pattern); tests replace it with ``app.dependency_overrides[get_settings]``, and
:func:`jacserve.service.app.create_app` does the same for the settings it is given. The lifespan
hook resolves it once into ``app.state.settings``, which every handler gets
(:data:`jacserve.service.deps.SettingsDep`), so they all see one object.
Every field can be set from the environment as
``JACSERVE_<FIELD>`` (e.g. ``JACSERVE_STORE_PATH``, ``JACSERVE_WORKERS``,
``JACSERVE_DEBUG_HOOKS=1``); ``jacserve serve`` options override the environment.

Limits, and why these defaults:

* ``max_urdf_bytes`` 1 MB, ``max_links`` 1000, ``max_depth`` 300: every example-robot-data model fits
  (the largest URDF is ~211 KB); the depth cap keeps Pinocchio's recursive URDF parser far from the
  stack overflow a ~4000-link chain causes, the link cap keeps model building in milliseconds.
* ``max_dof`` 100 joint variables: ``pin.Data`` grows with the cube of the number of joints (a
  300-joint chain needs about a second and ~2 GB of address space per configuration).
* ``max_body_bytes`` 2 MB: a 1 MB URDF inside a JSON string, escaped, and the other fields.
* ``request_timeout_s`` 10 s wall clock per worker task; ``worker_memory_mb`` 2048 (``RLIMIT_AS``).

Connection and client limits (:mod:`jacserve.service.protocol`, :mod:`jacserve.service.fairness`):

* ``header_timeout_s`` 10 s for a request's headers (counted from the connection, or from the end of
  the previous answer; a byte at a time does not extend it), ``body_timeout_s`` 30 s for its body,
  ``write_timeout_s`` 30 s for a client to take an answer it asked for.
* ``max_connections`` 1000 open connections (lowered to fit the process's file-descriptor limit),
  ``max_connections_per_client`` 100 per client address; at either cap a connection of the client
  holding the most makes room (the oldest with no request in progress, else a slow body, else an
  unread answer), so the sockets of a few clients never lock everyone out.
* ``max_requests`` 256 requests in progress (503 past it), ``max_requests_per_client`` 16 (429).
* ``max_buffered_reply_bytes`` 256 MB of bodies the server holds for its clients (each answer's
  whole body from the moment it starts until it is sent, each request body as it arrives until its
  answer is done, and the send buffers); a body over 64 KiB that does not fit drops the clients
  stalled longest without reading, else it is a ``503 busy`` with ``Retry-After``.
  ``max_reply_bytes`` 64 MB per answer.
* ``linger_s`` 5 s and ``linger_bytes`` 64 MiB: after an error answer given before the request was
  read (413, 431, 408, a refusal) the server reads and discards up to this much of what the client
  still sends, so that the client sees the JSON answer rather than a connection reset.
* ``max_json_elements`` 200000 values in one JSON body, ``max_name_chars`` 256 for a robot name.
* ``allowed_hosts`` (comma-separated; empty: the bound address, ``localhost``, ``127.0.0.1``,
  ``::1``; ``*``: any) for the ``Host`` header.
"""

from __future__ import annotations

import dataclasses
import os
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path

__all__ = ["ENV_PREFIX", "Settings", "default_store_path", "get_settings"]

#: Prefix of the environment variables that set :class:`Settings` fields.
ENV_PREFIX = "JACSERVE_"


def default_store_path() -> Path:
    """``$XDG_DATA_HOME/jacserve/models.sqlite``, else ``~/.local/share/jacserve/models.sqlite``."""
    base = os.environ.get("XDG_DATA_HOME") or str(Path.home() / ".local" / "share")
    return Path(base) / "jacserve" / "models.sqlite"


def _default_start_method() -> str:
    import multiprocessing

    return "forkserver" if "forkserver" in multiprocessing.get_all_start_methods() else "spawn"


@dataclass(frozen=True)
class Settings:
    """Everything the service can be configured with.

    Attributes:
        store_path: SQLite file of the model store.
        workers: number of isolated worker processes running model building and analyses.
        start_method: ``forkserver`` (default where available: fast restarts) or ``spawn``.
        request_timeout_s: wall-clock limit of one worker task [s]; past it the worker is killed.
        queue_timeout_s: how long a request waits for a free worker before a 503 [s].
        worker_start_timeout_s: how long a new worker may take to report ready [s].
        worker_memory_mb: address-space limit of each worker (``RLIMIT_AS``) [MiB].
        max_body_bytes: request body cap, checked on Content-Length and on the bytes streamed [bytes].
        max_urdf_bytes: URDF text cap [bytes].
        max_links: link (and joint) count cap of an uploaded URDF.
        max_depth: kinematic-chain depth cap of an uploaded URDF [joints].
        max_dof: cap on the joint variables of a model the service accepts.
        max_batch: configurations in one batched request.
        max_check_samples: random configurations one ``/check`` may ask for.
        max_models: models the store may hold (a full store answers 409).
        robot_cache_size: built models each worker keeps in memory (LRU).
        debug_hooks: mount ``/v1/debug`` (worker crash, sleep and file-open hooks) — tests only.
        store_url: ``postgresql://…`` to share one PostgreSQL store between replicas (empty: the
            SQLite file ``store_path``); see :mod:`jacserve.service.store`.
        max_store_bytes: stored bytes the whole store may hold (a full store answers 409) [bytes].
        api_keys_file: file of API keys, one per line (empty: no access control); see
            :mod:`jacserve.service.auth`.
        key_max_models: models one API key may hold (429 past it).
        key_max_bytes: stored bytes one API key may hold (429 past it) [bytes].
        key_max_concurrent: requests one API key may have in flight on this server (429 past it).
        header_timeout_s: time a client has to send a request's headers [s].
        body_timeout_s: time a client has to send a request's body once its headers are in [s].
        write_timeout_s: time a client has to take (read) an answer before it is dropped [s].
        max_connections: open connections of all clients together.
        max_connections_per_client: open connections of one client address.
        max_requests: requests in progress at once (503 past it).
        max_requests_per_client: requests of one client address in progress at once (429 past it).
        max_buffered_reply_bytes: body bytes the server may hold for its clients (answers started
            and not yet sent, request bodies of requests in progress, and send buffers) [bytes].
        linger_s: how long a connection closed after an early error answer keeps discarding what
            its client still sends [s].
        linger_bytes: how much of what such a client still sends is discarded at most [bytes].
        max_reply_bytes: largest answer of one request [bytes] (a bigger one is ``413 reply_too_large``).
        max_json_elements: values (numbers, strings, lists, objects) in one JSON request body.
        max_name_chars: longest robot name a model may have [characters].
        allowed_hosts: comma-separated ``Host`` names accepted ("" the defaults above, "*" any).
        health_details: show worker ids, failures and audit events in ``/health`` to every client
            (default: only to a request marked ``request.state.key_holder``).
        max_npy_rows: configurations in one ``application/x-npy`` batch.
        max_npy_body_bytes: body cap of an ``application/x-npy`` request [bytes] (default: 100000
            configurations of 16 joint variables; bigger models send fewer per request).
    """

    store_path: Path = field(default_factory=default_store_path)
    workers: int = 2
    start_method: str = field(default_factory=_default_start_method)
    request_timeout_s: float = 10.0
    queue_timeout_s: float = 10.0
    worker_start_timeout_s: float = 60.0
    worker_memory_mb: int = 2048
    max_body_bytes: int = 2_000_000
    max_urdf_bytes: int = 1_000_000
    max_links: int = 1000
    max_depth: int = 300
    max_dof: int = 100
    max_batch: int = 256
    max_check_samples: int = 50
    max_models: int = 10_000
    robot_cache_size: int = 16
    debug_hooks: bool = False
    store_url: str = ""
    max_store_bytes: int = 2_000_000_000
    api_keys_file: str = ""
    key_max_models: int = 1000
    key_max_bytes: int = 200_000_000
    key_max_concurrent: int = 8
    header_timeout_s: float = 10.0
    body_timeout_s: float = 30.0
    write_timeout_s: float = 30.0
    max_connections: int = 1000
    max_connections_per_client: int = 100
    max_requests: int = 256
    max_requests_per_client: int = 16
    max_buffered_reply_bytes: int = 256 * 1024 * 1024
    max_reply_bytes: int = 64 * 1024 * 1024
    max_json_elements: int = 200_000
    max_name_chars: int = 256
    allowed_hosts: str = ""
    health_details: bool = False
    max_npy_rows: int = 100_000
    max_npy_body_bytes: int = 100_000 * 16 * 8 + 4096
    linger_s: float = 5.0
    linger_bytes: int = 64 * 1024 * 1024

    def __post_init__(self) -> None:
        object.__setattr__(self, "store_path", Path(self.store_path).expanduser())
        positive = [f.name for f in dataclasses.fields(self) if f.type in ("int", "float")]
        for name in positive:
            if not getattr(self, name) > 0:
                raise ValueError(f"setting {name} must be positive, got {getattr(self, name)!r}")
        if self.start_method not in ("forkserver", "spawn"):
            raise ValueError(f"setting start_method must be forkserver or spawn, got {self.start_method!r}")

    def replace(self, **changes) -> Settings:
        """A copy with ``changes`` applied (``None`` values are ignored)."""
        return dataclasses.replace(self, **{k: v for k, v in changes.items() if v is not None})

    @classmethod
    def from_env(cls, environ: dict[str, str] | None = None) -> Settings:
        """Settings from ``JACSERVE_<FIELD>`` variables; fields not set keep their defaults.

        Raises:
            ValueError: a variable that does not parse as its field's type.
        """
        environ = os.environ if environ is None else environ
        values: dict = {}
        for f in dataclasses.fields(cls):
            raw = environ.get(ENV_PREFIX + f.name.upper())
            if raw is None or raw == "":
                continue
            try:
                if f.type == "bool":
                    values[f.name] = raw.strip().lower() in ("1", "true", "yes", "on")
                elif f.type == "int":
                    values[f.name] = int(raw)
                elif f.type == "float":
                    values[f.name] = float(raw)
                else:
                    values[f.name] = raw
            except ValueError:
                raise ValueError(f"{ENV_PREFIX}{f.name.upper()}={raw!r} is not a valid {f.type}") from None
        return cls(**values)


@lru_cache
def get_settings() -> Settings:
    """The process's settings (from the environment), cached; override it in tests."""
    return Settings.from_env()
