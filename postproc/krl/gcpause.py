"""The garbage collector paused while large, acyclic object graphs are built or walked.

A parsed 10,000-target program is a few hundred thousand small objects without cycles;
every full collection would traverse all of them for nothing (on the compensation
benchmark about a tenth of the run time went to collections).
"""

from __future__ import annotations

import contextlib
import gc

__all__ = ["paused_gc"]


@contextlib.contextmanager
def paused_gc():
    """Disable the cyclic collector inside the block (restored as it was, also on errors)."""
    enabled = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if enabled:
            gc.enable()
