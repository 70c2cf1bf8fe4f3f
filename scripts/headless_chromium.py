"""Headless Chromium on a local page, bounded in time: the one runner of the screenshots and the tests.

Used by ``scripts/make_screenshots.py`` and by the browser tests (``tests/chromium_support.py``).

Why it is bounded this way: with ``--virtual-time-budget`` alone, headless Chromium never ends when
the budget runs out before the page has finished loading (measured here: the live view of the UR5,
whose page loads plotly.js from its server and then asks it for the arm, never returned within 400 s
with a 1 s or 3 s budget, and returned in 6 s with 15 s). On a loaded machine 15 s of virtual time
can run out first, and the run hung. A budget is nearly free when the page finishes early (virtual
time runs ahead while the page is idle: the UR5 live view took 4.0-4.9 s with 60 s as with 15 s), so
the budget is 60 s by default. And each run:

* gets its own ``--user-data-dir`` (a fresh temporary folder, removed afterwards);
* has a real-time cap inside Chromium (``--timeout``: it stops loading and does what it was asked),
  and a subprocess timeout above it that kills Chromium's whole process group;
* is tried once more when it was killed or Chromium itself failed (an external cause, e.g. a
  starved machine), and then raises :class:`ChromiumError` saying what happened, with Chromium's
  last lines of stderr, never a hang.
"""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import tempfile
import time

__all__ = ["FLAGS", "ChromiumError", "find_chromium", "run"]

#: The flags of every run (``--no-sandbox``: root only, where Chromium refuses its sandbox).
FLAGS = [
    "--headless",
    *(["--no-sandbox"] if hasattr(os, "geteuid") and os.geteuid() == 0 else []),
    "--disable-gpu",
    "--enable-unsafe-swiftshader",  # software WebGL for the 3D view, without the deprecation path
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--hide-scrollbars",
]


class ChromiumError(RuntimeError):
    """No run of headless Chromium finished; the message says what happened to each."""


def find_chromium() -> str | None:
    """The Chromium command on PATH, if any."""
    return shutil.which("chromium") or shutil.which("chromium-browser")


def _kill_group(proc: subprocess.Popen) -> None:
    """Kill ``proc``'s process group (Chromium's zygotes, renderers and GPU process with it)."""
    try:
        os.killpg(proc.pid, signal.SIGKILL)
    except ProcessLookupError:
        pass
    proc.wait(timeout=30)


def _once(command: list[str], timeout: float) -> tuple[int | None, str, str, float]:
    """One run: (exit status or None when killed, stdout, stderr, seconds)."""
    start = time.monotonic()
    proc = subprocess.Popen(
        command,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        stdin=subprocess.DEVNULL,
        text=True,
        start_new_session=True,  # its own process group: killed whole, nothing left behind
    )
    try:
        out, err = proc.communicate(timeout=timeout)
        return proc.returncode, out, err, time.monotonic() - start
    except subprocess.TimeoutExpired:
        _kill_group(proc)
        out, err = proc.communicate()
        return None, out or "", err or "", time.monotonic() - start
    finally:
        if proc.poll() is None:
            _kill_group(proc)
        else:  # the browser ended: end what it may have left in its group
            try:
                os.killpg(proc.pid, signal.SIGKILL)
            except ProcessLookupError:
                pass


def run(
    chromium: str,
    *args: str,
    budget_ms: int = 60000,
    cap_ms: int = 90000,
    timeout: float = 150,
    tries: int = 2,
) -> subprocess.CompletedProcess:
    """Headless ``chromium`` with ``args`` (what to do and the URL), bounded in time (module docstring).

    Args:
        chromium: the browser's command (:func:`find_chromium`).
        args: e.g. ``"--window-size=W,H", "--screenshot=PATH", URL`` or ``"--dump-dom", URL``.
        budget_ms: the virtual time [ms] the page gets to draw and ask its server.
        cap_ms: Chromium's own real-time cap [ms] (``--timeout``).
        timeout: the subprocess's real-time limit [s]; Chromium's process group is killed past it.
        tries: runs at most (a second one only after a kill or a failing exit status).

    Returns:
        The completed run (``stdout``, ``stderr`` as text).

    Raises:
        ChromiumError: no run succeeded; the message says what happened to each.
    """
    what = []
    for attempt in range(1, tries + 1):
        with tempfile.TemporaryDirectory(prefix="jacserve-chromium-") as profile:
            command = [
                chromium,
                *FLAGS,
                f"--user-data-dir={profile}",
                f"--virtual-time-budget={budget_ms}",
                f"--timeout={cap_ms}",
                *args,
            ]
            code, out, err, seconds = _once(command, timeout)
        if code == 0:
            return subprocess.CompletedProcess(command, 0, out, err)
        tail = " | ".join(line for line in err.splitlines()[-4:] if "dbus" not in line)
        state = f"killed after {seconds:.0f} s (limit {timeout:.0f} s)" if code is None else f"exit {code}"
        what.append(f"try {attempt}: {state}; stderr: {tail}")
    raise ChromiumError(f"headless Chromium did not finish {args[-1]}: " + "; ".join(what))
