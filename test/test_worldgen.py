"""World generator: every family is valid, seeded, feasible by construction, true to its rules."""

from functools import lru_cache
import hashlib
import json
import math

import numpy as np
import pytest
import yaml

from dlgp_cbf_ros import campaign, worldgen
from dlgp_cbf_ros.sim.robot import MODELS
from dlgp_cbf_ros.sim.world import load_world, world_from_dict
from dlgp_cbf_ros.worldgen import (
    Arena, CLEAR_MARGIN, FAMILIES, generate, MOVER_GAP, parse_family_spec, random_world_dict,
    ROUTE_MARGIN, RouteFrame, shortest_route, static_snapshot, world_dict)

FOOTPRINT = MODELS['burger'].footprint_radius
STRUCTURED = tuple(f for f in FAMILIES if f != 'random')
PER_FAMILY = 4
# Positions and sizes are written rounded to 1 mm.
ROUNDING = 0.003

# random_world_dict(36, 0) as the generator produced it before the families were added: the
# world of run random_0_036 in the published 50-world campaign.
RANDOM_0_036 = {
    'name': 'random_0_036',
    'robot': {'model': 'burger', 'preset': 'paper', 'start': [-6.969, 0.131, -0.127]},
    'goal': [6.969, -1.648], 'sensor': {'type': 'vlp16', 'range_min': 0.1}, 'time_limit': 84.3,
    'obstacles': [
        {'shape': 'cylinder', 'radius': 0.241, 'position': [0.002, -0.395]},
        {'shape': 'cylinder', 'radius': 0.497, 'position': [-1.233, -1.295]},
        {'shape': 'cylinder', 'radius': 0.283, 'position': [-4.875, -0.316]},
        {'shape': 'cylinder', 'radius': 0.389, 'position': [-1.497, 0.118]},
        {'shape': 'cylinder', 'radius': 0.369, 'waypoints': [[4.323, 1.122], [0.174, -3.213]],
         'speed': 0.168, 'loop': True},
        {'shape': 'cylinder', 'radius': 0.217, 'waypoints': [[-0.182, -3.742], [1.209, 2.094]],
         'speed': 0.223, 'loop': True},
        {'shape': 'cylinder', 'radius': 0.299, 'waypoints': [[-3.683, -3.273], [-1.97, 2.477]],
         'speed': 0.396, 'loop': True}]}
# SHA-256 of the JSON (sorted keys) of random worlds 0-99 of seed 0 and 0-19 of seed 1, recorded
# before the families were added.
RANDOM_DIGEST = '01bbc45f0298a9f810b6a722d3ca6172f1cae2e2add1fa755bbac8f4f1e5090d'


@lru_cache(maxsize=None)
def generated(family, index, seed=0):
    return generate(family, index, seed)


def worlds_of(family):
    return [world_from_dict(generated(family, i).data) for i in range(PER_FAMILY)]


def statics(world):
    return [o for o in world.obstacles if not o.is_dynamic]


def movers(world):
    return [o for o in world.obstacles if o.is_dynamic]


def test_random_family_is_unchanged():
    assert random_world_dict(36, 0) == RANDOM_0_036
    assert world_dict('random', 36, 0) == RANDOM_0_036
    worlds = ([random_world_dict(i, 0) for i in range(100)]
              + [random_world_dict(i, 1) for i in range(20)])
    digest = hashlib.sha256(json.dumps(worlds, sort_keys=True).encode()).hexdigest()
    assert digest == RANDOM_DIGEST


@pytest.mark.parametrize('family', STRUCTURED)
def test_family_worlds_are_valid_and_named_by_family_seed_and_index(family):
    for index in range(PER_FAMILY):
        data = generated(family, index).data
        world = world_from_dict(data)
        assert world.name == f'{family}_0_{index:03d}'
        assert world.robot.model == 'burger' and world.robot.preset == 'paper'
        assert statics(world)


@pytest.mark.parametrize('family', FAMILIES)
def test_world_depends_only_on_family_seed_and_index(family):
    first = world_dict(family, 1, seed=0)
    assert world_dict(family, 1, seed=0) == first
    assert world_dict(family, 1, seed=1)['obstacles'] != first['obstacles']
    assert world_dict(family, 2, seed=0)['obstacles'] != first['obstacles']


def test_families_draw_different_worlds_for_the_same_seed_and_index():
    layouts = [json.dumps(world_dict(f, 0, 0)['obstacles']) for f in FAMILIES]
    assert len(set(layouts)) == len(FAMILIES)


def test_unknown_family_is_refused_with_the_list_of_families():
    with pytest.raises(ValueError, match='clutter, walls, traps, corridors, crowds'):
        generate('mazes', 0)


@pytest.mark.parametrize('family', STRUCTURED)
def test_start_and_goal_keep_clear_margin_over_every_obstacle_motion(family):
    for world in worlds_of(family):
        start = np.array(world.robot.start[:2])
        for t in np.arange(0.0, world.time_limit, 0.25):
            for end in (start, world.goal):
                assert world.surface_distances(end, t).min() >= FOOTPRINT + CLEAR_MARGIN - 1e-9


@pytest.mark.parametrize('family', STRUCTURED)
def test_movers_never_come_near_statics_or_each_other(family):
    for world in worlds_of(family):
        moving = [k for k, o in enumerate(world.obstacles) if o.is_dynamic]
        still = [k for k, o in enumerate(world.obstacles) if not o.is_dynamic]
        radii = np.array([world.obstacles[k].radius for k in moving])
        for t in np.arange(0.0, world.time_limit, 0.25):
            snapshot = world.snapshot(t)
            centres = snapshot.centers[moving]
            to_statics = snapshot.surface_distances_many(centres)[:, still].min(axis=1)
            assert np.all(to_statics - radii >= MOVER_GAP - 1e-9)
            gaps = (np.linalg.norm(centres[:, None] - centres[None], axis=2)
                    - radii[:, None] - radii[None])
            assert np.all(gaps[np.triu_indices(len(moving), 1)] >= MOVER_GAP - 1e-9)


def interior_points(obstacle, spacing=0.02, inset=0.005):
    """Points inside ``obstacle`` at least ``inset`` from its outline, shape (K, 2) [m]."""
    if obstacle.shape == 'cylinder':
        radii = np.arange(0.0, obstacle.radius - inset, spacing)
        points = [obstacle.position[None, :]]
        for radius in radii[1:]:
            angles = np.linspace(0.0, 2 * math.pi, max(6, int(2 * math.pi * radius / spacing)),
                                 endpoint=False)
            points.append(obstacle.position + radius * np.column_stack([np.cos(angles),
                                                                        np.sin(angles)]))
        return np.vstack(points)
    half = np.array(obstacle.size[:2]) / 2.0 - inset
    u, v = np.meshgrid(np.linspace(-half[0], half[0], max(2, int(2 * half[0] / spacing))),
                       np.linspace(-half[1], half[1], max(2, int(2 * half[1] / spacing))))
    local = np.column_stack([u.ravel(), v.ravel()])
    rotation = np.array([[math.cos(obstacle.yaw), -math.sin(obstacle.yaw)],
                         [math.sin(obstacle.yaw), math.cos(obstacle.yaw)]])
    return obstacle.position + local @ rotation.T


@pytest.mark.parametrize('family', STRUCTURED)
def test_static_obstacles_do_not_overlap(family):
    for world in worlds_of(family):
        snapshot = static_snapshot(world)
        for k, obstacle in enumerate(statics(world)):
            distances = np.delete(snapshot.surface_distances_many(interior_points(obstacle)),
                                  k, axis=1)
            if distances.size:
                assert distances.min() >= 0.0, f'{world.name}: {obstacle.name} overlaps'


def test_construction_check_reports_each_broken_rule():
    base = {'name': 'broken', 'robot': {'model': 'burger', 'preset': 'paper', 'start': [-5, 0, 0]},
            'goal': [5, 0]}
    pole = {'shape': 'cylinder', 'radius': 0.3, 'position': [0.0, 2.0]}
    clean = world_from_dict(dict(base, obstacles=[pole]))
    assert worldgen.construction_faults(clean, FOOTPRINT) == []
    near_goal = {'shape': 'cylinder', 'radius': 0.2, 'position': [5.7, 0.0]}
    through_pole = {'shape': 'cylinder', 'radius': 0.2, 'waypoints': [[-1, 2], [1, 2]],
                    'speed': 0.3, 'loop': True}
    across = {'shape': 'cylinder', 'radius': 0.2, 'waypoints': [[0, -1], [0, 1]], 'speed': 0.3,
              'loop': True}
    beside = {'shape': 'cylinder', 'radius': 0.2, 'waypoints': [[-1, 0], [1, 0]], 'speed': 0.3,
              'loop': True}
    faults = worldgen.construction_faults(world_from_dict(dict(
        base, obstacles=[pole, near_goal, through_pole, across, beside])), FOOTPRINT)
    assert faults == ['obstacle_1 comes within 0.5 m of the footprint at the goal',
                      'obstacle_2 sweeps within 0.1 m of a static obstacle',
                      'the sweeps of obstacle_3 and obstacle_4 come within 0.1 m']


@pytest.mark.parametrize('family', STRUCTURED)
def test_a_route_keeps_footprint_plus_margin_from_statics_in_the_arena(family):
    clearance = FOOTPRINT + ROUTE_MARGIN
    for index in range(PER_FAMILY):
        world = world_from_dict(generated(family, index).data)
        route = shortest_route(world, generated(family, index).arena, clearance)
        assert route.exists
        dense = np.vstack([a + s * (b - a) for a, b in zip(route.points[:-1], route.points[1:])
                           for s in np.linspace(0.0, 1.0, 5)])
        assert static_snapshot(world).surface_distances_many(dense).min() >= clearance
        assert np.linalg.norm(route.points[0] - world.robot.start[:2]) < 0.05
        assert np.linalg.norm(route.points[-1] - world.goal) < 0.05
        # The time limit follows one rule from the route length.
        assert world.time_limit == pytest.approx(3.0 * route.length / 0.65 + 20.0, abs=0.06)


def wall_world(door_width):
    """Return a 0.2 m wall across a 10 m route at x = 0 with a door centred 1 m to the left."""
    half_span, centre = 4.5, 1.0
    edges = [-half_span, centre - door_width / 2, centre + door_width / 2, half_span]
    pieces = [(low, high) for low, high in zip(edges[::2], edges[1::2])] if door_width else [
        (-half_span, half_span)]
    return world_from_dict({
        'name': 'wall', 'robot': {'model': 'burger', 'preset': 'paper', 'start': [-5, 0, 0]},
        'goal': [5, 0],
        'obstacles': [{'shape': 'box', 'size': [0.2, high - low, 1.0],
                       'position': [0.0, (low + high) / 2]} for low, high in pieces]})


ROUTE_ARENA = Arena(RouteFrame(np.array([-5.0, 0.0]), 0.0, 10.0), 4.0)


def test_route_check_passes_a_door_wider_than_the_footprint_and_margin():
    route = shortest_route(wall_world(0.6), ROUTE_ARENA, FOOTPRINT + ROUTE_MARGIN)
    assert route.exists
    crossing = route.points[np.argmin(np.abs(route.points[:, 0]))]
    assert abs(crossing[1] - 1.0) < 0.05
    # At least the polyline through the door centre, at most 8.3 % longer (8-connected grid).
    shortest = 2 * math.hypot(5.0, 1.0)
    assert shortest - 0.05 < route.length < 1.083 * shortest + 0.2


def test_route_check_finds_no_route_through_a_narrow_door_or_a_closed_wall():
    # 2 x (0.124 + 0.1) = 0.448 m > 0.4 m.
    assert not shortest_route(wall_world(0.4), ROUTE_ARENA, FOOTPRINT + ROUTE_MARGIN).exists
    assert not shortest_route(wall_world(0.0), ROUTE_ARENA, FOOTPRINT + ROUTE_MARGIN).exists
    # The same closed wall is passed around when the arena reaches beyond its ends.
    wide = Arena(ROUTE_ARENA.frame, 5.5)
    assert shortest_route(wall_world(0.0), wide, FOOTPRINT + ROUTE_MARGIN).exists


def test_generated_walls_are_passed_only_through_their_doors():
    gen = generated('walls', 0)
    world = world_from_dict(gen.data)
    # Fill every door of the first wall with a box of the wall's thickness.
    yaw, pieces = next(iter(wall_pieces(world).items()))
    direction = np.array([math.cos(yaw), math.sin(yaw)])
    plugs = [{'shape': 'box', 'size': [(b[0] - b[1] / 2) - (a[0] + a[1] / 2) + 0.02,
                                       a[2].size[1], 1.0],
              'position': (a[2].position + direction * (
                  ((a[0] + a[1] / 2) + (b[0] - b[1] / 2)) / 2 - a[0])).tolist(),
              'yaw': yaw} for a, b in zip(pieces, pieces[1:])]
    plugged = world_from_dict(dict(gen.data, obstacles=gen.data['obstacles'] + plugs))
    assert shortest_route(world, gen.arena, FOOTPRINT + ROUTE_MARGIN).exists
    assert not shortest_route(plugged, gen.arena, FOOTPRINT + ROUTE_MARGIN).exists


def test_about_half_the_worlds_leave_range_min_at_the_vlp16_default():
    sensors = [generated(f, i).data['sensor'] for f in STRUCTURED for i in range(PER_FAMILY)]
    defaults = [s for s in sensors if 'range_min' not in s]
    assert 0.25 * len(sensors) <= len(defaults) <= 0.75 * len(sensors)
    assert all(s['range_min'] == 0.1 for s in sensors if 'range_min' in s)
    default_world = world_from_dict(dict(generated('walls', 0).data, sensor=defaults[0]))
    assert default_world.sensor.range_min == 0.9


def test_clutter_has_8_to_15_cylinders_with_half_to_two_metre_gaps_and_movers():
    for world in worlds_of('clutter'):
        still = statics(world)
        assert 8 <= len(still) <= 15
        assert all(0.15 <= o.radius <= 0.4 for o in still)
        for o in still:
            gaps = [np.linalg.norm(o.position - p.position) - o.radius - p.radius
                    for p in still if p is not o]
            assert 0.5 - ROUNDING <= min(gaps) <= 2.0 + ROUNDING
        assert 1 <= len(movers(world)) <= 3


def wall_pieces(world):
    """Wall boxes grouped by wall: {yaw: [(along-wall centre, length)] sorted}."""
    walls = {}
    for o in world.obstacles:
        direction = np.array([math.cos(o.yaw), math.sin(o.yaw)])
        walls.setdefault(o.yaw, []).append((float(o.position @ direction), o.size[0], o))
    return {yaw: sorted(pieces, key=lambda p: p[0]) for yaw, pieces in walls.items()}


def test_walls_cross_the_route_with_one_or_two_doors_of_0_6_to_1_5_m():
    for world in worlds_of('walls'):
        walls = wall_pieces(world)
        assert 1 <= len(walls) <= 2
        route = world.goal - np.array(world.robot.start[:2])
        for yaw, pieces in walls.items():
            normal = np.array([-math.sin(yaw), math.cos(yaw)])
            offsets = [p[2].position @ normal for p in pieces]
            assert max(offsets) - min(offsets) < ROUNDING  # collinear pieces
            # Across the route: within 15 deg of its normal.
            assert abs(route @ normal) / np.linalg.norm(route) > math.cos(math.radians(15.5))
            doors = [(b[0] - b[1] / 2) - (a[0] + a[1] / 2) for a, b in zip(pieces, pieces[1:])]
            assert 1 <= len(doors) <= 2
            assert all(0.6 - ROUNDING <= d <= 1.5 + ROUNDING for d in doors)


def test_traps_are_u_shapes_open_toward_the_robot_right_in_front_of_the_goal():
    for world in worlds_of('traps'):
        boxes = [o for o in world.obstacles if o.shape == 'box']
        assert len(boxes) == 3
        bottom = min(boxes, key=lambda o: o.size[0] / o.size[1])
        arms = [o for o in boxes if o is not bottom]
        start = np.array(world.robot.start[:2])
        straight = start + np.linspace(0.0, 1.0, 2000)[:, None] * (world.goal - start)
        # Driving straight enters between the arms and meets the closed end.
        snapshot = world.snapshot(0.0)
        inside = snapshot.surface_distances_many(straight) < 0.0
        index = {id(o): k for k, o in enumerate(world.obstacles)}
        assert inside[:, index[id(bottom)]].any()
        assert not any(inside[:, index[id(arm)]].any() for arm in arms)
        assert world.surface_distances(world.goal, 0.0)[index[id(bottom)]] <= 2.5
        arm_gap = np.linalg.norm(arms[0].position - arms[1].position) - arms[0].size[1]
        assert 0.8 - ROUNDING <= arm_gap <= 2.5 + ROUNDING


def test_corridor_movers_come_toward_the_robot_and_leave_room_to_pass():
    for world in worlds_of('corridors'):
        walls = [o for o in world.obstacles if o.shape == 'box']
        assert len(walls) == 2 and walls[0].yaw == walls[1].yaw
        axis = np.array([math.cos(walls[0].yaw), math.sin(walls[0].yaw)])
        normal = np.array([-axis[1], axis[0]])
        centre = (walls[0].position + walls[1].position) / 2
        half_inner = abs((walls[0].position - centre) @ normal) - walls[0].size[1] / 2
        route = world.goal - np.array(world.robot.start[:2])
        assert abs(route @ axis) / np.linalg.norm(route) > 0.999
        moving = movers(world)
        assert 1 <= len(moving) <= 2
        lanes = [(o.waypoints[0] - centre) @ normal for o in moving]
        side = np.sign(sum(lanes)) or 1.0
        for mover, lane in zip(moving, lanes):
            sweep = mover.waypoints[1] - mover.waypoints[0]
            assert abs(sweep @ normal) < ROUNDING  # along the corridor
            assert mover.velocity_at(0.0) @ route < 0.0  # oncoming
            # The side away from the movers' lanes keeps a footprint + margin wide passage.
            free = half_inner + side * lane - mover.radius
            assert free >= 2 * (FOOTPRINT + ROUTE_MARGIN)


def test_crowds_mix_5_to_10_static_and_2_to_5_moving_cylinders():
    for world in worlds_of('crowds'):
        assert 5 <= len(statics(world)) <= 10
        assert 2 <= len(movers(world)) <= 5
        assert all(o.shape == 'cylinder' for o in world.obstacles)


@pytest.mark.parametrize('spec, message', [
    ('mazes:N=3', r"unknown world family 'mazes'.*random, clutter, walls, traps, corridors"),
    ('walls:M=3', r'walls:N=<count>\[,seed=S\].*families: random, clutter'),
    ('walls:N=3,speed=2', r"option 'speed=2'"),
    ('walls:seed=2', 'N=<count> >= 1 is required'),
    ('walls:N=0', 'N=<count> >= 1 is required'),
    ('walls:N=three', 'N must be an integer'),
    ('walls:N=2,N=3', "option 'N=3'"),
])
def test_world_spec_parser_names_the_problem_and_the_families(spec, message):
    with pytest.raises(ValueError, match=message):
        parse_family_spec(spec)


def test_world_spec_parser_reads_family_count_and_seed():
    assert parse_family_spec('corridors:N=12,seed=4') == ('corridors', 12, 4)
    assert parse_family_spec('random:N=3') == ('random', 3, 0)


def test_campaign_expands_family_specs_into_world_files(tmp_path):
    paths = campaign.expand_worlds(['walls:N=2,seed=1', 'random:N=1'], tmp_path)
    assert [p.name for p in paths] == ['walls_1_000.yaml', 'walls_1_001.yaml',
                                       'random_0_000.yaml']
    assert all(p.parent == tmp_path / 'worlds' for p in paths)
    assert yaml.safe_load(paths[0].read_text()) == world_dict('walls', 0, seed=1)
    assert load_world(paths[2]).name == 'random_0_000'
    with pytest.raises(ValueError, match='families: random, clutter'):
        campaign.expand_worlds(['mazes:N=2'], tmp_path)
    with pytest.raises(ValueError, match='use walls:N=<count>'):
        campaign.expand_worlds(['walls'], tmp_path)


def test_command_line_writes_worlds_for_inspection(tmp_path, capsys):
    assert worldgen.main(['--family', 'traps', '--count', '2', '--seed', '3',
                          '--out', str(tmp_path)]) == 0
    assert sorted(p.name for p in tmp_path.iterdir()) == ['traps_3_000.yaml', 'traps_3_001.yaml']
    assert load_world(tmp_path / 'traps_3_001.yaml').name == 'traps_3_001'
    assert 'traps_3_000.yaml' in capsys.readouterr().out


def test_gallery_draws_a_png_of_generated_worlds(tmp_path):
    from dlgp_cbf_ros.figures.world_gallery import draw_gallery
    path = draw_gallery(tmp_path / 'gallery.png', families=('walls', 'traps'), per_family=1)
    assert path.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'


def test_batched_surface_distances_match_the_single_point_ones():
    world = world_from_dict(generated('traps', 1).data)
    snapshot = world.snapshot(3.0)
    points = np.random.default_rng(0).uniform(-8.0, 8.0, size=(50, 2))
    batched = snapshot.surface_distances_many(points)
    assert batched.shape == (50, len(world.obstacles))
    for row, point in zip(batched, points):
        np.testing.assert_array_equal(row, snapshot.surface_distances(point))
    with pytest.raises(ValueError, match=r'shape \(N, 2\)'):
        snapshot.surface_distances_many(np.zeros(2))
    with pytest.raises(ValueError, match='finite'):
        snapshot.surface_distances_many([[0.0, np.nan]])
