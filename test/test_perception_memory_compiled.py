"""The memory's compiled kernels give the results of the numpy code they replaced.

Trajectories and campaign results are reproduced bit for bit across the change, so each kernel
is compared here with the numpy version it replaced (as the module was on 2026-12-24), on
random inputs that reach its edge cases: blind, hidden and free cells, scans that wrap or not,
clockwise scans, beams with no return, cells leaving the grid, grids of changing width.

Cells, counts and decisions must be equal. Floats must be bit for bit equal where numpy's float64
``arctan2``, ``arcsin``, ``hypot``, ``sin`` and ``cos`` are libm's, as numba's are (CPUs without
AVX-512, as the VMs the project is measured on); with AVX-512 numpy may use SIMD versions that
differ from libm's in the last bits, so there they must agree to 2 ulp.
"""

import math

import numpy as np
import pytest
from scipy import ndimage

from dlgp_cbf_ros.perception.grid import GridGeometry, robot_centred_geometry
from dlgp_cbf_ros.perception.memory import (find_sorted, FreeSpace, MemoryParams,
                                            ObstacleMemory, outline_cells, RECORD,
                                            round_outline_cells, trust_value)
from dlgp_cbf_ros.perception.segmentation import background_cells

NUMPY_HAS_ITS_OWN_TRANSCENDENTALS = np._core._multiarray_umath.__cpu_features__.get(
    'AVX512F', False)


def assert_same_floats(got, expected):
    """Bit for bit, or to 2 ulp where numpy's float64 functions may not be libm's."""
    assert got.shape == expected.shape
    if NUMPY_HAS_ITS_OWN_TRANSCENDENTALS:
        np.testing.assert_array_max_ulp(got, expected, maxulp=2)
    else:
        assert got.tobytes() == expected.tobytes()


def assert_same_records(got, expected):
    assert got.dtype == expected.dtype and np.array_equal(got['cell'], expected['cell'])
    for field in ('seen_time', 'stored_since', 'travel', 'point'):
        assert_same_floats(got[field], expected[field])


class NumpyFreeSpace:
    """:class:`FreeSpace` as numpy code."""

    def __init__(self, ranges, angles, sensor, range_min, range_max):
        reference = FreeSpace(ranges, angles, sensor, range_min, range_max)
        self.sensor_xy, self.range_min = reference.sensor_xy, reference.range_min
        self.count, self.increment = reference.count, reference.increment
        self.start, self.wraps = reference.start, reference.wraps
        self.free, self.returned = reference.free.copy(), reference.returned.copy()

    def _windows(self, points, half_sizes):
        offsets = points - self.sensor_xy
        rho = np.hypot(offsets[:, 0], offsets[:, 1])
        bearing = np.mod(np.arctan2(offsets[:, 1], offsets[:, 0]) - self.start, 2.0 * math.pi)
        centre = bearing / self.increment
        with np.errstate(divide='ignore', invalid='ignore'):
            spread = np.arcsin(np.minimum(half_sizes / rho, 1.0)) / self.increment
            lo = np.ceil(centre - spread).astype(np.int64)
            hi = np.floor(centre + spread).astype(np.int64)
        narrow = lo > hi
        lo[narrow] = hi[narrow] = np.rint(centre[narrow]).astype(np.int64)
        if self.wraps:
            shift = np.where(lo < 0, self.count, 0)
            lo, hi = lo + shift, np.minimum(hi + shift, lo + shift + self.count - 1)
            valid = np.ones(len(points), dtype=bool)
        else:
            valid = (lo >= 0) & (hi < self.count)
            lo, hi = np.clip(lo, 0, self.count - 1), np.clip(hi, 0, self.count - 1)
        return lo, hi, rho, valid & (rho > half_sizes)

    def block(self, points, half_sizes):
        if self.count < 2 or len(points) == 0:
            return
        lo, hi, _, valid = self._windows(points, half_sizes)
        lo, hi = lo[valid], hi[valid]
        steps = np.zeros((2 * self.count if self.wraps else self.count) + 1, dtype=np.int64)
        np.add.at(steps, lo, 1)
        np.add.at(steps, hi + 1, -1)
        covered = np.cumsum(steps[:-1]) > 0
        if self.wraps:
            covered = covered[:self.count] | covered[self.count:]
        self.free[covered] = 0.0

    def _minimum(self, per_beam, lo, hi):
        values = np.concatenate([per_beam, per_beam, [np.inf]] if self.wraps
                                else [per_beam, [np.inf]])
        order = np.argsort(lo, kind='stable')
        bounds = np.empty(2 * len(lo), dtype=np.int64)
        bounds[0::2] = lo[order]
        bounds[1::2] = hi[order] + 1
        result = np.empty(len(lo))
        result[order] = np.minimum.reduceat(values, bounds)[0::2]
        return result

    def reach(self, points, half_sizes):
        reach = np.zeros(len(points))
        if self.count < 2 or len(points) == 0:
            return reach, np.hypot(*(np.reshape(points, (-1, 2)) - self.sensor_xy).T)
        lo, hi, rho, valid = self._windows(points, half_sizes)
        eligible = valid & (rho - half_sizes >= self.range_min)
        if np.any(eligible):
            reach[eligible] = self._minimum(self.free, lo[eligible], hi[eligible])
        return reach, rho

    def visible_free(self, points, half_sizes):
        reach, rho = self.reach(points, half_sizes)
        return reach > rho + half_sizes

    def returned_beyond(self, points, half_sizes):
        refuted = np.zeros(len(points), dtype=bool)
        if self.count < 2 or len(points) == 0:
            return refuted
        lo, hi, rho, valid = self._windows(points, half_sizes)
        if np.any(valid):
            beyond = self._minimum(self.returned, lo[valid], hi[valid])
            refuted[valid] = beyond > rho[valid] + half_sizes[valid]
        return refuted


class NumpyMemory(ObstacleMemory):
    """:class:`ObstacleMemory` with the numpy ``update``; returns the output as a tuple."""

    def update(self, geometry, seen_static, seen_cells, free_space, pose, stamp,
               seen_points=None):
        p = self.params
        points = geometry.centres(seen_static) if seen_points is None else seen_points
        path, turn = self._follow(geometry, pose)
        records = self.records
        lever = np.minimum(np.hypot(*(geometry.centres(records['cell'])
                                      - free_space.sensor_xy).T), free_space.range_min)
        records['travel'] += path + lever * turn
        _, static = find_sorted(seen_static, seen_cells)
        positions, found = find_sorted(records['cell'], seen_cells[~static])
        covered = positions[found]
        since = records['stored_since']
        since[covered[~self._aged(since[covered], stamp)]] = stamp
        positions, found = find_sorted(records['cell'], seen_static)
        refreshed = positions[found]
        records['seen_time'][refreshed] = stamp
        records['travel'][refreshed] = 0.0
        records['point'][refreshed] = points[found]
        stored = np.zeros(len(positions) - int(np.count_nonzero(found)), dtype=RECORD)
        stored['cell'], stored['point'] = seen_static[~found], points[~found]
        stored['seen_time'] = stored['stored_since'] = stamp
        records = np.insert(records, positions[~found], stored)
        _, seen = find_sorted(seen_cells, records['cell'])
        unseen = records[~seen]
        cells = unseen['cell']
        centres = geometry.centres(cells)
        half = np.full(len(cells), geometry.resolution / math.sqrt(2.0))
        rho = np.hypot(*(centres - free_space.sensor_xy).T)
        blind = rho - half < free_space.range_min
        cleared = np.zeros(len(cells), dtype=bool)
        cleared[blind] = free_space.returned_beyond(centres[blind], half[blind])
        free_space.block(centres[blind & ~cleared], half[blind & ~cleared])
        cleared[~blind] = free_space.visible_free(centres[~blind], half[~blind])
        age = stamp - unseen['seen_time']
        timeout = np.where(blind, p.blind_timeout, p.static_timeout)
        trust = 1.0 - np.maximum(age / timeout, unseen['travel'] / p.max_travel)
        forgotten = ~cleared & (trust < -1e-9)
        kept = ~(cleared | forgotten)
        keep = seen.copy()
        keep[~seen] = kept
        self.records = records[keep]
        return (cells[kept], unseen['point'][kept], trust_value(trust[kept]),
                int(np.count_nonzero(blind & kept)), int(np.count_nonzero(cleared)),
                int(np.count_nonzero(forgotten)))


def numpy_outline_cells(geometry, centres, a, b, theta):
    centres = np.asarray(centres, dtype=float).reshape(-1, 2)
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    counts = [max(8, int(math.ceil(2.0 * math.pi * max(ak, bk) / (0.5 * geometry.resolution))))
              for ak, bk in zip(a, b)]
    sample_owner = np.repeat(np.arange(len(counts)), counts)
    first = np.concatenate([[0], np.cumsum(counts)[:-1]]).astype(np.int64)
    index = np.arange(len(sample_owner)) - first[sample_owner]
    phase = index * np.repeat([2.0 * math.pi / count for count in counts], counts)
    cos = np.repeat([math.cos(angle) for angle in theta], counts)
    sin = np.repeat([math.sin(angle) for angle in theta], counts)
    u, v = a[sample_owner] * np.cos(phase), b[sample_owner] * np.sin(phase)
    points = np.column_stack([centres[sample_owner, 0] + cos * u - sin * v,
                              centres[sample_owner, 1] + sin * u + cos * v])
    rows, cols, inside = geometry.cell_of(points)
    size = geometry.width * geometry.height
    keys = np.unique(sample_owner[inside] * size + rows[inside] * geometry.width + cols[inside])
    owner, cells = np.divmod(keys, size)
    return cells, owner


def numpy_round_outline_cells(geometry, free_space, centres, radii, seen):
    rings, owner = numpy_outline_cells(geometry, centres, radii, radii, np.zeros(len(radii)))
    cells, first = np.unique(rings, return_index=True)
    _, in_scan = find_sorted(seen, cells)
    cells, owner = cells[~in_scan], owner[first[~in_scan]]
    cell_centres = geometry.centres(cells)
    offsets = cell_centres - centres[owner]
    points = centres[owner] + radii[owner, None] * offsets / np.hypot(*offsets.T)[:, None]
    keep = ~free_space.visible_free(cell_centres, np.full(len(cells), geometry.resolution
                                                          / math.sqrt(2.0)))
    return cells[keep], points[keep]


def random_scan(rng, beams=None):
    """Ranges, angles (wrapping or not, counter-clockwise or not) and the valid interval."""
    beams = beams or int(rng.integers(2, 400))
    field = float(rng.choice([2.0 * math.pi, rng.uniform(0.5, 6.0)]))
    angles = -0.5 * field + np.arange(beams) * (field / beams if field > 6.28 else
                                                field / (beams - 1))
    if rng.random() < 0.3:
        angles = angles[::-1].copy()
    ranges = rng.uniform(0.02, 6.0, beams)
    kind = rng.random(beams)
    ranges[kind < 0.15] = np.inf
    ranges[(kind >= 0.15) & (kind < 0.2)] = -np.inf
    ranges[(kind >= 0.2) & (kind < 0.23)] = np.nan
    return ranges, angles, float(rng.choice([0.1, 0.9])), float(rng.choice([3.5, 8.0]))


def random_discs(rng, sensor, count):
    points = sensor[:2] + rng.normal(size=(count, 2)) * rng.uniform(0.1, 3.0)
    if count:
        points[rng.random(count) < 0.05] = sensor[:2]      # a disc on the sensor
    return points, rng.uniform(0.0, 0.4, count)


@pytest.mark.parametrize('seed', range(4))
def test_beam_queries_give_the_numpy_versions_bits(seed):
    rng = np.random.default_rng(seed)
    for _ in range(150):
        sensor = np.array([*rng.uniform(-3.0, 3.0, 2), rng.uniform(-math.pi, math.pi)])
        scan = random_scan(rng)
        compiled = FreeSpace(*scan[:2], sensor, *scan[2:])
        reference = NumpyFreeSpace(*scan[:2], sensor, *scan[2:])
        for _ in range(3):
            points, half = random_discs(rng, sensor, int(rng.integers(0, 60)))
            for query in ('visible_free', 'returned_beyond'):
                expected = getattr(reference, query)(points, half)
                assert np.array_equal(getattr(compiled, query)(points, half), expected)
            reach, rho = compiled.reach(points, half)
            expected_reach, expected_rho = reference.reach(points, half)
            assert_same_floats(reach, expected_reach)
            assert_same_floats(rho, expected_rho)
            points, half = random_discs(rng, sensor, int(rng.integers(0, 5)))
            compiled.block(points, half)
            reference.block(points, half)
            assert np.array_equal(compiled.free, reference.free)


@pytest.mark.parametrize('seed', range(4))
def test_outline_rasterisation_gives_the_numpy_versions_cells(seed):
    rng = np.random.default_rng(seed)
    geometry = GridGeometry(0.05, -3.0, -2.0, 120, 90)
    for _ in range(100):
        count = int(rng.integers(1, 6))
        args = (rng.uniform(-3.5, 3.5, (count, 2)), rng.uniform(0.01, 1.5, count),
                rng.uniform(0.01, 1.5, count), rng.uniform(-4.0, 4.0, count))
        for got, expected in zip(outline_cells(geometry, *args),
                                 numpy_outline_cells(geometry, *args)):
            assert got.dtype == np.int64 and np.array_equal(got, expected)


@pytest.mark.parametrize('seed', range(4))
def test_round_outline_cells_give_the_numpy_versions_cells_and_points(seed):
    rng = np.random.default_rng(seed)
    geometry = GridGeometry(0.05, -3.0, -3.0, 120, 120)
    for _ in range(100):
        sensor = np.array([*rng.uniform(-1.0, 1.0, 2), rng.uniform(-math.pi, math.pi)])
        scan = random_scan(rng)
        count = int(rng.integers(1, 5))
        centres = sensor[:2] + rng.uniform(-2.5, 2.5, (count, 2))
        radii = rng.uniform(0.05, 0.6, count)
        rings, _ = numpy_outline_cells(geometry, centres, radii, radii, np.zeros(count))
        seen = np.unique(rng.choice(rings, size=len(rings) // 2)) if len(rings) else rings
        cells, points = round_outline_cells(geometry, FreeSpace(*scan[:2], sensor, *scan[2:]),
                                            centres, radii, seen)
        expected_cells, expected_points = numpy_round_outline_cells(
            geometry, NumpyFreeSpace(*scan[:2], sensor, *scan[2:]), centres, radii, seen)
        assert np.array_equal(cells, expected_cells)
        assert_same_floats(points, expected_points)


@pytest.mark.parametrize('seed', range(3))
def test_memory_update_gives_the_numpy_versions_records_and_cells(seed):
    # Obstacle points fixed in odom, seen from a wandering sensor with random scans: the
    # records and the output of every update, and the beams blocked, must match.
    rng = np.random.default_rng(seed)
    # The numpy version predates too-close bearings and shadows (test_perception_memory.py
    # tests them).
    params = MemoryParams(static_timeout=0.6, blind_timeout=1.5, max_travel=2.0,
                          background_age=0.3, too_close_bearings=False,
                          too_close_shadows=False)
    compiled, reference = ObstacleMemory(params), NumpyMemory(params)
    obstacles = rng.uniform(-4.0, 4.0, (300, 2))
    pose = np.zeros(3)
    for step in range(150):
        pose = pose + [*rng.normal(0.0, 0.08, 2), rng.normal(0.0, 0.2)]
        size = 6.0 if step < 75 else 5.0            # the grid's width changes once
        geometry = robot_centred_geometry(pose[:2], 0.1, size)
        rows, cols, inside = geometry.cell_of(obstacles[rng.random(len(obstacles)) < 0.6])
        seen_cells = np.unique(rows[inside] * geometry.width + cols[inside])
        seen_static = seen_cells[rng.random(len(seen_cells)) < 0.8]
        if step % 10 == 0:      # static cells not among the seen: stored, then sorted out
            seen_cells = np.setdiff1d(seen_cells, seen_static[::3])
        points = geometry.centres(seen_static) + rng.uniform(-0.05, 0.05,
                                                             (len(seen_static), 2))
        scan = random_scan(rng, beams=int(rng.integers(2, 720)))
        free_compiled = FreeSpace(*scan[:2], pose, *scan[2:])
        free_reference = NumpyFreeSpace(*scan[:2], pose, *scan[2:])
        stamp = 0.1 * step
        got = compiled.update(geometry, seen_static, seen_cells, free_compiled, pose, stamp,
                              points)
        expected = reference.update(geometry, seen_static, seen_cells, free_reference, pose,
                                    stamp, points)
        assert_same_records(compiled.records, reference.records)
        assert np.array_equal(got.cells, expected[0])
        assert_same_floats(got.points, expected[1])
        assert np.array_equal(got.values, expected[2])
        assert (got.blind, got.cleared, got.forgotten) == expected[3:]
        assert np.array_equal(free_compiled.free, free_reference.free)
        established = compiled.established(geometry, seen_cells, stamp + 0.1)
        assert np.array_equal(established,
                              reference.established(geometry, seen_cells, stamp + 0.1))


@pytest.mark.parametrize('seed', range(4))
def test_background_is_the_eight_connected_labelling_of_the_occupied_cells(seed):
    rng = np.random.default_rng(seed)
    geometry = GridGeometry(0.1, 0.0, 0.0, int(rng.integers(3, 40)), int(rng.integers(3, 40)))
    for _ in range(100):
        size = geometry.width * geometry.height
        cells = rng.choice(size, size=int(rng.integers(1, size // 2 + 2)))   # repeats too
        established = rng.random(len(cells)) < 0.1
        grid = np.zeros(size, dtype=bool)
        grid[cells] = True
        labels, count = ndimage.label(grid.reshape(geometry.height, geometry.width),
                                      np.ones((3, 3), dtype=bool))
        component = labels.ravel()[cells]
        flagged = np.zeros(count + 1, dtype=bool)
        flagged[component[established]] = True
        assert np.array_equal(background_cells(geometry, cells, established),
                              flagged[component])
