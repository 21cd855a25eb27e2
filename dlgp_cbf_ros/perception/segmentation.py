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

from numba import njit
import numpy as np


def background_cells(geometry, cells, established, newcomers=None):
    """Return which occupied cells are background (module docstring).

    Parameters
    ----------
    geometry : GridGeometry
        The scan's grid.
    cells : numpy.ndarray, shape (N,), int64
        Flat indices of this scan's occupied cells.
    established : numpy.ndarray, shape (N,), bool
        Whether the memory has held each cell as static for ``background_age``.
    newcomers : numpy.ndarray, shape (N,), bool, optional
        Cells that came where the beams had just seen free space
        (:meth:`~dlgp_cbf_ros.perception.memory.ObstacleMemory.newcomers`): unless established,
        they are foreground and background does not spread through them. None: no such cells.

    Returns
    -------
    numpy.ndarray, shape (N,), bool
        The established cells and every occupied cell 8-connected to one of them through
        occupied cells that are not newcomers (and not one itself).
    """
    cells = np.ascontiguousarray(cells, dtype=np.int64)
    established = np.ascontiguousarray(established, dtype=bool)
    if len(cells) != len(established):
        raise ValueError(f'{len(cells)} cells but {len(established)} established flags')
    isolated = np.zeros(len(cells), dtype=bool)
    if newcomers is not None:
        newcomers = np.ascontiguousarray(newcomers, dtype=bool)
        if len(newcomers) != len(cells):
            raise ValueError(f'{len(cells)} cells but {len(newcomers)} newcomer flags')
        isolated = newcomers & ~established
    order = np.argsort(cells)
    connected = np.empty(len(cells), dtype=bool)
    connected[order] = _connected_to_flagged(cells[order], established[order], isolated[order],
                                             int(geometry.width))
    return connected


@njit('boolean[::1](int64[::1], boolean[::1], boolean[::1], int64)', cache=True)
def _connected_to_flagged(ordered, flagged, isolated, width):
    """Whether each of the sorted cells ``ordered`` is 8-connected to a flagged one through them.

    Union-find over the cells (a scan has a few hundred, the grid tens of thousands): each cell
    is joined with its copies and with its neighbours to the right and in the row above
    (diagonals included, no wrap from one row's end to the next row), found by binary search.
    An ``isolated`` cell is joined with none (and is never flagged).
    """
    count = ordered.shape[0]
    parent = np.arange(count)

    def root(index):
        while parent[index] != index:
            parent[index] = parent[parent[index]]      # path halving
            index = parent[index]
        return index

    for index in range(count):
        column = ordered[index] % width
        for offset, reachable in ((0, True), (1, column < width - 1), (width - 1, column > 0),
                                  (width, True), (width + 1, column < width - 1)):
            if not reachable:
                continue
            # The next cell at the offset: for a copy (offset 0), the one after this.
            neighbour = (index + 1 if offset == 0
                         else np.searchsorted(ordered, ordered[index] + offset))
            if (neighbour < count and ordered[neighbour] == ordered[index] + offset
                    and not isolated[index] and not isolated[neighbour]):
                first, second = root(index), root(neighbour)
                if first != second:
                    parent[max(first, second)] = min(first, second)
    component_flagged = np.zeros(count, dtype=np.bool_)
    for index in range(count):
        if flagged[index]:
            component_flagged[root(index)] = True
    connected = np.empty(count, dtype=np.bool_)
    for index in range(count):
        connected[index] = component_flagged[root(index)]
    return connected
