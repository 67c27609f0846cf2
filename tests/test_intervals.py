"""Mask-to-intervals and mask dilation (stewart_plan.intervals) against brute force."""
from __future__ import annotations

import numpy as np
import pytest

from stewart_plan.intervals import dilate, mask_intervals, run_bounds


def _brute_intervals(m):
    out, start = [], None
    for k, v in enumerate(m):
        if v and start is None:
            start = k
        if not v and start is not None:
            out.append((start, k - 1))
            start = None
    if start is not None:
        out.append((start, len(m) - 1))
    return out


def _brute_dilate(m, n):
    N = m.shape[0]
    return np.array([m[max(0, k - n):min(N, k + n + 1)].any(axis=0) for k in range(N)])


@pytest.mark.parametrize("seed", range(5))
def test_mask_intervals_match_a_plain_scan(seed):
    rng = np.random.default_rng(seed)
    for size in (0, 1, 2, 7, 100):
        m = rng.uniform(size=size) < rng.uniform(0.1, 0.9)
        assert mask_intervals(m) == _brute_intervals(list(m))
        s, e = run_bounds(m)
        assert s.dtype.kind == "i" and np.all(e >= s)
    assert mask_intervals(np.ones(4, bool)) == [(0, 3)]
    assert mask_intervals(np.zeros(4, bool)) == []


@pytest.mark.parametrize("n", [0, 1, 3, 20, 50])   # shifted ORs up to 32, cumsum beyond
def test_dilate_matches_brute_force_in_1d_and_2d(n):
    rng = np.random.default_rng(n)
    short = rng.uniform(size=(5, 3)) < 0.3          # n beyond the mask's length
    np.testing.assert_array_equal(dilate(short, n), _brute_dilate(short, n))
    m1 = rng.uniform(size=40) < 0.1
    np.testing.assert_array_equal(dilate(m1, n), _brute_dilate(m1, n))
    m2 = rng.uniform(size=(40, 6)) < 0.1
    np.testing.assert_array_equal(dilate(m2, n), _brute_dilate(m2, n))
    assert dilate(m1, n).shape == m1.shape and dilate(m2, n).shape == m2.shape


def test_masks_of_the_wrong_shape_are_refused():
    with pytest.raises(ValueError):
        run_bounds(np.zeros((3, 2), bool))
    with pytest.raises(ValueError):
        dilate(np.zeros((2, 2, 2), bool), 1)
    with pytest.raises(ValueError):
        dilate(np.zeros(3, bool), -1)
