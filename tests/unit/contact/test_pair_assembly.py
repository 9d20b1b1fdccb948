"""Per-row sums of per-pair contributions."""

from __future__ import annotations

import numpy as np
import pytest

from emcontact.contact.pair_assembly import rows_sum


def test_rows_sum_adds_in_pair_order_like_an_unbuffered_add_at() -> None:
    rng = np.random.default_rng(5)
    rows = rng.integers(0, 50, (2000, 4))
    values = rng.normal(size=(2000, 4)) * 10.0 ** rng.uniform(-8, 8, (2000, 4))
    ref = np.zeros(60)
    np.add.at(ref, rows.ravel(), values.ravel())
    np.testing.assert_array_equal(rows_sum(values, rows, 60), ref)  # bit for bit
    np.testing.assert_array_equal(rows_sum(np.zeros((0, 4)), rows[:0], 7), np.zeros(7))


@pytest.mark.parametrize("bad", [-1, 10])
def test_rows_sum_refuses_rows_out_of_range(bad: int) -> None:
    rows = np.array([[0, 1, 2, bad]])
    with pytest.raises(IndexError, match=r"\[0, 10\)"):
        rows_sum(np.ones((1, 4)), rows, 10)
