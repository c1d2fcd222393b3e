"""Free memory handed back to the operating system between the fits of a selection.

numpy's arrays below glibc's mmap threshold (which grows to 32 MiB as large arrays are
freed) come from malloc's heaps, and a heap keeps its freed pages resident.  A selection
fits many models one after another, in two threads (two heaps), with arrays of many sizes,
and a subset fit follows its likelihood search (many such arrays) with an m x m solve: the
heaps are trimmed after each model and before each solve on all sites, so that the solve's
peak is not stacked on the search's freed pages (Series A of the UR10 set, 9,529 sites:
2,748 -> 2,551 MiB at the time; 1,562 MiB once a reference cycle that kept the search's
arrays alive was broken as well).
"""

from __future__ import annotations

import ctypes
import ctypes.util

__all__ = ["release_free_memory"]

_TRIM: list = []


def release_free_memory() -> None:
    """Return the C heap's free pages to the operating system (glibc ``malloc_trim``); does
    nothing where there is no glibc."""
    if not _TRIM:
        try:
            libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6")
            trim = libc.malloc_trim
            trim.argtypes, trim.restype = [ctypes.c_size_t], ctypes.c_int
            _TRIM.append(trim)
        except (OSError, AttributeError):       # not glibc (macOS, musl, Windows)
            _TRIM.append(None)
    if _TRIM[0] is not None:
        _TRIM[0](0)
