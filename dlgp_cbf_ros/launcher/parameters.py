"""Parameter assembly of a run.

YAML files per method and profile, overrides from the world and its robot, faults merged into
the world, the ROS arguments.
"""

from pathlib import Path

import yaml

from dlgp_cbf_ros.launcher.stack import BARRIER_OF_METHOD, stack_nodes
from dlgp_cbf_ros.resources import config_path

# --faults: the world with the faults merged in, written into the run's output directory.
FAULTED_WORLD_NAME = 'world.yaml'


def parameter_files(method, profile='default'):
    """Return the packaged YAML files for ``method`` and ``profile`` (later ones override)."""
    files = [config_path('common'), config_path('sim'), config_path('perception')]
    if BARRIER_OF_METHOD[method] is not None:
        files.append(config_path(f'barrier_{BARRIER_OF_METHOD[method]}'))
    files.append(config_path(f'controller_{method}'))
    if profile != 'default':
        files.append(config_path(f'profile_{profile}'))
    return files


def merge_world_faults(path, faults):
    """Return the world file ``path`` with ``faults`` merged in, as ``(mapping, World)``.

    ``faults``: a faults mapping (``parse_fault_assignments`` of ``--faults``).

    Raises
    ------
    ValueError
        If the merged world is invalid (the message names the fault field).
    """
    from dlgp_cbf_ros.sim.world import merge_faults, world_from_dict
    data = merge_faults(yaml.safe_load(Path(path).read_text()), faults)
    return data, world_from_dict(data, source=f'{path} with --faults')


def run_overrides(args, world, stamped=(False, False)):
    """Per-node parameters fixed by this run (world, mode, seed, goal, robot limits).

    With ``--driver`` the controller runs in filter mode behind the driver node, which reads
    ``cmd_vel`` and writes ``cmd_vel_in`` with the controller's types: ``stamped`` is
    :func:`command_types_stamped` of the run's parameter files, the simulator reading the
    controller's. (In lockstep the launcher asks for a stamped ``cmd_vel``, see
    :func:`lockstep_driver_defaults`.)
    """
    from dlgp_cbf_ros.sim.robot import MODELS, PRESETS
    preset = PRESETS[world.robot.preset]
    footprint_radius = float(MODELS[world.robot.model].footprint_radius)
    sync_mode = 'exact' if args.mode == 'lockstep' else 'latest'
    common = {'use_sim_time': True, 'sync_mode': sync_mode}
    overrides = {
        'sim_node': {'world': str(args.world), 'mode': args.mode, 'seed': args.seed,
                     'gui': args.gui,
                     # Every other node and the recorder (and the bag recorder) subscribe
                     # to odom.
                     'min_odom_subscribers': (len(stack_nodes(args.method, args.driver))
                                              + (args.bag is not None)),
                     # A lockstep timeout would change the episode: the launcher's stall
                     # timeout, shorter, ends a stalled run before the simulator gives up.
                     'lockstep_timeout': 2.0 * args.stall_timeout},
        'perception_node': {'footprint_radius': footprint_radius},
        'barrier_node': {'barrier': BARRIER_OF_METHOD[args.method] or 'dlgp_cbf',
                         'footprint_radius': footprint_radius,
                         'stop_deceleration': float(preset['max_linear_accel'])},
        'controller_node': {
            'method': args.method,
            'nominal': args.nominal,
            'footprint_radius': footprint_radius,
            'goal': [float(world.goal[0]), float(world.goal[1])],
            'max_linear_speed': float(preset['max_linear_speed']),
            'max_angular_speed': float(preset['max_angular_speed']),
            'max_linear_accel': float(preset['max_linear_accel']),
            'max_angular_accel': float(preset['max_angular_accel']),
            'nominal_speed': float(preset['nominal_speed']),
        },
    }
    if args.bag_points:
        overrides['sim_node']['publish_points'] = True
    if args.driver is not None:
        overrides['controller_node']['mode'] = 'filter'
        overrides['controller_node']['stamped_cmd'] = bool(stamped[0])
        overrides['sim_node']['stamped_cmd'] = bool(stamped[0])
        # Lockstep: each step waits for the driver's answer to the previous command, so that
        # which command a step filters does not depend on timing (one process or several).
        overrides['controller_node']['cmd_in_sync'] = ('answer' if sync_mode == 'exact'
                                                       else 'newest')
        overrides['driver_node'] = {
            'driver': args.driver, 'seed': args.seed,
            'max_linear_speed': float(preset['max_linear_speed']),
            'max_angular_speed': float(preset['max_angular_speed']),
            'stamped_cmd': bool(stamped[0]), 'stamped_cmd_in': bool(stamped[1])}
    return {name: {'ros__parameters': {**common, **values}}
            for name, values in overrides.items()
            if name in stack_nodes(args.method, args.driver)}


def parameter_value(files, node, name, default):
    """Value of parameter ``name`` of ``node`` once ``files`` are loaded in order.

    A file's ``/**`` section applies to every node, its ``node`` section overrides it; a later
    file overrides an earlier one. ``default`` when no file sets the parameter.
    """
    value = default
    for path in files:
        sections = yaml.safe_load(Path(path).read_text()) or {}
        for section in ('/**', node):
            parameters = (sections.get(section) or {}).get('ros__parameters') or {}
            value = parameters.get(name, value)
    return value


def lockstep_driver_defaults(args):
    """Defaults of the run that the parameter files may still override.

    In lockstep with ``--driver``, ``cmd_vel`` is TwistStamped: the driver answers each command
    for the step it carries. An unstamped one is answered for the newest odometry, and with the
    nodes in separate processes the next step's odometry (sent once the simulator has the
    command) can reach the driver before the command does: a fresh-clone CI run filtered the
    random walk's next piece one step early that way.
    """
    return {'stamped_cmd': True} if args.driver is not None and args.mode == 'lockstep' else {}


def command_types_stamped(files, defaults=None):
    """Whether the controller's ``cmd_vel`` and ``cmd_vel_in`` are TwistStamped under ``files``.

    ``defaults`` (name to value) replace the controller's own defaults.
    """
    from dlgp_cbf_ros.nodes.controller_node import PARAMETERS
    defaults = {**{spec.name: spec.default for spec in PARAMETERS}, **(defaults or {})}
    return tuple(bool(parameter_value(files, 'controller_node', name, defaults[name]))
                 for name in ('stamped_cmd', 'stamped_cmd_in'))


def write_run_parameters(out_dir, overrides):
    """Write the run's overrides as a ROS parameter file and return its path."""
    path = out_dir / 'params.yaml'
    path.write_text(yaml.safe_dump(overrides, sort_keys=False))
    return path


def ros_arguments(files):
    """``--ros-args`` list loading ``files`` in order."""
    args = ['--ros-args']
    for path in files:
        args += ['--params-file', str(path)]
    return args
