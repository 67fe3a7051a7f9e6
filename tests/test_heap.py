"""A sweep worker hands the heap its jobs freed back to the OS (``explorekit.experiments.heap``)."""

import ctypes
import ctypes.util
import sys

import pytest

from explorekit.experiments.heap import release_free_heap

BLOCK = 4096
BLOCKS = 20_000  # 80 MB in blocks below glibc's mmap threshold: they live in the heap


def _rss_mb() -> float:
    with open("/proc/self/status") as status:
        return next(int(line.split()[1]) for line in status if line.startswith("VmRSS")) / 1024


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="glibc's malloc_trim")
def test_freed_heap_below_a_live_block_goes_back_to_the_os():
    libc = ctypes.CDLL(ctypes.util.find_library("c"))
    libc.malloc.restype = ctypes.c_void_p
    libc.free.argtypes = [ctypes.c_void_p]
    blocks = [libc.malloc(BLOCK) for _ in range(BLOCKS)]
    for block in blocks:
        ctypes.memset(block, 1, BLOCK)
    # Every 100th block stays live, so free() alone cannot hand the 99 freed ones between them back.
    live, freed = blocks[::100], [block for i, block in enumerate(blocks) if i % 100]
    for block in freed:
        libc.free(block)
    held = _rss_mb()
    try:
        assert release_free_heap()
        assert _rss_mb() < held - 50
    finally:
        for block in live:
            libc.free(block)
