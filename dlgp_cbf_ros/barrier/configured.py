"""Barriers built from a parameter set: the one place that maps parameters to a barrier.

The barrier node and the benchmarks use the same two calls, so a benchmark measures exactly the
barrier and the training-set selection that run in the stack:

* :func:`make_barrier` builds the barrier object named by ``params.barrier``;
* :func:`training_set` selects the points it is fitted on from the obstacle cells (DLGP-CBF
  downsampling, or GP-CBF's published sample selection).

``params`` is any object with the barrier node's parameter names as attributes (the node's
declared parameters, or :func:`load_barrier_config` for the packaged YAML files). No rclpy.
"""

from types import SimpleNamespace

import yaml

from dlgp_cbf_ros.barrier.dlgp_cbf import DLGPCBF
from dlgp_cbf_ros.barrier.dlgp_cbf_plus import DLGPCBFPlus
from dlgp_cbf_ros.barrier.gp_cbf import GPCBF
from dlgp_cbf_ros.barrier.sampling import downsample, gp_cbf_samples
from dlgp_cbf_ros.resources import config_path

BARRIERS = ('dlgp_cbf', 'gp_cbf', 'dlgp_cbf_plus')


def load_barrier_config(barrier, common=True):
    """Return the packaged parameters of ``config/barrier_<barrier>.yaml`` as attributes.

    Parameters
    ----------
    barrier : str
        One of :data:`BARRIERS`.
    common : bool
        Also read ``config/common.yaml`` (``leading_point_distance`` and the other shared
        parameters), as the launcher does.

    Returns
    -------
    types.SimpleNamespace
        One attribute per parameter.

    Raises
    ------
    ValueError
        If ``barrier`` is not a known barrier.
    """
    if barrier not in BARRIERS:
        raise ValueError(f'barrier must be one of {BARRIERS}, got {barrier!r}')
    values = {}
    names = (['common'] if common else []) + [f'barrier_{barrier}']
    for name in names:
        for section in yaml.safe_load(config_path(name).read_text()).values():
            values.update(section['ros__parameters'])
    return SimpleNamespace(**values)


def make_barrier(params):
    """Build the barrier selected by ``params.barrier`` with its parameters.

    Raises
    ------
    ValueError
        If ``params.barrier`` is unknown or a parameter is out of range.
    """
    if params.barrier == 'gp_cbf':
        return GPCBF(length_scale=params.gp_length_scale, noise=params.gp_noise,
                     robot_radius=params.robot_radius, motion_bound=params.motion_bound)
    if params.barrier == 'dlgp_cbf':
        return DLGPCBF(length_scale=params.length_scale, c_s=params.c_s,
                       d_shift=params.d_shift, nugget=params.nugget, weights=params.weights)
    if params.barrier == 'dlgp_cbf_plus':
        return DLGPCBFPlus(length_scale=params.plus_length_scale,
                           robot_radius=params.footprint_radius,
                           safety_margin=params.safety_margin, nugget=params.plus_nugget,
                           max_rows=params.plus_max_rows, split_speed=params.plus_split_speed,
                           row_horizon=params.approach_horizon,
                           mover_headway=params.plus_mover_headway)
    raise ValueError(f'barrier must be one of {BARRIERS}, got {params.barrier!r}')


def training_set(params, points, velocities, robot):
    """Select the training points of one fit from the obstacle cells.

    Parameters
    ----------
    params : object
        Barrier parameters (see the module docstring).
    points, velocities : array_like, shape (N, 2)
        Obstacle cell centres [m] and their velocities [m/s] in the odom frame.
    robot : array_like, shape (2,)
        Robot position at the fit [m].

    Returns
    -------
    points, velocities : ndarray, shape (K, 2)
        What ``fit`` receives (GP-CBF ignores the velocities). DLGP-CBF and DLGP-CBF+ share
        the downsampling parameters, each with the values of its own YAML file.
    """
    if params.barrier == 'gp_cbf':
        samples = gp_cbf_samples(points, robot, params.sensing_distance, params.d_sample)
        return samples, None
    return downsample(points, velocities, robot, params.downsample_strategy,
                      params.voxel_size, params.max_points, params.approach_horizon)
