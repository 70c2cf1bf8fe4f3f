"""Regenerate the README's screenshots in docs/img from the current code (``make screenshots``).

* ``docs/img/report.png``: the top of the report of ``jacserve analyze planar-2r --q 0.3,0.9
  --qdot 0.1,0.2 --report …`` (the pose and the 3D view), as headless Chromium draws it;
* ``docs/img/report_ur5.png`` and ``docs/img/report_panda.png``: the same for the UR5 and the
  Panda of example-robot-data, their meshes drawn;
* ``docs/img/view.png``: ``jacserve view ur5 --q 0.1,-1.0,1.2,-0.3,0,0.2`` at its wrist singularity
  (q5 = 0: rank 5, condition number ∞), its meshes drawn, served on a free loopback port and shot
  once its page has asked the server for the arm and filled its readouts.

Each shot is checked before it is written: the view's readouts must show the singularity (the
page's DOM, dumped by the same browser), so a screenshot of a broken page is never committed.
Needs a ``chromium`` (or ``chromium-browser``) command; nothing is fetched from the network. Run
from the checkout: ``python scripts/make_screenshots.py [--out DIR] [--only report|view]``.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import re
import signal
import socket
import subprocess
import sys
import tempfile
import time
import urllib.request
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "scripts"))  # its sibling, also when loaded from a file by the tests

import headless_chromium  # noqa: E402  (the one bounded Chromium runner, shared with the tests)

#: The shots: name -> (window size [px], the command the README shows for it).
SHOTS = {
    "report": ((1000, 1150), ["analyze", "planar-2r", "--q", "0.3,0.9", "--qdot", "0.1,0.2"]),
    "report_ur5": ((1000, 1150), ["analyze", "ur5", "--q", "0.1,-1.0,1.2,-0.3,0.8,0.2"]),
    "report_panda": ((1000, 1150), ["analyze", "panda", "--q", "0,-0.5,0,-2.0,0,1.6,0.8"]),
    "view": ((1200, 700), ["view", "ur5", "--q", "0.1,-1.0,1.2,-0.3,0,0.2"]),
}
#: What the view's readouts must show at its wrist singularity before the shot is kept.
VIEW_READOUTS = {"rank": "5", "singular": "yes", "condition_number": "∞", "kind": "interior"}


def _env() -> dict[str, str]:
    """The environment of the jacserve subprocesses: this checkout's sources first."""
    path = os.pathsep.join(p for p in (str(REPO / "src"), os.environ.get("PYTHONPATH", "")) if p)
    return {**os.environ, "PYTHONPATH": path}


def _browser(chromium: str, size: tuple[int, int], *args: str) -> subprocess.CompletedProcess:
    """Headless Chromium on a local page (``args``: what to do and the URL) in a ``size`` window.

    Bounded in time by :func:`headless_chromium.run` (a :class:`RuntimeError` says what happened).
    """
    return headless_chromium.run(chromium, f"--window-size={size[0]},{size[1]}", *args)


def _free_port() -> int:
    """A TCP port free on loopback now."""
    with socket.create_server(("127.0.0.1", 0)) as s:
        return int(s.getsockname()[1])


def shoot_report(chromium: str, out: Path, work: Path, name: str = "report") -> str:
    """``NAME.png``: the report of the shot's command, its top as a browser shows it."""
    size, argv = SHOTS[name]
    page = work / f"{name}.html"
    subprocess.run(
        [sys.executable, "-m", "jacserve", *argv, "--report", str(page)],
        env=_env(),
        check=True,
        capture_output=True,
        timeout=600,
    )
    _browser(chromium, size, f"--screenshot={out}", page.as_uri())
    return f"{out}: {' '.join(['jacserve', *argv])} --report …, top {size[0]}×{size[1]} px"


@contextlib.contextmanager
def _served(argv: list[str]):
    """``jacserve view`` on a free loopback port until the block ends; yields its URL."""
    port = _free_port()
    command = [sys.executable, "-m", "jacserve", *argv, "--port", str(port)]
    proc = subprocess.Popen(command, env=_env(), stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    url = f"http://127.0.0.1:{port}/"
    try:
        deadline = time.monotonic() + 120
        while True:  # bounded wait for the page to answer
            if proc.poll() is not None:
                raise RuntimeError(f"jacserve view stopped: {proc.stderr.read().decode().strip()}")
            try:
                with urllib.request.urlopen(url, timeout=2):
                    break
            except OSError:
                if time.monotonic() > deadline:
                    raise RuntimeError("jacserve view did not answer within 120 s") from None
                time.sleep(0.3)
        yield url
    finally:
        if proc.poll() is None:
            proc.send_signal(signal.SIGINT)
            try:
                proc.wait(timeout=30)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait(timeout=30)


def readouts(dom: str) -> dict[str, str]:
    """The view page's readouts (``<td id="r-KEY">VALUE</td>``) from its dumped DOM."""
    return dict(re.findall(r'<td id="r-(\w+)"[^>]*>([^<]*)</td>', dom))


def shoot_view(chromium: str, out: Path, work: Path) -> str:
    """``view.png``: the live page at the UR5's wrist singularity, once it shows ∞ and rank 5."""
    size, argv = SHOTS["view"]
    with _served(argv) as url:
        dom = _browser(chromium, size, "--dump-dom", url).stdout
        shown = readouts(dom)
        wrong = {k: shown.get(k) for k, v in VIEW_READOUTS.items() if shown.get(k) != v}
        if wrong:
            raise RuntimeError(f"the view does not show the singularity: {wrong} (expected {VIEW_READOUTS})")
        _browser(chromium, size, f"--screenshot={out}", url)
    return f"{out}: {' '.join(['jacserve', *argv])}, {size[0]}×{size[1]} px; readouts {shown}"


def main(argv: list[str] | None = None) -> int:
    """Shoot every screenshot (or ``--only`` those) into ``--out``; 0 when all were written."""
    parser = argparse.ArgumentParser(description="Regenerate docs/img's screenshots with headless Chromium.")
    parser.add_argument("--out", type=Path, default=REPO / "docs" / "img", help="folder (default docs/img)")
    parser.add_argument("--only", choices=sorted(SHOTS), action="append", help="one shot (repeatable)")
    args = parser.parse_args(argv)
    chromium = headless_chromium.find_chromium()
    if chromium is None:
        sys.stderr.write(
            "make_screenshots: needs chromium (Debian: apt-get install chromium; "
            "Ubuntu: apt-get install chromium-browser)\n"
        )
        return 2
    if not args.out.is_dir():
        sys.stderr.write(f"make_screenshots: --out {args.out} is not a folder\n")
        return 2
    shots = {
        "report": shoot_report,
        "report_ur5": lambda c, o, w: shoot_report(c, o, w, "report_ur5"),
        "report_panda": lambda c, o, w: shoot_report(c, o, w, "report_panda"),
        "view": shoot_view,
    }
    with tempfile.TemporaryDirectory(prefix="jacserve-shots-") as tmp:
        for name in args.only or sorted(SHOTS):
            try:
                print(shots[name](chromium, args.out / f"{name}.png", Path(tmp)))
            except (RuntimeError, subprocess.SubprocessError) as exc:
                sys.stderr.write(f"make_screenshots: {name}: {exc}\n")
                return 1
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
