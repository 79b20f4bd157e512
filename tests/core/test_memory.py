"""Memory freed by C code goes back to the system once asked for, large blocks when freed (on glibc)."""

import ctypes
import subprocess
import sys
from pathlib import Path

import pytest

from apvlm.core.memory import _malloc_trim, release_free_memory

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


_MAPPED_AFTER_A_LARGER_FREE = """
import ctypes, sys
from apvlm.core.memory import map_large_blocks
class MallInfo2(ctypes.Structure):
    _fields_ = [(n, ctypes.c_size_t) for n in "arena ordblks smblks hblks hblkhd usmblks fsmblks uordblks fordblks keepcost".split()]
libc = ctypes.CDLL(None)
libc.malloc.restype = ctypes.c_void_p
libc.free.argtypes = [ctypes.c_void_p]
libc.mallinfo2.restype = MallInfo2
if sys.argv[1] == "fixed":
    map_large_blocks()
libc.free(libc.malloc(8 << 20))  # freeing it raises glibc's own threshold to 8 MiB
mapped = libc.mallinfo2().hblkhd
libc.malloc(1 << 20)  # an image's size, more than the heap has free in a new interpreter
print(libc.mallinfo2().hblkhd - mapped >= 1 << 20)
"""


@pytest.mark.skipif(not hasattr(ctypes.CDLL(None), "mallinfo2"), reason="the C library is not glibc 2.33+")
def test_a_large_block_the_heap_cannot_hold_is_mapped_even_after_a_larger_one_was_freed():
    # in a new interpreter: what the heap holds free decides whether it can take the block
    def mapped(mode: str) -> bool:
        done = subprocess.run([sys.executable, "-c", _MAPPED_AFTER_A_LARGER_FREE, mode], capture_output=True, text=True)
        assert done.returncode == 0, done.stderr
        return done.stdout.strip() == "True"

    assert mapped("fixed") and not mapped("glibc's")
