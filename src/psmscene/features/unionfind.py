"""Union-find over an int64 parent array, shared by the clustering kernels (paper II-D).

Used by the Euclidean clustering of point-set features (:mod:`psmscene.features.clusters`)
and by J-linkage's agglomeration (:mod:`psmscene.features.jlinkage`). A set's root is the
element that is its own parent.
"""

from __future__ import annotations

import numpy as np

from psmscene.jit import nb

__all__ = ["find_root"]


@nb.njit(cache=True)
def find_root(parent: np.ndarray, i: int) -> int:
    """Root of element ``i``'s set; compresses the path from ``i`` to it."""
    root = i
    while parent[root] != root:
        root = parent[root]
    while parent[i] != root:  # path compression
        nxt = parent[i]
        parent[i] = root
        i = nxt
    return root
