"""docker/compose.yaml: its structure (always), and Debian's ``docker-compose config`` (when
installed), which validates the file against the Compose schema without a Docker daemon."""

from __future__ import annotations

import os
import re
import shutil
import subprocess
from pathlib import Path
from typing import Any

import pytest

from api import Settings

yaml = pytest.importorskip("yaml", reason="PyYAML is not installed: compose file not parsed")

ROOT = Path(__file__).resolve().parents[2]
COMPOSE = ROOT / "docker" / "compose.yaml"
DOCKERFILE = ROOT / "docker" / "Dockerfile"


@pytest.fixture(scope="module")
def compose() -> dict[str, Any]:
    """The compose file as data."""
    return yaml.safe_load(COMPOSE.read_text())


def test_no_top_level_name_key(compose: dict[str, Any]) -> None:
    # docker-compose 1.29 (Debian's) rejects it; the project name comes from the directory.
    assert "name" not in compose


def test_planner_is_replicated_bounded_read_only_and_health_checked(
    compose: dict[str, Any],
) -> None:
    p = compose["services"]["planner"]
    assert p["deploy"]["replicas"] >= 2
    limits = p["deploy"]["resources"]["limits"]
    assert float(limits["cpus"]) > 0 and limits["memory"]
    assert p["read_only"] is True and any(t.startswith("/tmp") for t in p["tmpfs"])
    assert p["restart"] in ("always", "unless-stopped", "on-failure")
    assert "/readyz" in " ".join(p["healthcheck"]["test"])
    assert "ports" not in p, "replicas are reached through nginx only"
    assert p["build"]["dockerfile"] == "docker/Dockerfile"


def test_every_planner_setting_is_a_real_setting(compose: dict[str, Any]) -> None:
    env = compose["services"]["planner"]["environment"]
    fields = {f"HIIKA_{name.upper()}" for name in Settings.model_fields}
    assert set(env) <= fields, set(env) - fields
    assert "HIIKA_WORKERS" in env


def test_nginx_fronts_the_healthy_replicas(compose: dict[str, Any]) -> None:
    n = compose["services"]["nginx"]
    assert n["depends_on"]["planner"]["condition"] == "service_healthy"
    assert any(v.startswith("./nginx.conf:") for v in n["volumes"])
    assert (COMPOSE.parent / "nginx.conf").is_file()
    assert n["read_only"] is True and n["restart"] in ("always", "unless-stopped")
    assert n["deploy"]["resources"]["limits"]["memory"]


def test_docker_compose_accepts_the_file() -> None:
    exe = shutil.which("docker-compose")
    if exe is None:
        pytest.skip("docker-compose is not installed (apt-get install docker-compose): "
                    "compose file not validated against the Compose schema")  # fmt: skip
    # Without HIIKA_* from this environment, the file's own defaults are what is resolved.
    env = {k: v for k, v in os.environ.items() if not k.startswith("HIIKA_")}
    proc = subprocess.run([exe, "-f", str(COMPOSE), "config"], capture_output=True, text=True,
                          timeout=60, env=env)  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    out = proc.stdout
    resolved = yaml.safe_load(out)
    assert resolved["services"]["planner"]["environment"]["HIIKA_WORKERS"] == "2"


def test_compiled_kernels_cache_on_a_writable_tmpfs(compose: dict[str, Any]) -> None:
    # The root file system is read-only: numba's cache must be on the planner's tmpfs.
    text = re.sub(r"\\\n", " ", DOCKERFILE.read_text())
    m = re.search(r"NUMBA_CACHE_DIR=(\S+)", text)
    assert m, "the Dockerfile sets no NUMBA_CACHE_DIR"
    mounts = [t.split(":")[0] for t in compose["services"]["planner"]["tmpfs"]]
    assert any(m.group(1).startswith(mount.rstrip("/") + "/") for mount in mounts)
