"""bench.row_sets: each variant computes the rows it is named after."""

import numpy as np

from dlgp_cbf_ros.barrier.dlgp_cbf_plus import DLGPCBFPlus
from dlgp_cbf_ros.bench.row_sets import measure, one_step, visible_arcs


def test_every_set_of_rows_adds_one_row_per_cluster():
    barrier = DLGPCBFPlus(max_rows=4)
    counts = [one_step(barrier, visible_arcs(), np.zeros(2), 0.3, sets) for sets in (1, 2, 3)]
    assert counts == [4, 8, 12]


def test_the_measurement_times_every_step_of_every_variant():
    results = measure(5, seed=1)
    assert [rows for _, rows in results.values()] == [4, 8, 12]
    assert all(len(times) == 5 and np.all(times > 0.0) for times, _ in results.values())
