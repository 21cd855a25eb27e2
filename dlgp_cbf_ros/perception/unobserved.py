"""Space no scan has proven free, and its frontier near the robot (an option of the memory).

A scan proves a cell free when every beam through it passed beyond it
(:meth:`~dlgp_cbf_ros.perception.memory.FreeSpace.visible_free`, outside the blind zone) or
returned from beyond it (:meth:`~dlgp_cbf_ros.perception.memory.FreeSpace.returned_beyond`, also
inside it). A static surface can only lie where no scan ever did, so a robot that keeps its
distance from the cells never proven free cannot meet a side of an obstacle it never saw: the
far side of a cylinder it drives around inside a VLP-16's 0.9 m minimum range, where the memory
holds only the side seen from afar. :class:`ObservedSpace` keeps, on the grid's odom lattice,
which cells some scan proved free, and reports the unobserved cells next to observed ones (the
frontier) within ``report_radius`` of the sensor; the pipeline adds them to the barrier's cells
as remembered static cells.

Nothing can prove the blind zone free at the first scan, and the robot stands there: that disc
(``range_min`` plus half a cell diagonal) counts as observed, and so does the robot's footprint
at every scan. Observed cells are never forgotten while they are on the grid (what moves into
them is tracked); cells leaving the grid are. With ``blind_zone_only`` only the frontier inside
the minimum range is reported (measured: docs/perception.md, "Unobserved frontier").
"""

import math

import numpy as np
from scipy import ndimage

from dlgp_cbf_ros.perception.memory import reindexed_cells

# A cell's side neighbours (and itself): beside an observed cell means sharing a side with it.
FOUR_CONNECTED = ndimage.generate_binary_structure(2, 1)
# And with its corners: beside an obstacle means touching one of its cells, corner to corner too.
EIGHT_CONNECTED = np.ones((3, 3), dtype=bool)


class ObservedSpace:
    """Cells proven free by some scan, on the perception grid (module docstring).

    Parameters
    ----------
    observe_radius : float
        Cells whose centre is within this distance of the sensor are tested each scan [m].
    report_radius : float
        Frontier cells within this distance of the sensor are reported [m].
    footprint_radius : float
        Cells within this distance of the sensor count as observed at every scan [m].
    blind_zone_only : bool
        Report only the frontier cells that are also in the blind zone (within the scan's
        ``range_min`` plus half a cell diagonal). Beyond its minimum range the sensor still
        proves a cell free, or sees it occupied, once a beam reaches it; inside, it never
        will.
    """

    def __init__(self, observe_radius=2.5, report_radius=1.5, footprint_radius=0.124,
                 blind_zone_only=False):
        if not 0.0 < report_radius <= observe_radius:
            raise ValueError(f'need 0 < report_radius <= observe_radius, got {report_radius}, '
                             f'{observe_radius}')
        if not footprint_radius >= 0.0:
            raise ValueError(f'footprint_radius must be >= 0, got {footprint_radius}')
        self.observe_radius = float(observe_radius)
        self.report_radius = float(report_radius)
        self.footprint_radius = float(footprint_radius)
        self.blind_zone_only = bool(blind_zone_only)
        self.geometry = None
        self.observed = None    # bool (height, width) on self.geometry

    def _follow(self, geometry):
        """Move the observed cells onto ``geometry`` (same lattice); False on a fresh start."""
        old, previous = self.geometry, self.observed
        self.geometry = geometry
        self.observed = np.zeros((geometry.height, geometry.width), dtype=bool)
        if old is None or old.resolution != geometry.resolution:
            return False
        cells, inside = reindexed_cells(np.flatnonzero(previous), old, geometry)
        self.observed.ravel()[cells[inside]] = True
        return True

    def update(self, geometry, free_space, occupied):
        """Mark what this scan proves free; return the frontier cells to report.

        Parameters
        ----------
        geometry : GridGeometry
            This scan's grid.
        free_space : FreeSpace
            This scan's ray evidence (with the memory's blind cells blocked).
        occupied : numpy.ndarray, shape (K,), int64
            Flat indices of the cells already reported (seen, remembered, coasting): never
            frontier, and a frontier cell must touch one of them (8-neighbourhood).

        Returns
        -------
        numpy.ndarray, shape (N,), int64
            Sorted flat indices of unobserved cells within ``report_radius`` of the sensor
            (and in the blind zone with ``blind_zone_only``) with an observed 4-neighbour and an
            ``occupied`` 8-neighbour.
        """
        resolution = geometry.resolution
        half = resolution / math.sqrt(2.0)
        report_radius = self.report_radius
        if self.blind_zone_only:
            report_radius = min(report_radius, free_space.range_min + half)
        followed = self._follow(geometry)
        sensor = free_space.sensor_xy
        # The window of cells around the sensor that can be tested, as (rows, cols) slices.
        col0 = max(0, int(math.floor((sensor[0] - self.observe_radius - geometry.origin_x)
                                     / resolution)))
        col1 = min(geometry.width, int(math.ceil((sensor[0] + self.observe_radius
                                                  - geometry.origin_x) / resolution)))
        row0 = max(0, int(math.floor((sensor[1] - self.observe_radius - geometry.origin_y)
                                     / resolution)))
        row1 = min(geometry.height, int(math.ceil((sensor[1] + self.observe_radius
                                                   - geometry.origin_y) / resolution)))
        if col0 >= col1 or row0 >= row1:
            return np.zeros(0, dtype=np.int64)
        xs = geometry.origin_x + (np.arange(col0, col1) + 0.5) * resolution
        ys = geometry.origin_y + (np.arange(row0, row1) + 0.5) * resolution
        distance = np.hypot(xs[None, :] - sensor[0], ys[:, None] - sensor[1])
        window = self.observed[row0:row1, col0:col1]
        window |= distance <= self.footprint_radius
        if not followed:
            window |= distance <= free_space.range_min + half
        rows, cols = np.nonzero(~window & (distance <= self.observe_radius))
        if len(rows):
            centres = np.column_stack([xs[cols], ys[rows]])
            radii = np.full(len(rows), half)
            proven = (free_space.visible_free(centres, radii)
                      | free_space.returned_beyond(centres, radii))
            window[rows[proven], cols[proven]] = True
        beside_observed = ndimage.binary_dilation(window, FOUR_CONNECTED)
        # Only beside an obstacle: an unobserved cell with open space behind it can never be
        # proven free once it is in the blind zone (no return proves nothing there), and the
        # robot would wait in front of it for ever.
        solid = np.zeros_like(window)
        rows, cols = np.divmod(np.asarray(occupied, dtype=np.int64), geometry.width)
        inside = (rows >= row0) & (rows < row1) & (cols >= col0) & (cols < col1)
        solid[rows[inside] - row0, cols[inside] - col0] = True
        beside_solid = ndimage.binary_dilation(solid, EIGHT_CONNECTED)
        frontier_rows, frontier_cols = np.nonzero(~window & ~solid & beside_observed
                                                  & beside_solid
                                                  & (distance <= report_radius))
        return np.sort((frontier_rows + row0) * geometry.width + (frontier_cols + col0))
