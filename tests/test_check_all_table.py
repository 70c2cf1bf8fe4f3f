"""The text table of ``jacserve check --all``: its "max err vs native" column is the worst error
between Pinocchio and the native code only; the finite-difference errors are a column of their own."""

from __future__ import annotations

import jacserve
from jacserve.cli import commands_batch
from jacserve.model.registry import find_entry
from jacserve.verify.crosscheck import check

from helpers import run_cli


def _table_row(out: str, model: str) -> list[str]:
    return next(line.split() for line in out.splitlines() if line.startswith(model + " "))


def test_check_all_native_column_is_the_native_error_only(capsys, monkeypatch):
    monkeypatch.setattr(commands_batch, "BUNDLED", (find_entry("planar-2r"),))
    monkeypatch.setattr(commands_batch, "EXAMPLE_ROBOT_DATA", ())
    code, out, _ = run_cli(capsys, "check", "--all", "--samples", "4")
    assert code == 0
    _, frames, samples, native, fd, status = _table_row(out, "planar-2r")
    # The same check, run here: its quantities read by what they compare.
    report = check(jacserve.load("planar-2r"), samples=4)
    vs_native = [q.max_abs_error for q in report.quantities if " vs native" in q.compared]
    vs_fd = [
        q.max_abs_error
        for q in report.quantities
        if "finite differences" in q.compared or "central" in q.compared
    ]
    assert len(vs_native) == 12 and len(vs_fd) == 3  # fk, 4 J, velocities, 2 statics, 4 J̇ | J, J̇, ∂w/∂q
    assert float(native) == float(f"{max(vs_native):.1e}")
    assert float(fd) == float(f"{max(vs_fd):.1e}")
    assert float(native) < 1e-13 < float(fd)  # round-off of the native code, not the FD truncation
    assert (frames, samples, status) == ("1", "4", "ok")
    header = next(line for line in out.splitlines() if line.startswith("model "))
    assert "max err vs native" in header and "max err vs finite differences" in header
