"""Stepping core: odometry under limits, collisions and contacts, goal, time limit, determinism."""

import math

import numpy as np
import pytest

from dlgp_cbf_ros.resources import world_path
from dlgp_cbf_ros.sim.simulator import Simulator
from dlgp_cbf_ros.sim.world import load_world, world_from_dict


def straight_world(obstacles=(), time_limit=30.0, goal=(20.0, 0.0)):
    return world_from_dict({
        'name': 'test', 'robot': {'model': 'burger', 'preset': 'paper', 'start': [0, 0, 0]},
        'goal': list(goal), 'time_limit': time_limit, 'obstacles': list(obstacles)})


def test_odometry_integrates_commands_under_the_limits(make_sim):
    sim = make_sim(straight_world())
    for _ in range(20):  # 2 s at a command above the 0.8 m/s cap
        sim.step(1.0, 0.0)
    # Ramp at 1 m/s^2 in 0.01 s zero-order-hold substeps for 0.8 s, then 1.2 s at 0.8 m/s.
    ramp = sum(0.01 * 0.01 * k for k in range(1, 81))
    assert sim.time == pytest.approx(2.0)
    assert sim.pose[0] == pytest.approx(ramp + 1.2 * 0.8, abs=1e-9)
    assert sim.velocity == (pytest.approx(0.8), 0.0)
    sim.step(0.0, 10.0)  # turn: w ramps at 4 rad/s^2 for 0.1 s, v decelerates to 0.7
    assert sim.velocity == (pytest.approx(0.7), pytest.approx(0.4))


def test_collision_detected_when_driven_into_an_obstacle(make_sim):
    sim = make_sim(straight_world([{'shape': 'cylinder', 'radius': 0.3, 'position': [2.0, 0.0]}]))
    while sim.episode.running:
        sim.step(0.8, 0.0)
    assert sim.episode.state == 'collision' and sim.collided
    # Stopped at the first substep of contact: at most one substep of travel inside.
    assert -0.8 * 0.01 <= sim.min_clearance() <= 0.0
    assert sim.velocity == (0.0, 0.0)
    with pytest.raises(RuntimeError, match='episode ended'):
        sim.step(0.1, 0.0)


def test_contact_with_a_static_obstacle_records_point_and_robot_velocity(make_sim):
    sim = make_sim(straight_world([{'name': 'pole', 'shape': 'cylinder', 'radius': 0.3,
                                    'position': [2.0, 0.0]}]))
    assert sim.contact is None
    while sim.episode.running:
        sim.step(0.8, 0.0)
    contact = sim.contact
    assert contact.time == sim.episode.time
    assert contact.obstacle == 'pole' and contact.obstacle_velocity == (0.0, 0.0)
    assert -0.8 * 0.01 <= contact.clearance <= 0.0
    assert contact.center_distance == pytest.approx(contact.clearance + 0.124)
    assert contact.point == pytest.approx((1.7, 0.0))
    assert contact.robot_position == pytest.approx(sim.pose[:2])
    # The velocity of the contact substep, not the stop that follows it.
    assert contact.robot_velocity == pytest.approx((0.8, 0.0))
    assert contact.approach_speed == pytest.approx(0.8)


def test_contact_depth_is_kept_when_a_grazing_obstacle_is_gone_by_the_end_of_the_step(make_sim):
    # A still robot; a cylinder passes at 0.6 m/s with 0.5 mm of overlap at its closest, which
    # lasts 0.07 s and starts at t = 1.005 s: over before the step ends at 1.1 s.
    half_chord = math.sqrt(0.424 ** 2 - 0.4235 ** 2)
    sim = make_sim(straight_world([{'name': 'passer', 'shape': 'cylinder', 'radius': 0.3,
                                    'position': [0.4235, -(0.6 * 1.005 + half_chord)],
                                    'velocity': [0.0, 0.6]}]))
    while sim.episode.running:
        sim.step(0.0, 0.0)
    contact = sim.contact
    assert 1.0 < contact.time <= 1.1 and sim.time == pytest.approx(1.1)
    assert contact.clearance <= 0.0 < sim.min_clearance()
    assert contact.obstacle_velocity == (0.0, 0.6)
    assert contact.robot_velocity == (0.0, 0.0) and contact.approach_speed == 0.0


@pytest.mark.parametrize('seed', range(12))
def test_contact_pre_test_finds_the_contact_an_exact_check_at_every_substep_finds(
        make_sim, monkeypatch, seed):
    # Fast movers (constant velocity and waypoints), boxes and cylinders around a robot driving
    # random arcs: the first contact (substep, depth, obstacle) must not depend on the cheap
    # bound that skips exact clearance checks far from every obstacle.
    rng = np.random.default_rng(seed)
    obstacles = []
    for index in range(8):
        position = [float(c) for c in rng.uniform(-3.0, 3.0, 2)]
        if index % 4 == 0:
            obstacles.append({'name': f'box_{index}', 'shape': 'box', 'position': position,
                              'size': [float(rng.uniform(0.2, 1.0)), 0.3, 1.0],
                              'yaw': float(rng.uniform(-3.0, 3.0))})
        elif index % 4 == 1:
            obstacles.append({'name': f'path_{index}', 'shape': 'cylinder', 'radius': 0.2,
                              'speed': float(rng.uniform(0.5, 1.5)),
                              'waypoints': [position, [0.0, 0.0], [-position[0], position[1]]]})
        else:
            obstacles.append({'name': f'mover_{index}', 'shape': 'cylinder', 'radius': 0.2,
                              'position': position,
                              'velocity': [float(c) for c in rng.uniform(-1.0, 1.0, 2)]})
    starts = [o['waypoints'][0] if 'waypoints' in o else o['position'] for o in obstacles]
    world = straight_world([o for o, start in zip(obstacles, starts) if np.hypot(*start) > 1.0],
                           time_limit=20.0)
    commands = [(float(rng.uniform(-0.2, 0.8)), float(rng.uniform(-2.0, 2.0)))
                for _ in range(200)]
    runs = []
    for exact_everywhere in (False, True):
        sim = make_sim(world)
        if exact_everywhere:
            monkeypatch.setattr(sim, '_may_touch', lambda t: True)
        for command in commands:
            if not sim.episode.running:
                break
            sim.step(*command)
        runs.append((sim.episode, sim.contact, sim.pose))
    assert runs[0] == runs[1]


def test_speed_toward_nearest_obstacle_projects_the_robot_velocity(make_sim):
    sim = make_sim(straight_world([{'shape': 'cylinder', 'radius': 0.5, 'position': [3.0, 4.0]},
                                   {'shape': 'box', 'size': [1.0, 1.0, 1.0],
                                    'position': [-9.0, 0.0]}]))
    assert sim.speed_toward_nearest_obstacle() == 0.0
    for _ in range(5):
        sim.step(0.5, 0.0)
    x = sim.pose[0]
    # Nearest is the cylinder: the direction to its outline is the one to its centre.
    expected = sim.velocity[0] * (3.0 - x) / math.hypot(3.0 - x, 4.0)
    assert sim.speed_toward_nearest_obstacle() == pytest.approx(expected)
    while sim.pose[0] < 3.5:
        sim.step(0.5, 0.0)
    assert sim.speed_toward_nearest_obstacle() < 0.0  # past the cylinder, moving away
    assert math.isnan(make_sim(straight_world()).speed_toward_nearest_obstacle())


def test_clearance_is_center_distance_minus_footprint_radius(make_sim):
    sim = make_sim(straight_world([{'shape': 'cylinder', 'radius': 0.5, 'position': [3.0, 0.0]}]))
    assert sim.min_center_distance() == pytest.approx(2.5)
    assert sim.min_clearance() == pytest.approx(2.5 - 0.124)
    assert make_sim(straight_world()).min_clearance() == math.inf


def test_goal_reached_and_time_limit_end_the_episode(make_sim):
    sim = make_sim(load_world(world_path('empty')))
    while sim.episode.running:
        sim.step(0.65, 0.0)
    assert sim.episode.state == 'goal_reached'
    assert math.dist(sim.pose[:2], sim.world.goal) <= sim.world.goal_tolerance
    assert sim.episode.time < sim.time + 1e-9
    slow = make_sim(straight_world(time_limit=1.0))
    while slow.episode.running:
        slow.step(0.1, 0.0)
    assert slow.episode.state == 'time_limit' and slow.time == pytest.approx(1.0)


def test_non_finite_command_raises(make_sim):
    with pytest.raises(ValueError, match='non-finite'):
        make_sim(straight_world()).step(math.inf, 0.0)


def run(world, seed, steps=40):
    sim = Simulator(world, seed=seed)
    try:
        trace = []
        for k in range(steps):
            ranges = sim.scan().ranges
            odometry = sim.odometry(0.01, 0.01, 0.01)
            # A deterministic reactive "controller" so that scans feed back into the trajectory.
            front = ranges[np.isfinite(ranges) & (ranges > 0)]
            sim.step(0.6, 0.5 if front.size and front.min() < 2.0 else 0.0)
            trace.append((*sim.pose, *sim.velocity, *odometry[0], float(np.sum(front))))
        return np.array(trace)
    finally:
        sim.close()


def test_same_world_and_seed_give_identical_runs():
    world = load_world(world_path('one_crossing'))
    first, second = run(world, seed=3), run(world, seed=3)
    np.testing.assert_array_equal(first, second)
    assert not np.array_equal(first, run(world, seed=4))
