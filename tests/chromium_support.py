"""Headless Chromium for the browser tests: the runner of ``scripts/headless_chromium.py``, bounded in
time (its docstring says how and why), with a failure that fails the test instead of an exception."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "scripts"))

import headless_chromium  # scripts/ is not a package: found through the path above

__all__ = ["CHROMIUM", "FLAGS", "needs_chromium", "run_chromium"]

CHROMIUM = headless_chromium.find_chromium()
FLAGS = headless_chromium.FLAGS

#: The browser tests' mark: skipped where Chromium is missing, unless ``JACSERVE_REQUIRE_CHROMIUM`` is
#: set (``.ci/run`` sets it once it has installed Chromium): then they run, and fail without it.
needs_chromium = pytest.mark.skipif(
    not CHROMIUM and not os.environ.get("JACSERVE_REQUIRE_CHROMIUM"),
    reason="Chromium is not installed here (.ci/run installs it and requires this test)",
)


def run_chromium(*args: str, **limits) -> subprocess.CompletedProcess:
    """:func:`headless_chromium.run` with ``args`` on :data:`CHROMIUM`; ``limits`` as it takes them.

    Returns:
        The completed run (``stdout``, ``stderr`` as text); the test fails with what happened
        when no run succeeded.
    """
    assert CHROMIUM, "JACSERVE_REQUIRE_CHROMIUM is set but chromium is missing"
    try:
        return headless_chromium.run(CHROMIUM, *args, **limits)
    except headless_chromium.ChromiumError as exc:
        pytest.fail(str(exc))
