"""requirements/*.lock against pyproject.toml: every requirement pinned, in range, with hashes.

The locks are what the image and ``make install`` install (``pip install --require-hashes``);
``make lock`` writes them. A requirement added to pyproject.toml without ``make lock`` fails here.
"""

from __future__ import annotations

import re
import tomllib
from pathlib import Path

import pytest
from packaging.requirements import Requirement
from packaging.utils import canonicalize_name

ROOT = Path(__file__).resolve().parents[2]
PYPROJECT = tomllib.loads((ROOT / "pyproject.toml").read_text())
LOCKS = ("runtime", "dev", "build")


def _pins(name: str) -> dict[str, tuple[str, list[str]]]:
    """{canonical name: (version, sha256 hashes)} of requirements/<name>.lock."""
    text = (ROOT / "requirements" / f"{name}.lock").read_text()
    entries = re.split(r"\n(?=[A-Za-z0-9])", "\n".join(
        line for line in text.splitlines() if not line.lstrip().startswith("#")))  # fmt: skip
    pins = {}
    for entry in entries:
        m = re.match(r"([A-Za-z0-9_.\-]+)==(\S+?)\s*(?:\\|$)", entry)
        if m:
            hashes = re.findall(r"--hash=sha256:([0-9a-f]{64})", entry)
            pins[canonicalize_name(m[1])] = (m[2], hashes)
    return pins


def _requirements(group: str) -> list[Requirement]:
    project = PYPROJECT["project"]
    if group == "runtime":
        raw = project["dependencies"]
    elif group == "dev":
        raw = project["dependencies"] + project["optional-dependencies"]["dev"]
    else:
        raw = PYPROJECT["build-system"]["requires"]
    return [Requirement(r) for r in raw]


@pytest.mark.parametrize("group", LOCKS)
def test_every_requirement_is_pinned_within_its_range_with_hashes(group: str) -> None:
    pins = _pins(group)
    assert pins
    for req in _requirements(group):
        name = canonicalize_name(req.name)
        assert name in pins, f"{req} is not in requirements/{group}.lock: run make lock"
        version, _ = pins[name]
        assert req.specifier.contains(version, prereleases=True), (req, version)
    assert all(hashes for _, hashes in pins.values()), "pip --require-hashes needs every hash"


def test_the_dev_lock_keeps_the_runtime_versions() -> None:
    # The tests run against the versions the image installs.
    dev = _pins("dev")
    for name, (version, _) in _pins("runtime").items():
        assert dev.get(name, (None,))[0] == version, name


def test_no_gpu_stack_in_the_locks() -> None:
    for group in LOCKS:
        names = set(_pins(group))
        assert not {n for n in names if n.startswith(("nvidia-", "torch", "cuda"))}, group
