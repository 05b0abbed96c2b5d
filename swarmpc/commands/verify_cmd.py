"""``swarmpc verify DIR [--json FILE]``: certify a result directory (see ``framework.verify``)."""

from __future__ import annotations

from typing import Any

from swarmpc.framework.analysis.verify import verify_result, write_certificate


def cmd_verify(args: Any) -> int:
    """Verify ``args.directory``, print the certificate, optionally write it as JSON.

    Returns 0 when every check passes, 1 when one fails; a user error (missing or malformed
    directory) raises ConfigurationError, which the CLI maps to one line and exit code 2.
    """
    certificate = verify_result(args.directory)
    print(certificate.text())
    if args.json:
        write_certificate(certificate, args.json)
    return 0 if certificate.passed else 1
