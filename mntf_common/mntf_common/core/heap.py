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

``map_large_allocations`` pins that threshold instead (``mallopt(M_MMAP_THRESHOLD)``, which
also turns the raising off): every allocation of a megabyte or more gets its own mapping and
goes back to the OS the moment it is freed, whatever was allocated after it. Replaying growing
maps and grid requests through the planner's code (``benchmarks/planner_heap.py``), the
resident memory's median fell from 451 to 380 MB and its high-water mark from 631 to 589 MB
on an 11 M-cell map; the cost is a page fault per page of each large array.

``resident_memory`` reads the process's resident memory and its high-water mark, which the
planner and the trainer report in their diagnostics (docs/diagnostics.md).
"""

from __future__ import annotations

import ctypes
import ctypes.util
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path


def _libc_function(name: str, argtypes: list[type]) -> Callable[..., int] | None:
    """The C library's function ``name`` returning an int, or None where it has none."""
    try:
        found = getattr(ctypes.CDLL(ctypes.util.find_library("c")), name)
    except (OSError, AttributeError, TypeError):
        return None
    found.argtypes = argtypes
    found.restype = ctypes.c_int
    fn: Callable[..., int] = found
    return fn


class HeapTrimmer:
    """``trim()`` gives freed heap memory back to the OS where the C library can (glibc)."""

    def __init__(self) -> None:
        # None without glibc: nothing to trim with.
        self._trim: Callable[[int], int] | None = _libc_function("malloc_trim", [ctypes.c_size_t])

    @property
    def available(self) -> bool:
        return self._trim is not None

    def trim(self) -> bool:
        """Return free heap pages to the OS; True when some memory was released."""
        return bool(self._trim(0)) if self._trim is not None else False


# mallopt's parameter number for the mmap threshold (glibc's malloc.h).
_M_MMAP_THRESHOLD = -3


def map_large_allocations(threshold: int = 1 << 20) -> bool:
    """Serve every allocation of at least ``threshold`` bytes with its own mapping, for the
    rest of the process (call it first thing in a node's ``main``). True when the C library
    took it (glibc); elsewhere nothing changes."""
    fn = _libc_function("mallopt", [ctypes.c_int, ctypes.c_int])
    return fn is not None and bool(fn(_M_MMAP_THRESHOLD, int(threshold)))


@dataclass(frozen=True)
class ResidentMemory:
    """What the kernel counts for a process (``/proc/PID/status``)."""

    rss: int  # [bytes] resident now (VmRSS)
    peak: int  # [bytes] the most it has been resident (VmHWM)


def resident_memory(status: str | Path = "/proc/self/status") -> ResidentMemory | None:
    """This process's resident memory, or None where the kernel does not report it (no
    /proc, another OS)."""
    try:
        text = Path(status).read_text()
    except OSError:
        return None
    fields: dict[str, int] = {}
    for line in text.splitlines():
        key, _, value = line.partition(":")
        parts = value.split()
        if key in ("VmRSS", "VmHWM") and len(parts) == 2 and parts[1] == "kB" and parts[0].isdigit():
            fields[key] = int(parts[0]) * 1024
    if "VmRSS" not in fields or "VmHWM" not in fields:
        return None
    return ResidentMemory(fields["VmRSS"], fields["VmHWM"])
