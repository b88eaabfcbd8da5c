"""Optional dependencies imported without their import-time notices.

``mujoco.mjx`` prints "Failed to import warp: ..." (and the same for ``mujoco_warp``) when
importing it finds no working NVIDIA Warp, which MJX in JAX, all that jpgpe runs by
default, does not need. :func:`without_warp_notice` wraps such imports.
"""
from __future__ import annotations

import contextlib
import io
import logging
import re
import sys

_LOG = logging.getLogger("jpgpe")
_WARP_NOTICE = re.compile(r"Failed to import (mujoco_)?warp: ")


@contextlib.contextmanager
def without_warp_notice():
    """Drop the Warp import notices printed inside the block, logging them at debug level
    (logger ``jpgpe``); every other line printed passes through."""
    printed = io.StringIO()
    try:
        with contextlib.redirect_stdout(printed):
            yield
    finally:
        for line in printed.getvalue().splitlines(keepends=True):
            if _WARP_NOTICE.match(line):
                _LOG.debug("%s", line.rstrip())
            else:
                sys.stdout.write(line)
