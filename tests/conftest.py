"""Shared by every test package.

In CI (environment ``CI=true``, as ``.ci/run`` sets it) a skipped test is a failed test: CI
installs everything the suite needs, so a skip there means something is missing (a system
package, a shipped file) and the test it guards did not run. A test that skips while running
(``pytest.skip``, ``skipif``) is reported as failed, with the reason; a module skipped at
collection (``allow_module_level``, ``importorskip``) is listed at the end and fails the run.
Elsewhere skips stay skips, with their reasons in the summary (``-ra``).
"""

from __future__ import annotations

import os
from collections.abc import Generator
from typing import Any

import pytest

import hiika

#: Values of ``CI`` that turn skips into failures.
CI_VALUES = {"1", "true", "yes"}
#: Module-level skips seen during collection: (node id, reason).
_collection_skips: list[tuple[str, str]] = []


def in_ci() -> bool:
    """Whether this run is CI's (``CI=true``)."""
    return os.environ.get("CI", "").strip().lower() in CI_VALUES


def _skip_reason(report: pytest.CollectReport | pytest.TestReport) -> str:
    """The reason a skipped report gives (``path:line: reason`` for a skip's tuple)."""
    longrepr: Any = report.longrepr
    if isinstance(longrepr, tuple) and len(longrepr) == 3:
        path, line, reason = longrepr
        return f"{path}:{line}: {str(reason).removeprefix('Skipped: ')}"
    return str(longrepr)


def _ci_message(nodeid: str, reason: str) -> str:
    return (f"{nodeid} was skipped in CI (CI=true), where a skip is a failure: {reason}. "
            "CI installs what the tests need (.ci/run): a skip means it is missing.")  # fmt: skip


@pytest.hookimpl(wrapper=True)
def pytest_runtest_makereport(
    item: pytest.Item, call: pytest.CallInfo[None]
) -> Generator[None, pytest.TestReport, pytest.TestReport]:
    """In CI, a skipped test's report becomes a failure that names the test and the reason."""
    report = yield
    if in_ci() and report.skipped and not hasattr(report, "wasxfail"):
        report.outcome = "failed"
        report.longrepr = _ci_message(item.nodeid, _skip_reason(report))
    return report


def pytest_collectreport(report: pytest.CollectReport) -> None:
    """Remember a module skipped at collection (it has no test report of its own to fail)."""
    if report.skipped:
        _collection_skips.append((report.nodeid, _skip_reason(report)))


def pytest_terminal_summary(terminalreporter: Any) -> None:
    """In CI, list the modules skipped at collection, each a failure of the run."""
    if in_ci() and _collection_skips:
        terminalreporter.section("skipped in CI (CI=true): failures", sep="=", red=True)
        for nodeid, reason in _collection_skips:
            terminalreporter.line(_ci_message(nodeid, reason), red=True)


def pytest_sessionfinish(session: pytest.Session, exitstatus: int) -> None:
    """In CI, a module skipped at collection fails the run (exit status 1)."""
    if in_ci() and _collection_skips and exitstatus in (pytest.ExitCode.OK,
                                                        pytest.ExitCode.NO_TESTS_COLLECTED):
        session.exitstatus = pytest.ExitCode.TESTS_FAILED


@pytest.fixture(scope="session", autouse=True)
def compiled_kernels() -> None:
    """The IK kernels compiled (or loaded from numba's cache) before any test runs.

    A cold compile takes 10-20 s; inside a test it would count against a request's deadline or
    a server's start-up wait. ``make install`` compiles them once; this loads them.
    """
    hiika.warm_up()
