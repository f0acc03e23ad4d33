"""Tracebacks of a controller's errors, for the one debugging it.

A run reports a controller that raised in one line (what and when: the failure, exit code 3),
and a controller that fails to start in one line (exit code 2). With the environment variable
``FLATLOOPS_DEBUG=1`` (the command line's ``--debug`` sets it, so that the suite's workers see
it too) flatloops also prints the full traceback of each such error on standard error, where it
is caught, in whichever process the controller ran.
"""

from __future__ import annotations

import os
import sys
import traceback

ENVIRONMENT = "FLATLOOPS_DEBUG"


def enabled() -> bool:
    """Whether tracebacks are asked for (``FLATLOOPS_DEBUG`` set to anything but ``""`` or ``0``)."""
    return os.environ.get(ENVIRONMENT, "") not in ("", "0")


def show(exc: BaseException, where: str) -> None:
    """Print ``exc``'s traceback on standard error when :func:`enabled`; ``where``: what raised."""
    if enabled():
        text = "".join(traceback.format_exception(type(exc), exc, exc.__traceback__))
        sys.stderr.write(f"flatloops: {where} ({ENVIRONMENT}=1):\n{text}")
        sys.stderr.flush()
