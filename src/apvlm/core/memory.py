"""Giving the memory a process has freed back to the system.

glibc's ``malloc`` keeps the pages of freed heap blocks in the process, so memory a library frees
still counts in the process's resident size, and so in its peak, for the rest of its life.
MuJoCo's model compile frees about 70 MiB of scratch that way (the Panda's meshes); an
episode's world is built once, and everything after it (renderers, images) would come on top.
"""

from __future__ import annotations

import ctypes
import functools
from collections.abc import Callable

__all__ = ["map_large_blocks", "release_free_memory"]

_M_MMAP_THRESHOLD = -3  # glibc's mallopt parameter
_LARGE_BLOCK = 128 * 1024  # [bytes] glibc's default threshold


def release_free_memory() -> None:
    """Return the free pages of the C heap to the system: ``malloc_trim(0)`` where the C library
    has it (glibc), nothing elsewhere. It takes a few ms, walking the heap."""
    trim = _malloc_trim()
    if trim is not None:
        trim(0)


def map_large_blocks() -> None:
    """Keep ``malloc``'s mmap threshold at 128 KiB (where the C library is glibc; nothing elsewhere).

    glibc raises the threshold to the size of each mapped block freed (up to 32 MiB), and with
    it the heap's trim threshold to twice that: after the first large array is freed, a block
    the heap cannot hold grows the heap instead of getting a mapping of its own, and freed pages
    at the heap's top stay in the process until 2 x threshold are free. An episode frees image
    after image (0.9 MiB each); fixed thresholds give those pages back as they are freed.
    """
    mallopt = _mallopt()
    if mallopt is not None:
        mallopt(_M_MMAP_THRESHOLD, _LARGE_BLOCK)


@functools.cache
def _malloc_trim() -> Callable[[int], int] | None:
    try:
        return ctypes.CDLL(None).malloc_trim  # the C library the process runs with
    except (OSError, AttributeError):  # no such function (musl, macOS) or no C library to open
        return None


@functools.cache
def _mallopt() -> Callable[[int, int], int] | None:
    try:
        return ctypes.CDLL(None).mallopt
    except (OSError, AttributeError):
        return None
