"""JUnit XML, the test report CI systems read (GitHub Actions, GitLab, Jenkins): one suite of cases.

The document is ``<testsuites>`` holding one ``<testsuite name tests failures errors time>`` whose
``<testcase name classname time>`` elements each carry a ``<failure message>`` when they failed
(the schema Jenkins' JUnit plugin and GitLab read).
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from xml.etree import ElementTree as ET

__all__ = ["JUnitCase", "junit_xml"]


@dataclass(frozen=True)
class JUnitCase:
    """One test case.

    Attributes:
        name: the case's name (e.g. ``jacobian @ tool0``).
        classname: its group (e.g. ``jacserve.regress.ur5``); CI systems group cases by it.
        passed: whether it passed.
        message: one line: the failure's reason, or what was checked.
        time_s: its duration [s].
    """

    name: str
    classname: str
    passed: bool
    message: str = ""
    time_s: float = 0.0


def junit_xml(suite: str, cases: Iterable[JUnitCase]) -> str:
    """The JUnit XML document of ``cases`` in one test suite named ``suite`` (UTF-8 text)."""
    cases = list(cases)
    failures = sum(not c.passed for c in cases)
    total = sum(c.time_s for c in cases)
    root = ET.Element("testsuites", name=suite, tests=str(len(cases)), failures=str(failures))
    root.set("errors", "0")
    root.set("time", f"{total:.6f}")
    ts = ET.SubElement(root, "testsuite", name=suite, tests=str(len(cases)), failures=str(failures))
    ts.set("errors", "0")
    ts.set("skipped", "0")
    ts.set("time", f"{total:.6f}")
    for case in cases:
        el = ET.SubElement(
            ts, "testcase", name=case.name, classname=case.classname, time=f"{case.time_s:.6f}"
        )
        if not case.passed:
            failure = ET.SubElement(el, "failure", message=case.message, type="AssertionError")
            failure.text = case.message
        elif case.message:
            ET.SubElement(el, "system-out").text = case.message
    ET.indent(root)
    return '<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, encoding="unicode") + "\n"
