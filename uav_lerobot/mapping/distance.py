"""Euclidean distance transform that gives the same result wherever its output lands in memory.

OpenCV's ``distanceTransform`` (``DIST_L2``, ``DIST_MASK_PRECISE``) runs a SIMD loop whose float32
rounding depends on the alignment of each output row: the same input written to a fresh NumPy
array differs by one ulp in some cells from run to run, depending on where the allocator put it
(measured with OpenCV 4.13, AVX2: offsets 0 and 32 bytes agree, others differ). That
would make scripted flights, which compare clearances with thresholds, differ between runs.
:func:`distance_to_closed` writes into a 64-byte-aligned buffer, so the result depends only on
the input.
"""

from __future__ import annotations

import cv2
import numpy as np

_ALIGNMENT = 64  # bytes: a multiple of every SIMD width OpenCV uses on x86 and ARM


def _aligned_empty(shape: tuple[int, int], dtype: type) -> np.ndarray:
    """An uninitialised C-contiguous array of ``shape`` whose data starts on a 64-byte boundary."""
    itemsize = np.dtype(dtype).itemsize
    nbytes = shape[0] * shape[1] * itemsize
    raw = np.empty(nbytes + _ALIGNMENT, dtype=np.uint8)
    start = -raw.ctypes.data % _ALIGNMENT
    return raw[start : start + nbytes].view(dtype).reshape(shape)


def distance_to_closed(open_cells: np.ndarray) -> np.ndarray:
    """``(ny, nx)`` float32: distance in cells from each cell centre to the nearest closed cell
    centre (zero on closed cells), exact Euclidean; ``open_cells`` is a 2-D bool or uint8 mask."""
    src = np.ascontiguousarray(open_cells, dtype=np.uint8)
    dst = _aligned_empty(src.shape, np.float32)
    cv2.distanceTransform(src, cv2.DIST_L2, cv2.DIST_MASK_PRECISE, dst=dst)
    return dst
