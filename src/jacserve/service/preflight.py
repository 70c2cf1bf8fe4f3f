"""Start-up checks of ``jacserve serve``: the ``--store`` value, the store itself, the keys file.

Run before uvicorn starts, so that an unusable store (a missing directory, a file that is not a
database, a truncated or damaged one, an unreachable PostgreSQL) or a bad ``--api-keys`` file is
one line on stderr and exit status 2 — never a traceback, and never a server that says "ok" and
then answers 500.
"""

from __future__ import annotations

from .auth import AuthConfigError, load_api_keys
from .store import StoreError, open_store, parse_store

__all__ = ["check_startup", "store_settings"]


def store_settings(spec: str | None) -> dict:
    """The :class:`~jacserve.service.settings.Settings` changes for a ``--store`` value.

    A path or ``sqlite:///PATH`` sets ``store_path``; ``postgresql://…`` sets ``store_url``.

    Raises:
        ValueError: a ``--store`` value that is neither (the message says what is valid).
    """
    if spec is None:
        return {}
    try:
        kind, where = parse_store(spec)
    except StoreError as exc:
        raise ValueError(str(exc)) from None
    return {"store_url": where} if kind == "postgresql" else {"store_path": where, "store_url": ""}


def check_startup(settings) -> str | None:
    """Open (and close) the store and read the keys file; the first problem as one line, or ``None``."""
    if settings.api_keys_file:
        try:
            load_api_keys(settings.api_keys_file)
        except AuthConfigError as exc:
            return str(exc)
    try:
        open_store(settings).close()
    except StoreError as exc:
        return str(exc)
    return None
