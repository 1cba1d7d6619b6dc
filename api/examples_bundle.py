"""``python -m api.examples_bundle``: rewrite ``api/static/examples.json`` from ``examples/*.json``.

Run it after changing a request file of ``examples/`` (``make examples-bundle``);
``tests/api/test_api_web.py`` fails until the two agree, and ``tests/test_entry_points.py``
until this command writes the shipped file byte for byte. ``-o PATH`` writes elsewhere.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from .examples import BUNDLE, SOURCE_DIR, make_bundle


def main(argv: list[str] | None = None) -> None:
    """Write the bundle; exit with an error when there is no request file."""
    ap = argparse.ArgumentParser(prog="python -m api.examples_bundle",
                                 description=__doc__.split("\n")[0])  # fmt: skip
    ap.add_argument("-o", "--output", type=Path, default=BUNDLE,
                    help=f"file to write (default: {BUNDLE})")  # fmt: skip
    args = ap.parse_args(argv)
    bundle = make_bundle()
    if not bundle:
        raise SystemExit(f"no request files in {SOURCE_DIR}")
    args.output.write_text(json.dumps(bundle, indent=1) + "\n")
    sys.stderr.write(f"wrote {len(bundle)} examples to {args.output}\n")


if __name__ == "__main__":
    main()
