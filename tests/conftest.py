"""Shared by every test package."""

from __future__ import annotations

import pytest

import hiika


@pytest.fixture(scope="session", autouse=True)
def compiled_kernels() -> None:
    """The IK kernels compiled (or loaded from numba's cache) before any test runs.

    A cold compile takes 10-20 s; inside a test it would count against a request's deadline or
    a server's start-up wait. ``make install`` compiles them once; this loads them.
    """
    hiika.warm_up()
