"""The maximum-weight one-to-one assignment of a small table (the wall matching of the
scores, CONTRACT.md section 3): the Hungarian algorithm (Kuhn 1955, Munkres 1957) with
potentials, O(n^2 m) on an n x m table, in exact integer arithmetic.

The tables are the wall-by-wall pixel counts of one frame (a handful of rows and columns),
so a few hundred Python operations; scipy's ``linear_sum_assignment`` gives the same
optimum, but importing ``scipy.optimize`` cost every scored run about 0.2 s.
"""

from __future__ import annotations

import numpy as np


def max_weight_assignment(table: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(rows, cols) of a one-to-one assignment of min(n, m) pairs maximising the sum of
    ``table[rows, cols]`` over the (n, m) integer ``table``; rows ascending (as
    ``scipy.optimize.linear_sum_assignment(table, maximize=True)`` returns them). Where
    several assignments reach the optimum, which one is returned may differ from scipy's."""
    t = np.asarray(table)
    if t.ndim != 2:
        raise ValueError(f"expected a 2-D table, got shape {t.shape}")
    if t.size == 0:
        empty = np.zeros(0, dtype=np.intp)
        return empty, empty
    if not np.issubdtype(t.dtype, np.integer):
        raise ValueError(f"expected an integer table, got {t.dtype}")
    transposed = t.shape[0] > t.shape[1]
    if transposed:
        t = t.T
    n, m = t.shape
    top = int(t.max())
    cost = [[top - int(x) for x in row] for row in t.tolist()]  # minimise top - table
    inf = float("inf")
    u = [0] * (n + 1)  # row potentials (1-based; 0 is the virtual row)
    v = [0] * (m + 1)  # column potentials
    owner = [0] * (m + 1)  # owner[j]: the row assigned to column j, 0 if none
    way = [0] * (m + 1)
    for i in range(1, n + 1):
        owner[0] = i
        j0 = 0
        minv: list[float] = [inf] * (m + 1)
        used = [False] * (m + 1)
        while True:
            used[j0] = True
            i0 = owner[j0]
            delta = inf
            j1 = 0
            row = cost[i0 - 1]
            for j in range(1, m + 1):
                if not used[j]:
                    cur = row[j - 1] - u[i0] - v[j]
                    if cur < minv[j]:
                        minv[j] = cur
                        way[j] = j0
                    if minv[j] < delta:
                        delta = minv[j]
                        j1 = j
            for j in range(m + 1):
                if used[j]:
                    u[owner[j]] += delta  # type: ignore[call-overload]
                    v[j] -= delta  # type: ignore[call-overload]
                else:
                    minv[j] -= delta
            j0 = j1
            if owner[j0] == 0:
                break
        while True:  # augment along the alternating path
            j1 = way[j0]
            owner[j0] = owner[j1]
            j0 = j1
            if j0 == 0:
                break
    pairs = [(owner[j] - 1, j - 1) for j in range(1, m + 1) if owner[j]]
    if transposed:
        pairs = [(c, r) for r, c in pairs]
    pairs.sort()
    rows = np.array([r for r, _ in pairs], dtype=np.intp)
    cols = np.array([c for _, c in pairs], dtype=np.intp)
    return rows, cols
