"""The ``barrier/constraint`` message: barrier rows at the leading point as a ``PointCloud2``.

One point per constraint row, float64 fields ``CONSTRAINT_FIELDS``; every row is written for
the velocity of the same point (the virtual leading point, fields ``x``, ``y``): its h changes
at ``grad . u`` with u that point's velocity. Zero points mean no obstacle data, no constraint;
one point is the single barrier of DLGP-CBF, GP-CBF and DLGP-CBF+; up to
``MAX_CONSTRAINT_ROWS`` points are DLGP-CBF+'s rows per obstacle cluster (``plus_max_rows``),
followed with ``body_rows`` by the same barrier's rows at the robot centre
(:mod:`~dlgp_cbf_ros.barrier.body_rows`).
The barrier node writes it with :func:`make_constraint_cloud`, the controller reads it with
:func:`constraint_from_cloud` (layout in docs/design.md).
"""

import numpy as np

from dlgp_cbf_ros.nodes.clouds import make_cloud, read_cloud
from dlgp_cbf_ros.nodes.input_checks import (check_frame, check_values, InputRejected,
                                             MAX_COORDINATE, WORLD_FRAME)

CONSTRAINT_FIELDS = ('x', 'y', 'h', 'grad_x', 'grad_y', 'dh_dt')
MAX_CONSTRAINT_ROWS = 32


def make_constraint_cloud(header, point, rows):
    """Pack the rows ``rows`` (a BarrierValue of arrays (R,), (R, 2), (R,)) at ``point``."""
    count = len(rows.h)
    return make_cloud(header, {'x': np.full(count, float(point[0])),
                               'y': np.full(count, float(point[1])),
                               'h': np.asarray(rows.h, dtype=np.float64),
                               'grad_x': np.asarray(rows.grad[:, 0], dtype=np.float64),
                               'grad_y': np.asarray(rows.grad[:, 1], dtype=np.float64),
                               'dh_dt': np.asarray(rows.dh_dt, dtype=np.float64)})


def constraint_from_cloud(msg):
    """Return ``(point (2,), rows)`` of a constraint cloud, or None for an empty cloud.

    ``rows`` is a list of ``(h, grad (2,), dh_dt)``, what ``CBFQP.certify`` takes.

    Raises
    ------
    InputRejected
        ``wrong_frame`` unless in odom; as :func:`~dlgp_cbf_ros.nodes.clouds.read_cloud`;
        ``bad_shape`` for more than ``MAX_CONSTRAINT_ROWS`` rows or rows evaluated at
        different points; ``non_finite``; ``out_of_range`` for an evaluation point beyond
        ``MAX_COORDINATE``.
    """
    check_frame(msg.header.frame_id, WORLD_FRAME, 'barrier/constraint')
    if msg.width * msg.height == 0:
        return None
    columns = read_cloud(msg, CONSTRAINT_FIELDS)
    count = len(columns['h'])
    if count > MAX_CONSTRAINT_ROWS:
        raise InputRejected('bad_shape', f'barrier/constraint holds {count} rows, more than '
                            f'{MAX_CONSTRAINT_ROWS}')
    values = np.column_stack([np.asarray(columns[name], dtype=float)
                              for name in CONSTRAINT_FIELDS])
    check_values(values, 'barrier constraint')
    point = check_values(values[0, :2], 'constraint evaluation point', MAX_COORDINATE)
    if np.any(values[:, :2] != values[0, :2]):
        raise InputRejected('bad_shape', 'barrier/constraint rows are evaluated at different '
                            'points')
    return point, [(h, np.array([gx, gy]), dh_dt) for _, _, h, gx, gy, dh_dt in values]
