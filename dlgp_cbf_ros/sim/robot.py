"""TurtleBot3 models, speed/acceleration presets and deterministic unicycle integration.

By default the robot is driven kinematically (:class:`KinematicPlant`): the commanded twist is
clipped to the speed limits, the actual twist follows it under the acceleration limits, and the
pose is integrated exactly for each piecewise-constant twist. That is what the paper's
controllers assume (unicycle dynamics, eq. (dynamic)) and it is exact and deterministic. A world
can ask for a plant they do not model instead (``faults: {plant: physics}``,
:class:`dlgp_cbf_ros.sim.bullet.PhysicsPlant`: wheel velocity motors in pybullet).
"""

import math
from dataclasses import dataclass

import numpy as np

# Speed and acceleration limits per preset (docs/design.md). Burger / Waffle Pi speeds are
# the TurtleBot3 teleop caps, accelerations the Gazebo model's 1.0 m/s^2; their angular
# acceleration is not published, 4 rad/s^2 is used for every preset. The paper preset is fast
# enough for the paper's ~30 s arrival over ~19 m (about 0.6 m/s).
PRESETS = {
    'burger': {'max_linear_speed': 0.22, 'max_angular_speed': 2.84, 'max_linear_accel': 1.0,
               'max_angular_accel': 4.0, 'nominal_speed': 0.2},
    'waffle_pi': {'max_linear_speed': 0.26, 'max_angular_speed': 1.82, 'max_linear_accel': 1.0,
                  'max_angular_accel': 4.0, 'nominal_speed': 0.24},
    'paper': {'max_linear_speed': 0.8, 'max_angular_speed': 2.84, 'max_linear_accel': 1.0,
              'max_angular_accel': 4.0, 'nominal_speed': 0.65},
}


@dataclass(frozen=True)
class RobotModel:
    """Geometry of one TurtleBot3 variant.

    Attributes
    ----------
    name : str
        ``burger`` or ``waffle_pi``.
    footprint_radius : float
        Radius of the circle enclosing the whole robot (the "real outer" radius) [m]; used for
        collision detection and clearance.
    wheel_radius, wheel_separation : float
        Published drive geometry [m] (the URDF uses them; the kinematics need neither).
    lds01_height : float
        Height of the LDS-01 ``base_scan`` frame above the floor [m].
    vlp16_height : float
        Height of a VLP-16 optical centre when the puck sits on the robot's top plate [m]
        (top of robot + 0.0377 m, the VLP-16's optical centre above its base).
    urdf : str
        File name in ``worlds/models/``.
    """

    name: str
    footprint_radius: float
    wheel_radius: float
    wheel_separation: float
    lds01_height: float
    vlp16_height: float
    urdf: str


MODELS = {
    'burger': RobotModel('burger', footprint_radius=0.124, wheel_radius=0.033,
                         wheel_separation=0.160, lds01_height=0.182, vlp16_height=0.230,
                         urdf='burger.urdf'),
    'waffle_pi': RobotModel('waffle_pi', footprint_radius=0.238, wheel_radius=0.033,
                            wheel_separation=0.287, lds01_height=0.132, vlp16_height=0.179,
                            urdf='waffle_pi.urdf'),
}


@dataclass(frozen=True)
class Limits:
    """Speed [m/s, rad/s] and acceleration [m/s^2, rad/s^2] limits of the unicycle."""

    max_linear_speed: float
    max_angular_speed: float
    max_linear_accel: float
    max_angular_accel: float

    @classmethod
    def from_preset(cls, name):
        """Return the limits of ``PRESETS[name]`` (``KeyError`` if unknown)."""
        preset = PRESETS[name]
        return cls(preset['max_linear_speed'], preset['max_angular_speed'],
                   preset['max_linear_accel'], preset['max_angular_accel'])


def limit_twist(velocity, command, limits, dt, time_constant=0.0):
    """Move the actual twist toward the command within one period of ``dt`` seconds.

    Parameters
    ----------
    velocity : tuple of float
        Current (v [m/s], w [rad/s]).
    command : tuple of float
        Commanded (v, w); clipped to the speed limits first.
    limits : Limits
    dt : float
        Period [s], > 0.
    time_constant : float
        First-order lag of the drive [s]: > 0 moves the twist by the fraction
        ``1 - exp(-dt / time_constant)`` of its gap to the clipped command (the exact step
        response of a first-order lag for a command held over ``dt``); 0: no lag.

    Returns
    -------
    tuple of float
        New (v, w): each component changes by at most accel * dt toward the clipped command
        (toward the lagged target with ``time_constant``).

    Raises
    ------
    ValueError
        If the command or velocity is not finite.
    """
    if not all(math.isfinite(c) for c in (*command, *velocity)):
        raise ValueError(f'non-finite twist (command={command}, velocity={velocity})')
    target_v = min(max(command[0], -limits.max_linear_speed), limits.max_linear_speed)
    target_w = min(max(command[1], -limits.max_angular_speed), limits.max_angular_speed)
    if time_constant > 0.0:
        fraction = -math.expm1(-dt / time_constant)
        target_v = velocity[0] + (target_v - velocity[0]) * fraction
        target_w = velocity[1] + (target_w - velocity[1]) * fraction
    dv = limits.max_linear_accel * dt
    dw = limits.max_angular_accel * dt
    v = velocity[0] + min(max(target_v - velocity[0], -dv), dv)
    w = velocity[1] + min(max(target_w - velocity[1], -dw), dw)
    return v, w


class KinematicPlant:
    """The unicycle the controllers assume: limited, optionally lagged twist, exact integration.

    Parameters
    ----------
    pose : tuple of float
        Start pose (x [m], y [m], yaw [rad]); the robot starts at rest.
    limits : Limits
    time_constant : float
        First-order lag of the twist toward the command [s] (0: none; :func:`limit_twist`).

    Attributes
    ----------
    pose : tuple of float
        (x [m], y [m], yaw [rad]); may be set to move the robot (its twist is kept).
    velocity : tuple of float
        Actual (v [m/s], w [rad/s]).
    """

    def __init__(self, pose, limits, time_constant=0.0):
        self.pose = tuple(float(c) for c in pose)
        self.velocity = (0.0, 0.0)
        self.limits = limits
        self.time_constant = time_constant

    def advance(self, command, dt):
        """Hold the command (v [m/s], w [rad/s]) for ``dt`` seconds."""
        self.velocity = limit_twist(self.velocity, command, self.limits, dt, self.time_constant)
        self.pose = integrate_pose(self.pose, self.velocity, dt)

    def stop(self):
        """Stop dead where the robot is (after a collision)."""
        self.velocity = (0.0, 0.0)


def integrate_pose(pose, velocity, dt):
    """Integrate the unicycle exactly for a constant twist over ``dt`` seconds.

    Parameters
    ----------
    pose : tuple of float
        (x [m], y [m], yaw [rad]).
    velocity : tuple of float
        (v [m/s], w [rad/s]), held constant.
    dt : float
        Duration [s].

    Returns
    -------
    tuple of float
        New (x, y, yaw), yaw wrapped to [-pi, pi).
    """
    x, y, yaw = pose
    v, w = velocity
    half_turn = 0.5 * w * dt
    # Chord of the circular arc: exact for any w, and np.sinc handles w -> 0 smoothly.
    chord = v * dt * float(np.sinc(half_turn / math.pi))
    heading = yaw + half_turn
    return (x + chord * math.cos(heading), y + chord * math.sin(heading),
            wrap_angle(yaw + w * dt))


def wrap_angle(angle):
    """Wrap an angle [rad] to [-pi, pi)."""
    return (angle + math.pi) % (2.0 * math.pi) - math.pi
