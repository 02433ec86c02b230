"""Schema 7's leaner rows: a series recorded at the ends of its stretches of equal rows and filled
back bit for bit, the one timeline's steps recovered from sim_time, the row-wise cross product
of the 3D view's SVDs; against brute-force references."""

from __future__ import annotations

import numpy as np
import pytest

from controller.recording import arrow, derived


def _stretches(rng: np.random.Generator, n: int, k: int) -> np.ndarray:
    """(n, k) rows that stay equal over random stretches, with the values a float comparison
    gets wrong (nan, -0.0 beside 0.0, inf)."""
    special = np.array([np.nan, -0.0, 0.0, np.inf, -np.inf, 1.0, 1.0 + 2.0**-52])
    out = np.empty((n, k))
    row = special[rng.integers(len(special), size=k)]
    for i in range(n):
        if rng.random() < 0.05:  # a new stretch: some columns change
            cols = rng.random(k) < 0.5
            row = np.where(cols, special[rng.integers(len(special), size=k)], row)
        out[i] = row
    return out


@pytest.mark.parametrize("seed", range(5))
def test_kept_rows_are_the_ends_of_equal_stretches_and_fill_back_bit_for_bit(seed):
    rng = np.random.default_rng(seed)
    n, k = int(rng.integers(50, 400)), int(rng.integers(1, 5))
    v = _stretches(rng, n, k)
    kept = derived.kept_rows(v)
    # Brute force: a row is kept if it is the first or last, or its bytes differ from a neighbour's.
    same = [i > 0 and v[i].tobytes() == v[i - 1].tobytes() for i in range(n)]
    ref = [i for i in range(n) if i in (0, n - 1) or not same[i] or (i + 1 < n and not same[i + 1])]
    assert kept.tolist() == ref
    assert len(kept) < n  # the stretches are long: something was left out
    back = derived.filled(kept, v[kept], n)
    assert back is not None and back.view(np.uint64).tobytes() == v.view(np.uint64).tobytes()


def test_a_series_that_changes_at_most_steps_is_kept_whole():
    n = 1000
    v = np.arange(n, dtype=float)[:, None]
    v[500:520] = 7.0  # one flat stretch: keeping all rows is still right (and fills back the same)
    kept = derived.kept_rows(v)
    assert kept.tolist() == list(range(n))
    assert np.array_equal(derived.filled(kept, v[kept], n), v)


def test_filled_refuses_rows_that_do_not_cover_every_step():
    v = np.ones((3, 1))
    assert derived.filled(np.array([0, 5, 9]), v, 10) is not None
    for steps in ([1, 5, 9], [0, 5, 8], [0, 5, 5], [0, 9, 5]):  # no first step, no last, repeated, unsorted
        assert derived.filled(np.array(steps), v, 10) is None, steps
    assert derived.filled(np.array([], dtype=int), v[:0], 0) is not None


@pytest.mark.parametrize("rate", [500.0, 1000.0, 333.0, 125.0])
def test_steps_come_back_from_sim_time(rate):
    rng = np.random.default_rng(int(rate))
    k = np.unique(np.concatenate([np.arange(2000), rng.integers(0, 10**7, size=2000)]))
    ((name, ns),) = arrow.time_index(k, rate)
    assert name == "sim_time"
    assert np.array_equal(arrow.steps_of(ns.astype(np.int64), rate), k)


def test_cross_is_numpys_bit_for_bit():
    rng = np.random.default_rng(7)
    a, b = rng.normal(size=(500, 3)) * 10.0 ** rng.integers(-8, 8, size=(500, 1)), rng.normal(size=(500, 3))
    assert np.cross(a, b).tobytes() == derived._cross(a, b).tobytes()
