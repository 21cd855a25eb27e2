"""LiDAR: range geometry, LaserScan conventions (CCW, 0 ahead, REP-117), pybullet agreement."""

import math

import numpy as np
import pytest
from hypothesis import given, HealthCheck, settings, strategies as st

from dlgp_cbf_ros.sim.lidar import cast_rays, make_scan, PrefetchedNormals
from dlgp_cbf_ros.sim.simulator import Simulator
from dlgp_cbf_ros.sim.world import world_from_dict


def world(obstacles, start=(0.0, 0.0, 0.0), sensor=None):
    return world_from_dict({
        'name': 'test', 'robot': {'model': 'burger', 'preset': 'paper', 'start': list(start)},
        'goal': [50.0, 50.0], 'sensor': sensor or {'type': 'vlp16'}, 'obstacles': obstacles})


def cylinder(x, y, radius=0.5, **extra):
    return {'shape': 'cylinder', 'radius': radius, 'position': [x, y], **extra}


@pytest.fixture
def simulator_of():
    created = []

    def make(*args, **kwargs):
        created.append(Simulator(world(*args, **kwargs)))
        return created[-1]
    yield make
    for sim in created:
        sim.close()


def bin_at(scan, angle):
    return int(round((angle - scan.angle_min) / scan.angle_increment)) % len(scan.ranges)


def test_range_to_a_cylinder_ahead_matches_geometry_within_noise(simulator_of):
    scan = simulator_of([cylinder(3.0, 0.0)]).scan()
    assert scan.ranges[bin_at(scan, 0.0)] == pytest.approx(2.5, abs=4 * 0.008)
    half_width = math.asin(0.5 / 3.0)
    seen = np.isfinite(scan.ranges)
    assert np.all(np.abs(scan.angles[seen]) <= half_width + scan.angle_increment)
    # Horizontal range of the tangent point region: sqrt(d^2 - r^2) at the silhouette.
    edge = bin_at(scan, half_width - 2 * scan.angle_increment)
    beta = scan.angles[edge]
    expected = 3.0 * math.cos(beta) - math.sqrt(0.25 - (3.0 * math.sin(beta)) ** 2)
    assert scan.ranges[edge] == pytest.approx(expected, abs=4 * 0.008)


def test_angles_are_counter_clockwise_with_zero_ahead(simulator_of):
    left = simulator_of([cylinder(0.0, 3.0)]).scan()
    assert left.ranges[bin_at(left, math.pi / 2)] == pytest.approx(2.5, abs=0.04)
    assert np.isinf(left.ranges[bin_at(left, -math.pi / 2)])
    turned = simulator_of([cylinder(0.0, 3.0)], start=(0.0, 0.0, math.pi / 2)).scan()
    assert turned.ranges[bin_at(turned, 0.0)] == pytest.approx(2.5, abs=0.04)


def test_rep117_no_return_is_inf_too_close_is_minus_inf_never_range_max(simulator_of):
    empty = simulator_of([]).scan()
    assert np.all(empty.ranges == np.inf)  # the floor is rejected by the height band
    close = simulator_of([cylinder(0.8, 0.0, radius=0.3)]).scan()
    assert close.ranges[bin_at(close, 0.0)] == -np.inf
    assert not np.any(np.isnan(close.ranges))
    assert not np.any(close.ranges == close.range_max)


def test_a_dropping_driver_reads_no_return_where_rep117_reads_too_close(simulator_of):
    # A short post 0.5 m ahead, in the blind zone: REP-117 -inf; a driver that drops such
    # returns reads +inf there, or the wall behind where a ring passes over the post.
    obstacles = [cylinder(0.8, 0.0, radius=0.3, height=0.3), cylinder(4.0, 0.0, radius=1.0)]
    report = simulator_of(obstacles).scan()
    drop = simulator_of(obstacles, sensor={'type': 'vlp16', 'too_close': 'drop'}).scan()
    ahead = bin_at(report, 0.0)
    assert report.ranges[ahead] == -np.inf
    assert drop.ranges[ahead] == pytest.approx(3.0, abs=0.05)
    assert not np.any(np.isneginf(drop.ranges))
    far = np.isfinite(report.ranges)
    assert np.array_equal(report.ranges[far], drop.ranges[far])
    with pytest.raises(ValueError, match='sensor.too_close'):
        world([], sensor={'type': 'vlp16', 'too_close': 'nan'})


def test_lds01_mode_has_360_beams_from_zero_and_a_short_range(simulator_of):
    sensor = {'type': 'lds01'}
    scan = simulator_of([cylinder(2.0, 0.0), cylinder(-5.0, 0.0)], sensor=sensor).scan()
    assert len(scan.ranges) == 360 and scan.angle_min == 0.0
    assert scan.angle_increment == pytest.approx(math.radians(1.0))
    assert (scan.range_min, scan.range_max, scan.scan_time) == (0.12, 3.5, 0.2)
    assert scan.ranges[0] == pytest.approx(1.5, abs=0.05)
    assert np.isinf(scan.ranges[180])  # 4.5 m behind: beyond 3.5 m


def test_points_are_the_3d_returns_consistent_with_the_scan(simulator_of):
    scan = simulator_of([cylinder(3.0, 0.0)]).scan(with_points=True)
    assert scan.points.shape[1] == 3 and len(scan.rings) == len(scan.points)
    kept = (scan.points[:, 2] + 0.230 >= 0.05) & (scan.points[:, 2] + 0.230 <= 2.0)
    horizontal = np.hypot(scan.points[kept, 0], scan.points[kept, 1])
    assert horizontal.min() == pytest.approx(np.min(scan.ranges[np.isfinite(scan.ranges)]))
    # The floor appears in the cloud (rings below the horizon) but never in the scan.
    assert np.any(scan.points[:, 2] < -0.2)


def test_noise_is_seeded():
    obstacles = [cylinder(3.0, 0.0)]
    scans = []
    for seed in (1, 1, 2):
        sim = Simulator(world(obstacles), seed=seed)
        scans.append(sim.scan().ranges)
        sim.close()
    np.testing.assert_array_equal(scans[0], scans[1])
    assert not np.array_equal(scans[0][np.isfinite(scans[0])], scans[2][np.isfinite(scans[2])])


def test_scan_rejects_wrong_shape():
    sim = Simulator(world([]))
    try:
        with pytest.raises(ValueError, match='shape'):
            make_scan(sim.lidar, np.zeros((3, 3)), np.random.default_rng(0), 0.0)
    finally:
        sim.close()


shape = st.one_of(
    st.builds(lambda x, y, r, h: cylinder(x, y, radius=r, height=h),
              st.floats(-6, 6), st.floats(-6, 6), st.floats(0.1, 1.0), st.floats(0.1, 1.5)),
    st.builds(lambda x, y, a, b, h, yaw: {'shape': 'box', 'size': [a, b, h], 'position': [x, y],
                                          'yaw': yaw},
              st.floats(-6, 6), st.floats(-6, 6), st.floats(0.1, 3.0), st.floats(0.1, 3.0),
              st.floats(0.1, 1.5), st.floats(-math.pi, math.pi)))


@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(shape, min_size=1, max_size=6), st.floats(-math.pi, math.pi))
def test_analytic_caster_agrees_with_pybullet_on_random_scenes(obstacles, yaw):
    scene = world(obstacles, start=(0.0, 0.0, yaw),
                  sensor={'type': 'vlp16', 'horizontal_resolution_deg': 1.0})
    if scene.snapshot(0.0).surface_distances(np.zeros(2)).min() < 0.05:
        return  # the sensor inside an obstacle: no meaningful ray test
    sim = Simulator(scene)
    try:
        analytic, reference = sim.cast('analytic'), sim.cast('pybullet')
        snapshot = scene.snapshot(0.0)
        args = (sim.lidar, sim.sensor_origin(), yaw)
        grown = cast_rays(*args, snapshot.grown(1e-3))
        shrunk = cast_rays(*args, snapshot.grown(-1e-3))
    finally:
        sim.close()
    # pybullet's hit is an exact hit of the surfaces moved by at most 1 mm ...
    assert np.all((reference >= grown - 1e-9) & (reference <= shrunk + 1e-9))
    # ... so both report the same hits wherever 1 mm cannot change the answer,
    unambiguous = np.isfinite(grown) == np.isfinite(shrunk)
    np.testing.assert_array_equal(np.isfinite(analytic)[unambiguous],
                                  np.isfinite(reference)[unambiguous])
    # and the ranges agree away from grazing edges, within what the 1 mm margin moves the hit
    # along the ray (more than 1 mm at oblique incidence: 1.001 mm was seen).
    firm = np.isfinite(shrunk) & np.isclose(shrunk, grown, rtol=0.0, atol=2e-3)
    assert np.all(np.abs(analytic[firm] - reference[firm])
                  <= shrunk[firm] - grown[firm] + 1e-9)


def test_prefetched_normals_are_the_generators_draws_in_order():
    direct = np.random.default_rng(7)
    prefetched = PrefetchedNormals(np.random.default_rng(7), 0.03, (16, 5))
    try:
        for _ in range(5):
            np.testing.assert_array_equal(prefetched.normal(0.0, 0.03, (16, 5)),
                                          direct.normal(0.0, 0.03, (16, 5)))
        with pytest.raises(ValueError, match='prefetched'):
            prefetched.normal(0.0, 0.01, (16, 5))
    finally:
        prefetched.close()
