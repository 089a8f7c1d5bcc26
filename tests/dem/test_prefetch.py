"""The software prefetch of the contact loops (dem/kernels/prefetch.py) is a hint: it compiles
for the arrays and index types the loops pass, changes no value, and refuses what is not an
array row."""
import numpy as np
import pytest
from numba import njit
from numba.core.errors import TypingError

from dem.kernels.prefetch import prefetch_row


@njit
def _sum_with_prefetch(a, table, rows, ahead):
    """Sum of the rows of table (a 2-D view of a) in the order of rows, prefetching a's."""
    s = 0.0
    for k in range(rows.shape[0]):
        if k + ahead < rows.shape[0]:
            prefetch_row(a, rows[k + ahead])
        s += table[rows[k]].sum()
    return s


@pytest.mark.parametrize("make", [
    lambda rng: rng.random((500, 3)),                     # positions, velocities
    lambda rng: rng.random(500),                          # radii, masses
    lambda rng: rng.integers(0, 4, 500),                  # material ids
    lambda rng: rng.random((2, 500, 8))[1],               # one thread's force buffer
])
@pytest.mark.parametrize("index_type", [np.int64, np.int32, np.uint32])
def test_prefetch_changes_no_value(make, index_type):
    rng = np.random.default_rng(7)
    a = make(rng)
    before = a.copy()
    rows = rng.integers(0, a.shape[0], 2000).astype(index_type)
    expected = sum(float(np.sum(a[r])) for r in rows)
    for ahead in (1, 8, 64):
        got = _sum_with_prefetch(a, a.reshape(a.shape[0], -1), rows, ahead)
        assert got == pytest.approx(expected, rel=1e-12)
    assert np.array_equal(a, before)


def test_prefetch_needs_an_array_and_an_integer_row():
    @njit
    def on_a_number(x):
        prefetch_row(x, 0)

    @njit
    def with_a_float_row(a):
        prefetch_row(a, 1.5)

    with pytest.raises(TypingError):
        on_a_number(1.0)
    with pytest.raises(TypingError):
        with_a_float_row(np.zeros(3))
