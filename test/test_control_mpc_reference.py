"""MPC-DCBF equals the authors' published planner on fixed static scenes (first control).

Provenance of the expected numbers: the authors' repository (Jian et al., ICRA 2023,
github.com/jianzhuozhuTHU/MPC-D-CBF) at commit 1b355cca60453af41913d35d84d8d869ca9bfde2,
``local_planner/scripts/local_planner.py``, run unmodified with CasADi 3.8.2 / IPOPT (their
options: max_iter 2000, print_level 0, acceptable_tol 1e-3, acceptable_obj_change_tol 1e-3) and
rospy plus the ROS 1 messages replaced by stand-ins: a fresh ``Local_Planner`` per scene, its
``/curr_state``, ``/global_path`` and ``/obs_predict_pub`` callbacks fed with the scene, then one
call of its replanning timer callback; the expected command is ``input_sol[0]``, which their
``controller.py`` sends as ``cmd_vel``. Their path is what ``global_path_publisher.cpp`` emits for
``start`` and an end 0.05 m beyond ``goal`` (points 0.1 m apart, strictly short of the end), so its
last waypoint is ``goal``. Every ellipse was sent as 25 identical predictions (static obstacle,
so their one-step pairing offset changes nothing) and none is one their ``exceed_ob`` drops. Pose
and ellipses are exact in float32, their message type. Their bounds (v in [0.1, 1.2], down to
-0.1 within 1 m of the goal, |w| <= 1.2), cost and safe_dist 0.5 (Jackal) are used here too.

Their N = 25 has a 25th input and state that enter no cost and no barrier row, so the published
problem is our N = 24. Our first controls matched to 4e-8 (whole 24-step plans to 2e-7); with
N = 25 they differ by up to 9e-3. Only the numbers are kept here, none of their code.
"""

import dataclasses
import math

import numpy as np
import pytest
import yaml

from dlgp_cbf_ros.control.cbf_qp import SOLVED
from dlgp_cbf_ros.control.mpc_dcbf import MPCDCBF, MPCSettings
from dlgp_cbf_ros.nodes import controller_node
from dlgp_cbf_ros.resources import config_path

TOLERANCE = 1e-5  # achieved 4e-8; IPOPT stops at tol 1e-8 on the scaled problem
PUBLISHED_SAFE_DISTANCE = 0.5  # Jackal; the project's TurtleBot uses 0.15
SCENES = {  # pose (x, y, theta), path start, goal, ellipses (x, y, a, b, theta), their (v0, w0)
    'one_ellipse_ahead_turn_at_the_bounds': dict(
        pose=(0.375, 0.0625, 0.0), start=(0.0, 0.0), goal=(4.0, 0.0),
        ellipses=[(1.5, 0.125, 0.375, 0.25, 0.5)],
        expected=(0.09999999051690985, 1.200000010589195)),
    'diagonal_path_two_ellipses': dict(
        pose=(0.25, -0.125, 0.25), start=(0.0, 0.0), goal=(3.2, 2.4),
        ellipses=[(1.25, 1.0, 0.5, 0.25, -0.75), (0.5, 0.75, 0.25, 0.25, 0.0)],
        expected=(0.6547648461336993, 0.21538387372334916)),
    'three_ellipses_heading_off_the_path': dict(
        pose=(-0.5, 0.3125, 0.75), start=(-1.0, 0.0), goal=(2.84, 1.12),
        ellipses=[(0.75, 0.5, 0.375, 0.25, 1.0), (0.5, -0.5, 0.5, 0.25, 0.0),
                  (1.5, 1.125, 0.25, 0.125, 0.25)],
        expected=(0.9461703448023998, 0.02195931716154005)),
    'near_the_goal_below_the_cruise_speed': dict(
        pose=(2.125, 0.375, -0.5), start=(0.0, 0.0), goal=(2.9, 0.0),
        ellipses=[(2.625, -0.25, 0.125, 0.125, 0.0)],
        expected=(0.0870540686402437, 1.1999999413289233)),
    'no_obstacles_off_the_path': dict(
        pose=(0.125, 0.25, -0.5), start=(0.0, 0.0), goal=(1.8, -2.4),
        ellipses=[],
        expected=(0.7934612730894384, -1.1999999550124505)),
}


@pytest.fixture(scope='module')
def published_mpc():
    """Our defaults with the published robot bounds and safe distance."""
    settings = dataclasses.replace(
        MPCSettings(), safe_distance=PUBLISHED_SAFE_DISTANCE, max_obstacles=3,
        max_linear_speed=1.2, max_angular_speed=1.2, min_linear_speed=-0.1)
    return MPCDCBF(settings)


@pytest.mark.parametrize('name', SCENES)
def test_first_control_matches_the_published_planner(published_mpc, name):
    scene = SCENES[name]
    tracks = np.reshape([list(ellipse) + [0.0] * 4 for ellipse in scene['ellipses']], (-1, 9))
    published_mpc.reset()  # theirs solves every step from scratch
    command, status = published_mpc.solve(scene['pose'], scene['goal'], tracks,
                                          path_start=scene['start'])
    assert status.status == SOLVED, status.reason
    np.testing.assert_allclose(command, scene['expected'], rtol=0.0, atol=TOLERANCE)


def test_shipped_defaults_are_the_published_horizon_step_decay_spacing_and_solver():
    defaults = MPCSettings()
    published = dict(horizon=24, time_step=0.1, gamma=0.3, reference_spacing=0.1,
                     cruise_min_speed=0.1, reverse_speed=0.1, goal_slow_radius=1.0,
                     max_iter=2000, acceptable_tol=1e-3)
    assert {name: getattr(defaults, name) for name in published} == published
    shipped = yaml.safe_load(config_path('controller_mpc_dcbf.yaml').read_text())
    shipped = shipped['controller_node']['ros__parameters']
    declared = {spec.name: spec.default for spec in controller_node.PARAMETERS}
    for key, name in (('mpc_horizon', 'horizon'), ('mpc_time_step', 'time_step'),
                      ('mpc_gamma', 'gamma'), ('mpc_reference_spacing', 'reference_spacing'),
                      ('mpc_max_iter', 'max_iter')):
        assert math.isclose(shipped[key], published[name]), key
        assert math.isclose(declared[key], published[name]), key
