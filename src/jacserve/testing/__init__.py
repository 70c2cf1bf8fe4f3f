"""jacserve's pytest plugin: ``assert_jacobian_close`` and the ``jacserve_snapshot`` fixture.

Installed with jacserve, the plugin is registered as the pytest entry point ``jacserve.testing``
(``[project.entry-points.pytest11]``), so every pytest session has:

* :func:`assert_jacobian_close` (``from jacserve.testing import assert_jacobian_close``): two
  Jacobians, results or arrays or batches, compared with the cross-check's scaled tolerance, each
  failure labelled with its row, joint and configuration;
* the ``jacserve_snapshot`` fixture: ``jacserve_snapshot.check("arm.urdf", frames=["tool0"])``
  compares a model with its golden snapshot beside the test (stored by pytest-regressions:
  ``pip install 'jacserve[testing]'``);
* the flag ``--jacserve-update``, which records missing goldens and rewrites failing ones.

docs/testing.md shows how to use them. ``-p no:jacserve.testing`` turns the plugin off.

Importing the plugin is cheap (pytest imports it in every session): no Pinocchio, nothing of
jacserve's computing layers and nothing of pytest-regressions until a check runs.
"""

from __future__ import annotations

import pytest

from .assertions import assert_jacobian_close
from .golden import DEFAULT_SAMPLES, UPDATE_OPTION, JacserveSnapshot

__all__ = [
    "DEFAULT_SAMPLES",
    "UPDATE_OPTION",
    "JacserveSnapshot",
    "assert_jacobian_close",
    "jacserve_snapshot",
    "pytest_addoption",
]


def pytest_addoption(parser: pytest.Parser) -> None:
    """Add ``--jacserve-update`` (in the ``jacserve`` group of ``pytest --help``)."""
    group = parser.getgroup("jacserve", "jacserve golden snapshots")
    group.addoption(
        UPDATE_OPTION,
        action="store_true",
        default=False,
        dest="jacserve_update",
        help="record the missing jacserve goldens and rewrite the failing ones (each test that wrote "
        "one fails, naming the file; the next run checks against it)",
    )


@pytest.fixture
def jacserve_snapshot(request: pytest.FixtureRequest) -> JacserveSnapshot:
    """Check a model against this test's golden: ``jacserve_snapshot.check("arm.urdf", frames=["tool0"])``."""
    return JacserveSnapshot(request)
