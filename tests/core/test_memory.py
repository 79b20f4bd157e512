"""Memory freed by C code goes back to the system once asked for (on glibc)."""

import ctypes
from pathlib import Path

import pytest

from apvlm.core.memory import _malloc_trim, release_free_memory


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
    for block in blocks:
        libc.free(block)
    before = _rss_kib()
    release_free_memory()
    assert before - _rss_kib() > 60 * 1024
    libc.free(keep)
