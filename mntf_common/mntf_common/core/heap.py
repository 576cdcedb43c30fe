"""Freed heap memory handed back to the operating system after a node's large updates.

The planner's roadmap rebuilds and the trainer's map intake (paper Sec. IV.A, IV.D) allocate
and free arrays of the map's size on every update. glibc's ``malloc`` serves requests under its
mmap threshold from the heap, and raises that threshold to the size of each large mapping
freed (up to 32 MiB on 64-bit), so after a few updates map-sized arrays come from the heap as
well. Freed heap pages stay resident until the top of the heap is free: the process's resident
memory keeps what its largest update ever needed, plus fragmentation. ``malloc_trim(0)``
returns the free pages of every arena (from the middle of the heap too, since glibc 2.8).

Replaying a growing kth_50010535_PLAN1 map through the segmenter's and the planner's code, the
resident memory after each rebuild was 36-184 MB more than after a trim (``docs/benchmarks.md``);
in a live run the planner's median and peak did not fall: its peaks are transient allocations.
Other C libraries (musl, macOS) have no ``malloc_trim``: there the trimmer does nothing.
"""

from __future__ import annotations

import ctypes
import ctypes.util
from collections.abc import Callable


class HeapTrimmer:
    """``trim()`` gives freed heap memory back to the OS where the C library can (glibc)."""

    def __init__(self) -> None:
        self._trim: Callable[[int], int] | None = None
        name = ctypes.util.find_library("c")
        try:
            libc = ctypes.CDLL(name)
            fn = libc.malloc_trim
        except (OSError, AttributeError, TypeError):
            return  # no glibc: nothing to trim with
        fn.argtypes = [ctypes.c_size_t]
        fn.restype = ctypes.c_int
        self._trim = fn

    @property
    def available(self) -> bool:
        return self._trim is not None

    def trim(self) -> bool:
        """Return free heap pages to the OS; True when some memory was released."""
        return bool(self._trim(0)) if self._trim is not None else False
