"""Keep the memory that a CPU update frees for the next update, instead of handing it back to the kernel.

An update allocates and frees the same large activation and gradient buffers every time (a conv layer's output for a
16 x 16 sequence batch is about 31 MB, at the paper's 32 x 32 batch about 220 MB). glibc's malloc serves blocks that
large with ``mmap`` and returns them with ``munmap`` on free, so every update page-faults all of them in again and
the kernel zeroes each page: thousands of page faults per update, a large share of the update's CPU time at the
paper's configuration (the measured figures are on the performance page, ``docs/benchmarks.md``).

``mallopt(M_MMAP_MAX, 0)`` makes malloc take every block from its heap, and a large ``M_TRIM_THRESHOLD`` keeps freed
heap memory in the process, so from the second update on no page is faulted in again. This is what PyTorch's CPU
performance guide gets by preloading jemalloc or tcmalloc; calling glibc's own documented ``mallopt`` through ctypes
gets it without a library outside pip or an ``LD_PRELOAD`` set before Python starts. The arithmetic is unchanged;
the cost is that the process keeps its peak memory (a few per cent more resident memory; same page).

Set ``SB3_CORE_MALLOC=system`` to leave malloc as it is.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import os
import platform

#: Environment variable that leaves glibc's malloc untouched when set to ``"system"``.
MALLOC_ENV = "SB3_CORE_MALLOC"

# mallopt parameter numbers from glibc's <malloc.h>.
_M_TRIM_THRESHOLD = -1
_M_MMAP_MAX = -4
# Largest value mallopt takes (an int): freed memory is kept up to 2 GiB above the heap's top.
_KEEP_BYTES = 2**31 - 1

_applied: bool | None = None


def keep_freed_memory() -> bool:
    """Make glibc's malloc keep freed memory for reuse in this process (once; later calls return the first answer).

    :return: whether malloc was changed: ``False`` where the C library is not glibc, where ``SB3_CORE_MALLOC=system``
        is set, or where ``mallopt`` refuses.
    """
    global _applied
    if _applied is None:
        _applied = _apply()
    return _applied


def _apply() -> bool:
    if os.environ.get(MALLOC_ENV, "").lower() == "system":
        return False
    if platform.system() != "Linux" or platform.libc_ver()[0] != "glibc":
        return False
    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6")
    except OSError:
        return False
    mallopt = libc.mallopt
    mallopt.argtypes, mallopt.restype = [ctypes.c_int, ctypes.c_int], ctypes.c_int
    # mallopt returns 1 on success, 0 on error.
    return mallopt(_M_MMAP_MAX, 0) == 1 and mallopt(_M_TRIM_THRESHOLD, _KEEP_BYTES) == 1
