"""glibc allocator tuning for loops that allocate and free large arrays per item (render views,
training views).

glibc gives every freed block above its mmap threshold back to the kernel and trims the heap's top;
a 640 x 480 render allocates and frees some 40 MB of images and ray buffers per view, and describing
a training view tens of MB of intermediate arrays, so every item page-faulted thousands of pages back
in (measured: 16-27 ms of system time per rendered view of ~100 ms; describing a vfh_views view 59 ->
43 ms). Keeping freed memory for reuse removes that: the mmap threshold at 32 MB (glibc's own dynamic
maximum on 64-bit, reached here at once) and the trim threshold at 64 MB (at most that much freed
memory stays with the process). Process-wide, set once; forked workers inherit it; a no-op without
glibc.
"""

from __future__ import annotations

import ctypes
from functools import lru_cache

MALLOC_MMAP_THRESHOLD, MALLOC_TRIM_THRESHOLD = 32 << 20, 64 << 20


@lru_cache(maxsize=1)
def retain_freed_memory() -> bool:
    """Tune glibc's allocator for per-item loops (see the module docstring); True when it was set."""
    try:
        libc = ctypes.CDLL("libc.so.6")
        m_trim_threshold, m_mmap_threshold = -1, -3  # <malloc.h>
        return bool(libc.mallopt(m_mmap_threshold, MALLOC_MMAP_THRESHOLD)
                    and libc.mallopt(m_trim_threshold, MALLOC_TRIM_THRESHOLD))
    except (OSError, AttributeError):  # not glibc (macOS, Windows, musl without mallopt)
        return False
