"""Keep freed memory in the process for reuse (glibc's ``mallopt``; a no-op elsewhere).

Each frame allocates and frees a few megabytes of NumPy and OpenCV buffers. By default
glibc maps buffers above a (dynamic) threshold of a few hundred kilobytes straight from the
kernel and unmaps them on free, and returns the top of the heap to the kernel once more
than twice that threshold is free there: the next frame's buffers are fresh pages, and every
4 KiB page costs a fault on first touch (about 2.5-4.5 microseconds on this project's
machines: some 36,000 faults, a tenth of a second, in a 150-frame ``psmscene run``; a label
image scored against its ground truth took 6 ms instead of 2). Raising both thresholds keeps
those buffers in the heap, so later frames reuse pages already mapped. Buffers larger than
:data:`MMAP_THRESHOLD` are still mapped and unmapped as before, and at most
:data:`TRIM_THRESHOLD` of free heap is kept. Results do not depend on it.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import sys

#: buffers at least this large are mapped from the kernel and unmapped on free (bytes)
MMAP_THRESHOLD = 32 << 20
#: free memory at the top of the heap beyond this is returned to the kernel (bytes)
TRIM_THRESHOLD = 128 << 20
# mallopt parameters (glibc malloc.h)
_M_TRIM_THRESHOLD = -1
_M_MMAP_THRESHOLD = -3


def keep_freed_memory(
    mmap_threshold: int = MMAP_THRESHOLD, trim_threshold: int = TRIM_THRESHOLD
) -> bool:
    """Set glibc's mmap and trim thresholds (module doc) for this process; False where
    there is no glibc ``mallopt`` (not Linux, or another C library) or it refuses."""
    if not sys.platform.startswith("linux"):
        return False
    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6")
        mallopt = libc.mallopt
    except (OSError, AttributeError):
        return False
    mallopt.argtypes = [ctypes.c_int, ctypes.c_int]
    mallopt.restype = ctypes.c_int
    ok = mallopt(_M_MMAP_THRESHOLD, int(mmap_threshold)) == 1
    return mallopt(_M_TRIM_THRESHOLD, int(trim_threshold)) == 1 and ok
