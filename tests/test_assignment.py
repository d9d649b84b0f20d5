"""The wall matching's assignment: the optimum of scipy's linear_sum_assignment, exactly."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import linear_sum_assignment

from psmscene.evaluation.assignment import max_weight_assignment


def test_same_optimum_as_scipy_on_random_tables() -> None:
    rng = np.random.default_rng(0)
    for _ in range(3000):
        n, m = rng.integers(1, 9, 2)
        t = rng.integers(0, rng.choice([3, 50, 10**6]), (n, m))
        t[rng.random((n, m)) < 0.3] = 0
        rows, cols = max_weight_assignment(t)
        r2, c2 = linear_sum_assignment(t, maximize=True)
        assert int(t[rows, cols].sum()) == int(t[r2, c2].sum())
        assert len(rows) == min(n, m) == len(set(rows.tolist())) == len(set(cols.tolist()))
        assert rows.tolist() == sorted(rows.tolist())


def test_a_unique_optimum_is_scipys() -> None:
    t = np.array([[5, 90, 0], [80, 3, 1], [0, 0, 7], [2, 60, 0]])
    rows, cols = max_weight_assignment(t)
    r2, c2 = linear_sum_assignment(t, maximize=True)
    assert rows.tolist() == r2.tolist() and cols.tolist() == c2.tolist()


def test_empty_and_bad_tables() -> None:
    rows, cols = max_weight_assignment(np.zeros((0, 3), dtype=np.int64))
    assert len(rows) == len(cols) == 0
    with pytest.raises(ValueError):
        max_weight_assignment(np.zeros(3, dtype=np.int64))
    with pytest.raises(ValueError):
        max_weight_assignment(np.zeros((2, 2)))
