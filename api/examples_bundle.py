"""``python -m api.examples_bundle``: rewrite ``api/static/examples.json`` from ``examples/*.json``.

Run it after changing a request file of ``examples/``; ``tests/api/test_api_examples.py`` fails
until the two agree.
"""

from __future__ import annotations

import json
import sys

from .examples import BUNDLE, SOURCE_DIR, make_bundle


def main() -> None:
    """Write the bundle; exit with an error when there is no request file."""
    bundle = make_bundle()
    if not bundle:
        raise SystemExit(f"no request files in {SOURCE_DIR}")
    BUNDLE.write_text(json.dumps(bundle, indent=1) + "\n")
    sys.stderr.write(f"wrote {len(bundle)} examples to {BUNDLE}\n")


if __name__ == "__main__":
    main()
