from __future__ import annotations

import sys
from functools import cache
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).parent))

import jacserve


@cache
def _robot(name: str):
    return jacserve.load(name)


@pytest.fixture(scope="session")
def robot():
    """Load (once) a model by name: ``robot("ur5")``."""
    return _robot


@pytest.fixture(scope="module")
def postgres():
    """A PostgreSQL server for one test module (tests/test_store_support.py); stopped after it."""
    from test_store_support import Postgres

    server = Postgres()
    yield server
    server.stop()


@pytest.fixture(scope="session", autouse=True)
def _session_mesh_cache_dir(tmp_path_factory):
    """The session's mesh cache is a temporary folder (never the user's ~/.cache), set first, so that
    module- and session-scoped fixtures that draw a report use it too."""
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("JACSERVE_CACHE_DIR", str(tmp_path_factory.mktemp("jacserve-cache-session")))
        yield


@pytest.fixture(autouse=True)
def _mesh_cache_dir(tmp_path_factory, monkeypatch):
    """Every test's mesh cache is a fresh temporary folder of its own."""
    monkeypatch.setenv("JACSERVE_CACHE_DIR", str(tmp_path_factory.mktemp("jacserve-cache")))


@pytest.fixture
def rng():
    return np.random.default_rng(20261214)
