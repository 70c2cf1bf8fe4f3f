"""Headless Chromium for the browser tests: the runner of ``scripts/headless_chromium.py``, bounded in
time (its docstring says how and why), with a failure that fails the test instead of an exception."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "scripts"))

import headless_chromium  # scripts/ is not a package: found through the path above

__all__ = ["CHROMIUM", "FLAGS", "run_chromium"]

CHROMIUM = headless_chromium.find_chromium()
FLAGS = headless_chromium.FLAGS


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
