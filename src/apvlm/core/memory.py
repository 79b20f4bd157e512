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

__all__ = ["release_free_memory"]


def release_free_memory() -> None:
    """Return the free pages of the C heap to the system: ``malloc_trim(0)`` where the C library
    has it (glibc), nothing elsewhere. It takes a few ms, walking the heap."""
    trim = _malloc_trim()
    if trim is not None:
        trim(0)


@functools.cache
def _malloc_trim() -> Callable[[int], int] | None:
    try:
        return ctypes.CDLL(None).malloc_trim  # the C library the process runs with
    except (OSError, AttributeError):  # no such function (musl, macOS) or no C library to open
        return None
