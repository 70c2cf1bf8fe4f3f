"""Results show themselves: ``print`` gives the labelled table, notebooks HTML, pandas a DataFrame.

The numbers are checked against the seed arm's closed form (planar 2R, L1 = 0.5 m, L2 = 0.3 m).
"""

from __future__ import annotations

import re
import sys
from html.parser import HTMLParser

import numpy as np
import pytest

import jacserve
from jacserve.core.errors import JacserveError, MissingDependencyError
from jacserve.verify.crosscheck import check

from helpers import assert_close

Q = np.array([0.3, 0.9])


def closed_form_J(q) -> np.ndarray:
    """The planar 2R Jacobian, rows vx vy vz wx wy wz (conventional, base axes)."""
    t1, t12 = q[0], q[0] + q[1]
    x, y = 0.5 * np.cos(t1) + 0.3 * np.cos(t12), 0.5 * np.sin(t1) + 0.3 * np.sin(t12)
    J = np.zeros((6, 2))
    J[0], J[1], J[5] = [-y, -0.3 * np.sin(t12)], [x, 0.3 * np.cos(t12)], [1, 1]
    return J


@pytest.fixture(scope="module")
def arm():
    return jacserve.load("planar-2r")


def test_print_of_a_jacobian_is_its_labelled_matrix(arm):
    J = arm.jacobian(Q)
    text = str(J)
    assert "JacobianResult(" not in text
    title, header, rule, *rows = text.splitlines()
    assert "conventional form" in title and "expressed in base" in title and "reference point" in title
    assert header.split() == ["joint1", "joint2"] and set(rule.replace(" ", "")) == {"-"}
    assert [r.split()[0] for r in rows] == ["vx", "vy", "vz", "wx", "wy", "wz"]
    shown = np.array([[float(x) for x in r.split()[1:]] for r in rows])
    assert_close(shown, closed_form_J(Q), 1e-6, "printed J (6 significant digits)")
    assert " -0 " not in text + " " and "e-1" not in text  # round-off prints as 0


def test_ipython_pretty_printer_and_notebook_html_show_the_table(arm):
    J = arm.jacobian(Q)

    class Printer:
        out = ""

        def text(self, s):
            self.out += s

    p = Printer()
    J._repr_pretty_(p, False)
    assert p.out == str(J)

    class Cells(HTMLParser):
        def __init__(self):
            super().__init__()
            self.rows, self.caption, self._where = [], "", None

        def handle_starttag(self, tag, attrs):
            if tag == "tr":
                self.rows.append([])
            self._where = tag

        def handle_data(self, data):
            if self._where in ("td", "th") and self.rows:
                self.rows[-1].append(data)
            elif self._where == "caption":
                self.caption += data

    doc = Cells()
    doc.feed(J._repr_html_())
    assert "conventional form" in doc.caption
    body = doc.rows[1:]
    assert [r[0] for r in body] == ["vx", "vy", "vz", "wx", "wy", "wz"]
    assert_close(np.array([[float(x) for x in r[1:]] for r in body]), closed_form_J(Q), 1e-6, "HTML J")


def test_to_dataframe_keeps_labels_and_exact_numbers(arm):
    pytest.importorskip("pandas")
    df = arm.jacobian(Q).to_dataframe()
    assert list(df.index) == ["vx", "vy", "vz", "wx", "wy", "wz"] and list(df.columns) == ["joint1", "joint2"]
    assert_close(df.to_numpy(), closed_form_J(Q), 1e-15, "DataFrame J")
    st = arm.statics(Q, [1.0, 2.0, 0, 0, 0, 0], gravity=True).to_dataframe()
    assert list(st.columns) == ["tau", "gravity_tau"] and st.index.name == "joint"
    assert_close(st["tau"].to_numpy(), closed_form_J(Q).T @ [1, 2, 0, 0, 0, 0], 1e-15, "τ = Jᵀ F")
    assert_close(st["gravity_tau"].to_numpy(), [0, 0], 0.0, "axes along gravity")


def test_to_dataframe_without_pandas_is_a_one_line_error(arm, monkeypatch):
    monkeypatch.setitem(sys.modules, "pandas", None)  # `import pandas` now raises ImportError
    with pytest.raises(MissingDependencyError) as exc:
        arm.jacobian(Q).to_dataframe()
    assert isinstance(exc.value, JacserveError) and "\n" not in str(exc.value)
    assert "jacserve[pandas]" in str(exc.value)


def test_other_results_print_their_tables(arm):
    v = str(arm.velocity(Q, [0.1, 0.2]))
    twist = closed_form_J(Q) @ [0.1, 0.2]
    rows = {line.split()[0]: line.split()[1:] for line in v.splitlines()[3:9]}
    assert_close([float(rows[r][0]) for r in ("vx", "vy", "wz")], twist[[0, 1, 5]], 1e-6, "twist")
    assert rows["vx"][1] == "m/s" and rows["wz"][1] == "rad/s"
    s = str(arm.singularity([0.3, 0.0]))
    assert re.search(r"kind\s+boundary", s) and re.search(r"rank\s+1", s)
    report = check(arm, samples=2, seed=0)
    text = str(report)
    for q in report.quantities:  # residuals in scientific notation: round-off stays visible
        line = next(x for x in text.splitlines() if x.startswith(q.name + " "))
        assert f"{q.max_abs_error:.2e}" in line
    assert any(0 < q.max_abs_error < 1e-12 for q in report.quantities)
    from jacserve.usecases.analyze import analyze

    summary = str(analyze(arm, Q))
    assert "analysis at q" in summary and "verified" in summary
