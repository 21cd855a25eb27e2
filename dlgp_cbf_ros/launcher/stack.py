"""What the launched stack is: the methods, their nodes, run names, the chain of topics."""

import re


METHODS = ('dlgp_cbf', 'gp_cbf', 'mpc_dcbf', 'dlgp_cbf_plus')
BARRIER_OF_METHOD = {'dlgp_cbf': 'dlgp_cbf', 'gp_cbf': 'gp_cbf', 'mpc_dcbf': None,
                     'dlgp_cbf_plus': 'dlgp_cbf_plus'}

# default: the package's configuration for users (obstacle memory on, mean-return cell points);
# paper: config/profile_paper.yaml on top, the perception of the published experiment (Table I).
PROFILES = ('default', 'paper')
EPISODE_ENDS = ('goal_reached', 'collision', 'time_limit')


def run_name(method, nominal, driver=None, faults=()):
    """Directory name of a run: method, nominal unless goal, driver, ``--faults``.

    The faults come as ``faults_`` and the assignments, sorted and comma-separated. E.g.
    ``dlgp_cbf``, ``dlgp_cbf_planner``, ``dlgp_cbf_random_walk``,
    ``dlgp_cbf_faults_odom_noise.position=0.01,scan_latency=0.2``: runs with faults or a driver
    never share a directory with the fault-free goal runs.
    """
    parts = [method] + ([nominal] if nominal != 'goal' else []) + ([driver] if driver else [])
    if faults:
        assignments = sorted(re.sub(r'\s+', '', assignment) for assignment in faults)
        parts.append('faults_' + re.sub(r'[^\w.=,+-]', '-', ','.join(assignments)))
    return '_'.join(parts)


def stack_nodes(method, driver=None):
    """Return the node names taking part for ``method`` (and ``--driver``), in start order."""
    nodes = ['sim_node', 'perception_node']
    if BARRIER_OF_METHOD[method] is not None:
        nodes.append('barrier_node')
    nodes.append('controller_node')
    if driver is not None:
        nodes.append('driver_node')
    return nodes


def chain_edges(method):
    """Topics that must have a publisher and a subscriber among the non-simulator nodes."""
    if BARRIER_OF_METHOD[method] is None:
        return ('tracked_obstacles',)
    return ('obstacle_cells', 'barrier/constraint')


def node_factories():
    """Node classes by node name (imported lazily: they pull in rclpy and pybullet)."""
    from dlgp_cbf_ros.nodes.barrier_node import BarrierNode
    from dlgp_cbf_ros.nodes.controller_node import ControllerNode
    from dlgp_cbf_ros.nodes.driver_node import DriverNode
    from dlgp_cbf_ros.nodes.perception_node import PerceptionNode
    from dlgp_cbf_ros.nodes.sim_node import SimNode
    return {'sim_node': SimNode, 'perception_node': PerceptionNode,
            'barrier_node': BarrierNode, 'controller_node': ControllerNode,
            'driver_node': DriverNode}
