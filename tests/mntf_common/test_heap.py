"""mntf_common.core.heap: freed heap memory goes back to the OS (glibc's malloc_trim)."""

from __future__ import annotations

import platform
from pathlib import Path

import pytest

from mntf_common.core.heap import HeapTrimmer


def _rss_mb() -> float:
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024.0
    raise AssertionError("no VmRSS")


@pytest.mark.skipif(platform.libc_ver()[0] != "glibc", reason="malloc_trim is glibc's")
def test_freed_heap_chunks_leave_the_resident_memory() -> None:
    trimmer = HeapTrimmer()
    assert trimmer.available
    trimmer.trim()
    # 160 MB in 64 KB chunks (under the mmap threshold: from the heap), one more chunk after
    # them so that the top of the heap stays in use and free() cannot shrink it.
    chunks = [bytearray(64 * 1024) for _ in range(2560)]
    keeper = bytearray(64 * 1024)
    for c in chunks:
        c[::4096] = b"\1" * len(c[::4096])  # touch every page
    del chunks
    before = _rss_mb()
    assert trimmer.trim()
    after = _rss_mb()
    assert before - after > 100.0, (before, after)
    del keeper
    assert isinstance(trimmer.trim(), bool)  # again: nothing or little left, no error
