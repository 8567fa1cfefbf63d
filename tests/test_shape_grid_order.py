"""Execution order and class comparison of the shape-grid study (comparisons.studies.shape_grid,
shape_grid_compare): pure bookkeeping, no integration."""

import math

from comparisons.studies.shape_grid import refinement_order
from comparisons.studies.shape_grid_compare import damped, tumbling


def test_refinement_order_is_a_coarse_to_fine_permutation():
    n = 21
    order = refinement_order(n)
    assert sorted(order) == list(range(n * n))
    # the first 36 points are exactly the stride-4 sub-grid (indices 0, 4, ..., 20 on both axes), which
    # spans the whole map; the first 121 the stride-2 sub-grid
    first36 = {(k % n, k // n) for k in order[:36]}
    assert first36 == {(i, j) for i in range(0, n, 4) for j in range(0, n, 4)}
    first121 = {(k % n, k // n) for k in order[:121]}
    assert first121 == {(i, j) for i in range(0, n, 2) for j in range(0, n, 2)}
    assert refinement_order(1) == [0]
    assert sorted(refinement_order(5)) == list(range(25))


def test_classes():
    planar = {"roll_amp_rad": math.radians(2.0), "pitch_amp_rad": math.radians(9.9), "lib_change_rad": -1e-3}
    tumbler = {"roll_amp_rad": math.radians(35.0), "pitch_amp_rad": 0.0, "lib_change_rad": 2e-3}
    assert not tumbling(planar) and tumbling(tumbler)
    assert damped(planar) and not damped(tumbler)
