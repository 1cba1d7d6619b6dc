"""docker/nginx.conf accepted by ``nginx -t`` (Debian's nginx, when installed).

Outside compose the upstream name ``planner`` does not resolve, and nginx resolves it while
testing the file: the copy under test points it at 127.0.0.1 instead, nothing else changed.
"""

from __future__ import annotations

import os
import shutil
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
NGINX_CONF = ROOT / "docker" / "nginx.conf"


def test_nginx_accepts_the_config(tmp_path: Path) -> None:
    exe = shutil.which("nginx", path=f"{os.environ.get('PATH', '')}:/usr/sbin")
    if exe is None:
        pytest.skip("nginx is not installed (apt-get install nginx-light): nginx.conf not tested")
    text = NGINX_CONF.read_text()
    assert "server planner:8000;" in text and "least_conn;" in text
    conf = tmp_path / "nginx.conf"
    conf.write_text(text.replace("server planner:8000;", "server 127.0.0.1:8000;"))
    proc = subprocess.run([exe, "-t", "-q", "-e", "stderr", "-p", str(tmp_path), "-c", str(conf)],
                          capture_output=True, text=True, timeout=30)  # fmt: skip
    assert proc.returncode == 0, proc.stderr
