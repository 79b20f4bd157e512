"""Memory freed by C code goes back to the system once asked for, large blocks when freed (on glibc)."""

import ctypes
from pathlib import Path

import pytest

from apvlm.core.memory import _malloc_trim, map_large_blocks, release_free_memory

_M_TRIM_THRESHOLD = -1  # glibc's mallopt parameter


def _rss_kib() -> int:
    status = dict(line.split(":", 1) for line in Path("/proc/self/status").read_text().splitlines())
    return int(status["VmRSS"].split()[0])


@pytest.mark.skipif(_malloc_trim() is None, reason="the C library has no malloc_trim")
def test_freed_heap_blocks_are_given_back():
    libc = ctypes.CDLL(None)
    libc.malloc.restype = ctypes.c_void_p
    libc.free.argtypes = [ctypes.c_void_p]
    blocks = [libc.malloc(4096) for _ in range(20_000)]  # 80 MiB of heap blocks, below mmap's threshold
    for block in blocks:
        ctypes.memset(block, 1, 4096)
    keep = libc.malloc(64)  # a live block above them keeps the heap's top from shrinking by itself
    libc.mallopt(_M_TRIM_THRESHOLD, 1 << 30)  # nor does free trim it (after map_large_blocks it would)
    try:
        for block in blocks:
            libc.free(block)
        before = _rss_kib()
        release_free_memory()
        assert before - _rss_kib() > 60 * 1024
    finally:
        libc.mallopt(_M_TRIM_THRESHOLD, 128 * 1024)
    libc.free(keep)


class _MallInfo2(ctypes.Structure):
    _fields_ = [
        (name, ctypes.c_size_t)
        for name in [
            "arena",
            "ordblks",
            "smblks",
            "hblks",
            "hblkhd",
            "usmblks",
            "fsmblks",
            "uordblks",
            "fordblks",
            "keepcost",
        ]
    ]


@pytest.mark.skipif(not hasattr(ctypes.CDLL(None), "mallinfo2"), reason="the C library is not glibc 2.33+")
def test_large_blocks_get_mappings_of_their_own_even_after_a_larger_one_was_freed():
    libc = ctypes.CDLL(None)
    libc.malloc.restype = ctypes.c_void_p
    libc.free.argtypes = [ctypes.c_void_p]
    libc.mallinfo2.restype = _MallInfo2
    map_large_blocks()
    libc.free(libc.malloc(8 << 20))  # freeing it would raise glibc's own threshold to 8 MiB
    mapped = libc.mallinfo2().hblkhd
    block = libc.malloc(1 << 20)  # an image's size
    assert libc.mallinfo2().hblkhd - mapped >= 1 << 20  # mapped, so unmapped when freed
    libc.free(block)
