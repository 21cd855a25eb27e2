"""Background segmentation: a mover is not clustered with the static obstacle beside it.

DBSCAN with the published radius (0.5 m) joins any two obstacles whose cells come within 0.5 m,
so a person walking along a wall, or past a post, becomes one cluster with it. The merged cluster
is either too large to track (the mover loses its velocity) or tracked as one obstacle whose centre
and velocity belong to neither. A smaller radius does not separate them (measured: 0.3 m still
merges a mover 0.3 m from a wall) and splits the surfaces of single obstacles.

The obstacle memory knows which cells have been there for a while. A cell of this scan is
*background* when the memory has held it as static for at least ``background_age`` without any
refutation (:meth:`ObstacleMemory.established`), and so is every occupied cell 8-connected to such
a cell through occupied cells: the surface of a static obstacle that the moving robot has only
now come to see continues its remembered surface. All other cells are *foreground*. Clustering
never joins a foreground cell and a background cell (:func:`cluster_cells` ``groups``), so a
mover that keeps a gap of at least one cell from a static obstacle is its own cluster.

Why an age: a mover's cells are stored as static until its track is confirmed moving (a few
scans), and are cleared once it has left them (the beams pass through them). At speed ``v`` an
obstacle leaves a cell within about ``resolution / v`` (1 s at 0.1 m/s on 0.1 m cells), so with
``background_age`` = 1 s a mover of 0.1 m/s or faster is not background. A slower mover, or one
touching a static obstacle, can be background: it is then clustered with what it touches, as
without segmentation. A static obstacle seen for the first time is foreground for
``background_age``, also as without segmentation.
"""

import numpy as np
from scipy import ndimage

# 8-connectivity: diagonal neighbours touch (a surface at 45 degrees crosses cells corner to
# corner).
EIGHT_CONNECTED = np.ones((3, 3), dtype=bool)


def background_cells(geometry, cells, established):
    """Return which occupied cells are background (module docstring).

    Parameters
    ----------
    geometry : GridGeometry
        The scan's grid.
    cells : numpy.ndarray, shape (N,), int64
        Flat indices of this scan's occupied cells.
    established : numpy.ndarray, shape (N,), bool
        Whether the memory has held each cell as static for ``background_age``.

    Returns
    -------
    numpy.ndarray, shape (N,), bool
        The established cells and every occupied cell 8-connected to one of them through
        occupied cells.
    """
    cells = np.asarray(cells, dtype=np.int64)
    if not np.any(established):
        return np.zeros(len(cells), dtype=bool)
    # Only the rows that hold occupied cells are labelled (a corridor fills a few of them).
    first_row, last_row = int(cells.min()) // geometry.width, int(cells.max()) // geometry.width
    local = cells - first_row * geometry.width
    grid = np.zeros((last_row - first_row + 1) * geometry.width, dtype=bool)
    grid[local] = True
    labels, count = ndimage.label(grid.reshape(-1, geometry.width), EIGHT_CONNECTED)
    component = labels.ravel()[local]
    background = np.zeros(count + 1, dtype=bool)
    background[component[established]] = True
    return background[component]
