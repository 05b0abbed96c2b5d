"""``python -m swarmpc.validation ARGS``: the same as ``swarmpc validate ARGS``."""

from __future__ import annotations

import sys
from collections.abc import Sequence

from swarmpc.cli import main as swarmpc_main


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``swarmpc validate`` with ``argv`` (default: the command line); the exit code."""
    return swarmpc_main(["validate", *(sys.argv[1:] if argv is None else argv)])


if __name__ == "__main__":
    sys.exit(main())
