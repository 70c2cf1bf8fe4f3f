"""The ``jacserve_snapshot`` fixture's object: a model checked against its golden snapshot.

``jacserve_snapshot.check(MODEL, frames=…, samples=…)`` recomputes every quantity of a golden
(:mod:`jacserve.verify.snapshot`) on MODEL and compares (:func:`jacserve.verify.regress.compare`,
with its per-quantity tolerances). The golden lives next to the test, stored by pytest-regressions
(its ``file_regression`` fixture, on pytest-datadir's data folder): for ``tests/test_arm.py::test_ur5``
it is ``tests/test_arm/test_ur5.npz`` (a parametrized test's id is part of the name, ``[`` and
``]`` and other non-word characters as ``_``; a second check in one test names itself,
``name="left"`` -> ``test_ur5__left.npz``).

* No golden: the test fails with one line that says to run ``pytest --jacserve-update``.
* ``pytest --jacserve-update``: every check whose golden is missing or fails is recorded anew
  (the model's snapshot now, with the check's frames, rows, samples and seed) and that test fails
  with the golden's path, as pytest-regressions' ``--force-regen`` does: a run that rewrote a
  golden is never green by itself; the next run checks against it. A passing golden is left alone.
* A failure shows regress's table (the worst error per quantity and frame, and where) and, when
  the model changed, the joints that changed and by how much.
"""

from __future__ import annotations

import os
import re
import tempfile
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import pytest

if TYPE_CHECKING:
    from ..core.results import RegressReport

__all__ = ["DEFAULT_SAMPLES", "UPDATE_OPTION", "JacserveSnapshot", "golden_basename"]

#: The pytest flag that rewrites goldens.
UPDATE_OPTION = "--jacserve-update"
#: Seeded configurations a fixture's golden records by default (goldens live in the repository:
#: small files; ``jacserve snapshot`` records 256).
DEFAULT_SAMPLES = 32
#: The goldens' file extension (an ``.npz`` with a JSON header: docs/snapshot-format.md).
EXTENSION = ".npz"
_REGRESSIONS_HINT = (
    "jacserve_snapshot stores its goldens with pytest-regressions: pip install 'jacserve[testing]'"
)


def golden_basename(node_name: str, name: str | None = None) -> str:
    """The golden's file name without extension: the test's name, non-word characters as ``_``.

    pytest-regressions' own rule, so that the file is where its other fixtures would put it.
    """
    base = re.sub(r"\W", "_", node_name)
    return base if name is None else base + "__" + re.sub(r"\W", "_", name)


class JacserveSnapshot:
    """What ``jacserve_snapshot`` gives a test: :meth:`check` a model against its golden."""

    def __init__(self, request: pytest.FixtureRequest) -> None:
        """Bind to one test (its name, its folder, the session's ``--jacserve-update``)."""
        self._request = request
        self._used: set[str] = set()

    @property
    def update(self) -> bool:
        """Whether this session rewrites missing and failing goldens (``--jacserve-update``)."""
        return bool(self._request.config.getoption("jacserve_update"))

    def golden_path(self, name: str | None = None) -> Path:
        """This test's golden (its check ``name``'s): in pytest-datadir's folder beside the test module."""
        __tracebackhide__ = True
        folder = Path(self._file_regression().original_datadir)  # tests/test_arm/ for tests/test_arm.py
        return folder / (golden_basename(self._request.node.name, name) + EXTENSION)

    def check(
        self,
        model: Any,
        *,
        frames: Sequence[str] | None = None,
        rows: str | Sequence[str] | None = None,
        samples: int = DEFAULT_SAMPLES,
        seed: int = 0,
        tolerances: Mapping[str, float] | None = None,
        name: str | None = None,
        **load_options: Any,
    ) -> RegressReport:
        """Compare ``model`` with this test's golden; fail the test with regress's table if it differs.

        Args:
            model: a :class:`~jacserve.Robot`, or a MODEL spec for :func:`jacserve.load`: a path
                (relative to the test module's folder when a file is there, else as given) or a
                bundled or example-robot-data name (``"ur5"``).
            frames: the frames to record (default the model's end-effector frame).
            rows: the task rows of the singular values, manipulability and capacity (default the model's).
            samples: seeded configurations recorded in a new golden (besides the neutral one, the
                joint-limit corners and the singular configurations found).
            seed: the seed of those configurations and of the joint rates of J̇.
            tolerances: ``{quantity: scaled tolerance}`` overriding regress's defaults.
            name: tells apart several checks in one test (each its own golden).
            **load_options: passed to :func:`jacserve.load` (``frame``, ``lock``, ``xacro_args``, …).

        Returns:
            The :class:`~jacserve.core.results.RegressReport` of the passing comparison.
        """
        __tracebackhide__ = True
        from ..core.errors import JacserveError

        key = golden_basename(self._request.node.name, name)
        if key in self._used:
            pytest.fail(f"jacserve_snapshot.check ran twice as {key}: give each check its own name=")
        self._used.add(key)
        golden = self.golden_path(name)
        if not golden.is_file() and not self.update and not self._regenerating():
            pytest.fail(
                f"no jacserve golden {self._shown(golden)}: run pytest {UPDATE_OPTION} to record it",
                pytrace=False,
            )
        try:
            robot = self._robot(model, load_options)
            contents = _recorded_bytes(robot, frames, rows, samples, seed, self._command())
            return self._compare(robot, contents, key, golden, tolerances)
        except JacserveError as exc:  # a bad model, frame or option: its one line
            pytest.fail(f"jacserve_snapshot: {exc}", pytrace=False)

    def _compare(
        self, robot: Any, contents: bytes, key: str, golden: Path, tolerances: Mapping[str, float] | None
    ) -> RegressReport:
        """Hand the golden to pytest-regressions, with regress's comparison as its ``check_fn``."""
        __tracebackhide__ = True
        from ..core.errors import JacserveError
        from ..verify import regress
        from ..verify import snapshot as snapshots

        shown = self._shown(golden)
        outcome: dict[str, Any] = {}

        def compared() -> RegressReport:  # the golden itself (pytest-regressions hands a copy)
            return regress.compare(snapshots.load(golden), robot, tolerances=tolerances, name=shown)

        def check_fn(obtained: Path, expected: Path) -> None:
            __tracebackhide__ = True
            try:
                outcome["report"] = report = compared()
            except JacserveError as exc:  # an unreadable golden, or one of another model: rewritable
                outcome["message"] = "jacserve golden " + str(exc).replace(str(golden), shown)
                raise AssertionError(outcome["message"]) from None
            if not report.passed:
                outcome["message"] = failure_message(report)
                raise AssertionError(outcome["message"])

        files = self._file_regression()
        files.force_regen = self.update
        failure = None
        try:
            files.check(contents, binary=True, extension=EXTENSION, basename=key, check_fn=check_fn)
        except pytest.fail.Exception:  # pytest-regressions wrote the golden (and fails, saying where)
            written = "rewrote" if "message" in outcome else "recorded"
            why = outcome.get("report", outcome.get("message"))  # what the old golden said, if any
            flag = UPDATE_OPTION if self.update else "--force-regen"
            lines = [f"{flag} {written} the jacserve golden {shown}; the next run checks it"]
            failure = "\n".join([*lines, *([f"the golden it replaced: {why}"] if why else [])])
        except AssertionError:  # check_fn's: its message alone, without pytest-regressions' frames
            if "message" not in outcome:
                raise
            failure = outcome["message"]
        if failure is not None:  # outside the except clauses: no chained exception in the report
            pytest.fail(failure, pytrace=False)
        if "report" not in outcome:  # written without a comparison (pytest-regressions' --regen-all)
            outcome["report"] = compared()
        return outcome["report"]

    def _file_regression(self) -> Any:
        """pytest-regressions' ``file_regression`` fixture of this test (one line if it is missing)."""
        __tracebackhide__ = True
        try:
            return self._request.getfixturevalue("file_regression")
        except pytest.FixtureLookupError:
            pytest.fail(_REGRESSIONS_HINT, pytrace=False)

    def _regenerating(self) -> bool:
        """pytest-regressions' own ``--force-regen`` / ``--regen-all``, when it is installed."""
        options = self._request.config.option
        return bool(getattr(options, "force_regen", False) or getattr(options, "regen_all", False))

    def _robot(self, model: Any, load_options: Mapping[str, Any]) -> Any:
        """A Robot: ``model`` itself, or :func:`jacserve.load` of its spec (paths from the test's folder)."""
        if not isinstance(model, str | os.PathLike):
            return model
        import jacserve

        beside = Path(self._request.path).parent / model
        return jacserve.load(str(beside) if beside.is_file() else str(model), **load_options)

    def _command(self) -> str:
        """What recorded the golden, for its header: ``pytest tests/test_arm.py::test_ur5``."""
        return f"pytest {self._request.node.nodeid}"

    def _shown(self, path: Path) -> str:
        """A path as the messages show it: relative to the pytest root when under it."""
        try:
            return Path(path).relative_to(self._request.config.rootpath).as_posix()
        except ValueError:
            return str(path)


def _recorded_bytes(robot: Any, frames: Any, rows: Any, samples: int, seed: int, command: str) -> bytes:
    """The golden of ``robot`` now, as the bytes :func:`jacserve.verify.snapshot.save` writes."""
    from ..verify import snapshot as snapshots

    recorded = snapshots.record(robot, frames=frames, rows=rows, samples=samples, seed=seed, command=command)
    with tempfile.TemporaryDirectory(prefix="jacserve-golden-") as folder:
        return snapshots.save(recorded, Path(folder) / f"golden{EXTENSION}").read_bytes()


def failure_message(report: RegressReport) -> str:
    """A failed comparison in words: regress's table (with the model's changes), then what to do."""
    return f"{report}\nif the change is intended, pytest {UPDATE_OPTION} rewrites the golden"
