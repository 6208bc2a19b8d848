"""The link's per-cycle record: rows come back in order across chunk boundaries."""

from __future__ import annotations

import numpy as np

from pbd.cell.franka.cycle_record import CycleRecord


def test_rows_come_back_in_order_across_chunks() -> None:
    record = CycleRecord(width=5, rows_per_chunk=4)
    assert record.rows().shape == (0, 5)
    for k in range(10):  # two full chunks and half of a third
        record.append((float(k), k + 0.1, k + 0.2, 7.0, np.float64(k) * 2))
    rows = record.rows()
    assert rows.shape == (10, 5)
    assert np.array_equal(rows[:, 0], np.arange(10.0))
    assert np.allclose(rows[:, 1:3], np.arange(10.0)[:, None] + [0.1, 0.2])
    assert np.array_equal(rows[:, 3], np.full(10, 7.0))
    assert np.array_equal(rows[:, 4], np.arange(10.0) * 2)
