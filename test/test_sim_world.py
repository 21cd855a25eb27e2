"""World files: validation errors, shipped worlds, analytic obstacle motion and distances."""

import math

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from dlgp_cbf_ros.resources import share_dir
from dlgp_cbf_ros.sim.world import load_world, world_from_dict


def minimal(**extra):
    data = {'name': 't', 'robot': {'model': 'burger', 'preset': 'paper', 'start': [0, 0, 0]},
            'goal': [4.0, 0.0]}
    data.update(extra)
    return data


@pytest.mark.parametrize('name', ['paper', 'empty', 'one_static', 'one_crossing'])
def test_shipped_worlds_load(name):
    world = load_world(share_dir() / 'worlds' / f'{name}.yaml')
    assert world.name == name
    assert world.surface_distances(np.array(world.robot.start[:2]), 0.0).size == len(
        world.obstacles)


def test_paper_world_matches_the_papers_setup():
    world = load_world(share_dir() / 'worlds' / 'paper.yaml')
    assert world.robot.start[:2] == (-8.0, 3.0)
    np.testing.assert_array_equal(world.goal, [10.0, -2.0])
    assert world.sensor.type == 'vlp16'
    static = [o for o in world.obstacles if not o.is_dynamic]
    dynamic = [o for o in world.obstacles if o.is_dynamic]
    assert len(static) >= 3 and len(dynamic) >= 3
    speeds = {round(float(np.hypot(*o.velocity_at(0.0))), 3) for o in dynamic}
    assert len(speeds) == len(dynamic)


def test_unknown_key_is_rejected_naming_file_and_field(tmp_path):
    path = tmp_path / 'bad.yaml'
    path.write_text('name: x\nrobot: {model: burger, preset: paper, start: [0, 0, 0]}\n'
                    'goal: [1, 0]\nobstacles:\n  - {shape: cylinder, radius: 0.3, '
                    'position: [1, 1], colour: red}\n')
    with pytest.raises(ValueError, match=r'bad\.yaml: obstacles\[0\]\.colour: unknown key'):
        load_world(path)


@pytest.mark.parametrize('data, field', [
    (minimal(obstacles=[{'shape': 'cylinder', 'radius': -0.3, 'position': [1, 1]}]),
     r'obstacles\[0\]\.radius'),
    (minimal(goal=[1.0, float('nan')]), r'goal\[1\]'),
    (minimal(robot={'model': 'kobuki', 'preset': 'paper', 'start': [0, 0, 0]}), 'robot.model'),
    (minimal(robot={'model': 'burger', 'preset': 'paper', 'start': [0, 0]}), 'robot.start'),
    (minimal(time_limit=0.0), 'time_limit'),
    (minimal(sensor={'type': 'vlp16', 'range_min': 5.0, 'range_max': 4.0}), 'sensor.range_min'),
    (minimal(obstacles=[{'shape': 'box', 'size': [1, 1], 'position': [1, 1]}]),
     r'obstacles\[0\]\.size'),
    (minimal(obstacles=[{'shape': 'cylinder', 'radius': 0.3, 'waypoints': [[0, 0]],
                         'speed': 1.0}]), r'obstacles\[0\]\.waypoints'),
    (minimal(obstacles=[{'shape': 'cylinder', 'radius': 0.3, 'position': [0, 0],
                         'speed': 1.0}]), r'obstacles\[0\]\.speed'),
    ({'robot': {}, 'goal': [0, 0]}, 'name'),
])
def test_invalid_values_raise_naming_the_field(data, field):
    with pytest.raises(ValueError, match=rf'^my\.yaml: {field}'):
        world_from_dict(data, source='my.yaml')


def test_missing_file_is_a_value_error(tmp_path):
    with pytest.raises(ValueError, match='cannot read'):
        load_world(tmp_path / 'nope.yaml')


def test_constant_velocity_motion():
    world = world_from_dict(minimal(obstacles=[
        {'shape': 'cylinder', 'radius': 0.3, 'position': [1.0, 2.0], 'velocity': [0.5, -0.25]}]))
    np.testing.assert_allclose(world.obstacle_poses(4.0), [[3.0, 1.0, 0.0]])
    np.testing.assert_allclose(world.obstacle_velocities(4.0), [[0.5, -0.25]])


def test_obstacle_poses_are_each_obstacles_position_and_speeds_bound_its_motion():
    world = world_from_dict(minimal(obstacles=[
        {'shape': 'cylinder', 'radius': 0.3, 'position': [1.0, 2.0], 'velocity': [0.5, -0.25]},
        {'shape': 'box', 'size': [1.0, 0.5, 1.0], 'position': [-1.3, 0.7], 'yaw': 0.4},
        {'shape': 'cylinder', 'radius': 0.3, 'waypoints': [[0, 0], [2, 0]], 'speed': 0.7},
        {'shape': 'cylinder', 'radius': 0.2, 'position': [0.1, 0.2], 'velocity': [0.3, 0.4]}]))
    for t in (0.0, 0.1, 1.7, 3.3000000000000003):
        expected = [[*obstacle.position_at(t), obstacle.yaw] for obstacle in world.obstacles]
        assert world.obstacle_poses(t).tolist() == expected     # bit for bit
    assert [o.peak_speed for o in world.obstacles] == [pytest.approx(math.hypot(0.5, 0.25)),
                                                       0.0, 0.7, pytest.approx(0.5)]
    assert world.peak_obstacle_speed == 0.7
    assert world_from_dict(minimal()).peak_obstacle_speed == 0.0


def test_waypoint_loop_returns_and_open_path_stops():
    square = [[0, 0], [2, 0], [2, 2], [0, 2]]
    world = world_from_dict(minimal(obstacles=[
        {'shape': 'cylinder', 'radius': 0.3, 'waypoints': square, 'speed': 1.0, 'loop': True},
        {'shape': 'cylinder', 'radius': 0.3, 'waypoints': square, 'speed': 1.0}]))
    np.testing.assert_allclose(world.obstacle_poses(3.0)[:, :2], [[2, 1], [2, 1]])
    np.testing.assert_allclose(world.obstacle_poses(8.0 + 1.0)[:, :2], [[1, 0], [0, 2]])
    np.testing.assert_allclose(world.obstacle_velocities(3.0), [[0, 1], [0, 1]])
    np.testing.assert_allclose(world.obstacle_velocities(9.0), [[1, 0], [0, 0]])


@settings(max_examples=40, deadline=None)
@given(st.lists(st.tuples(st.floats(-5, 5), st.floats(-5, 5)), min_size=2, max_size=5,
                unique=True),
       st.floats(0.1, 2.0), st.floats(0.0, 60.0), st.booleans())
def test_waypoint_motion_never_exceeds_its_speed(points, speed, t, loop):
    points = np.round(np.array(points), 2)
    if np.any(np.hypot(*np.diff(points, axis=0).T) < 1e-2) or (
            loop and np.hypot(*(points[0] - points[-1])) < 1e-2):
        return
    world = world_from_dict(minimal(obstacles=[{'shape': 'cylinder', 'radius': 0.2,
                                                'waypoints': points.tolist(), 'speed': speed,
                                                'loop': loop}]))
    dt = 0.05
    moved = np.hypot(*(world.obstacle_poses(t + dt)[0, :2] - world.obstacle_poses(t)[0, :2]))
    assert moved <= speed * dt + 1e-9
    assert np.hypot(*world.obstacle_velocities(t)[0]) == pytest.approx(
        0.0 if not loop and t * speed >= np.hypot(*np.diff(points, axis=0).T).sum() else speed)


def test_surface_distances_of_cylinder_and_rotated_box():
    world = world_from_dict(minimal(obstacles=[
        {'shape': 'cylinder', 'radius': 0.5, 'position': [3.0, 0.0]},
        {'shape': 'box', 'size': [2.0, 1.0, 1.0], 'position': [0.0, 3.0], 'yaw': math.pi / 2}]))
    np.testing.assert_allclose(world.surface_distances(np.array([0.0, 0.0]), 0.0), [2.5, 2.0])
    np.testing.assert_allclose(world.surface_distances(np.array([3.0, 0.2]), 0.0)[0], -0.3)
    # Corner region of the rotated box: its corner (0.5, 4.0) is at distance sqrt(0.5^2 + 1^2).
    np.testing.assert_allclose(world.surface_distances(np.array([1.0, 5.0]), 0.0)[1],
                               math.hypot(0.5, 1.0))


def test_closest_surface_points_lie_on_the_outline_at_the_surface_distance():
    world = world_from_dict(minimal(obstacles=[
        {'shape': 'cylinder', 'radius': 0.5, 'position': [3.0, 0.0]},
        {'shape': 'box', 'size': [2.0, 1.0, 1.0], 'position': [0.0, 3.0], 'yaw': 0.4}]))
    snapshot = world.snapshot(0.0)
    # Points outside and inside both shapes, including the corner regions of the box.
    for point in np.random.default_rng(0).uniform(-2.0, 5.0, (500, 2)):
        closest = snapshot.closest_surface_points(point)
        np.testing.assert_allclose(np.hypot(*(closest - point).T),
                                   np.abs(snapshot.surface_distances(point)), atol=1e-12)
        on_outline = [snapshot.surface_distances(c)[i] for i, c in enumerate(closest)]
        np.testing.assert_allclose(on_outline, 0.0, atol=1e-12)
    np.testing.assert_allclose(snapshot.closest_surface_points(np.array([3.0, 0.0]))[0],
                               [3.5, 0.0])


def test_the_closest_point_of_one_obstacle_is_its_row_of_the_closest_points_of_all():
    world = world_from_dict(minimal(obstacles=[
        {'shape': 'cylinder', 'radius': 0.5, 'position': [3.0, 0.0]},
        {'shape': 'box', 'size': [2.0, 1.0, 1.0], 'position': [0.0, 3.0], 'yaw': 0.4},
        {'shape': 'box', 'size': [0.2, 4.0, 1.0], 'position': [-1.0, -1.0], 'yaw': -1.1}]))
    snapshot = world.snapshot(0.0)
    for point in np.random.default_rng(1).uniform(-3.0, 5.0, (300, 2)):
        every = snapshot.closest_surface_points(point)
        for index in range(len(every)):
            np.testing.assert_array_equal(snapshot.closest_surface_point(point, index),
                                          every[index])
