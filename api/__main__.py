"""``python -m api --host H --port P``: run the service with uvicorn.

uvicorn runs its h11 protocol subclassed (:mod:`api.server`): a request head must arrive within
``HIIKA_HEADER_TIMEOUT_S``, and the server's own 400, 408 and 431 are problem+json. An idle
keep-alive connection is closed after 5 s (uvicorn's ``timeout_keep_alive``), a request head is
at most 16 KiB (h11's limit; more is a 431).
"""

from __future__ import annotations

import argparse
import signal
import sys

import uvicorn

from .app import create_app
from .logs import configure_logging
from .server import h11_protocol
from .settings import get_settings


def main(argv: list[str] | None = None) -> None:
    """Parse the command line and serve until SIGINT or SIGTERM."""
    settings = get_settings()
    parser = argparse.ArgumentParser(prog="python -m api", description=__doc__)
    parser.add_argument("--host", default=settings.host, help="address to bind (HIIKA_HOST)")
    parser.add_argument("--port", type=int, default=settings.port, help="port (HIIKA_PORT)")
    args = parser.parse_args(argv)
    configure_logging(settings.log_level, settings.log_json)
    # uvicorn drains on SIGTERM, then raises the signal again with the handler that was there
    # before it: the default one would end the process with status 143 (-15), which an init
    # (compose's init: true) or a supervisor reports as a failure. A drained stop exits 0.
    signal.signal(signal.SIGTERM, _exit_drained)
    uvicorn.run(
        create_app(settings),
        host=args.host,
        port=args.port,
        http=h11_protocol(settings.header_timeout_s),
        timeout_keep_alive=5,
        log_config=None,
        access_log=False,
        timeout_graceful_shutdown=10,
    )


def _exit_drained(signum: int, frame: object) -> None:
    """SIGTERM once uvicorn has drained and the lifespan has run to its end: exit 0."""
    sys.exit(0)


if __name__ == "__main__":
    main()
