"""pybullet mirror of a world (GUI view, reference ray caster) and the optional physics plant.

The obstacle poses are analytic; this scene is posed to match them on demand. With the default
kinematic plant the robot pose is analytic too and the robot body is posed the same way; with
the physics plant (:class:`PhysicsPlant`) the robot is a free body on the floor, driven by
velocity motors on its wheel joints and advanced by fixed-step ``stepSimulation`` calls (no
real-time stepping), so the same commands give the same trajectory bit for bit. ``cast`` is
pybullet's own ``rayTestBatch`` and serves as the reference the analytic caster is tested
against.
"""

import math

import numpy as np
import pybullet

from dlgp_cbf_ros.resources import share_dir
from dlgp_cbf_ros.sim.robot import limit_twist, wrap_angle

# rayTestBatch accepts at most 16383 rays per call (16384 silently returns nothing).
MAX_RAYS_PER_CALL = 16383
# Collision groups: rays test the world group only, so the robot never occludes its own sensor.
# A physics robot touches the floor (whose mask takes the robot group) but no obstacle: contact
# with obstacles is the simulator's analytic collision check, which ends the episode.
WORLD_GROUP = 1
ROBOT_GROUP = 2
GRAVITY = 9.81  # [m/s^2]
# Physics steps per simulator substep (0.01 s substeps: 400 Hz, fixed).
PHYSICS_STEPS_PER_SUBSTEP = 4
# The physics robot is let settle on its wheels and caster for this long before t = 0 [s].
SETTLE_TIME = 0.5


class BulletScene:
    """A pybullet client holding the floor, the obstacles and the robot of one world.

    Parameters
    ----------
    world : dlgp_cbf_ros.sim.world.World
    gui : bool
        Open the pybullet GUI (needs a display) instead of the headless DIRECT client.
    dynamic_robot : bool
        Load the robot as a free body standing on the floor at ``world.robot.start`` (for
        :class:`PhysicsPlant`); ``update`` then leaves it alone. Default: a fixed body posed by
        ``update``.
    """

    def __init__(self, world, gui=False, dynamic_robot=False):
        self.world = world
        self.dynamic_robot = dynamic_robot
        self.client = pybullet.connect(pybullet.GUI if gui else pybullet.DIRECT)
        if self.client < 0:
            raise RuntimeError('pybullet could not connect (no display for the GUI?)')
        floor = pybullet.createMultiBody(
            0, pybullet.createCollisionShape(pybullet.GEOM_PLANE, physicsClientId=self.client),
            physicsClientId=self.client)
        self._set_group(floor, -1, WORLD_GROUP, WORLD_GROUP | ROBOT_GROUP)
        self.obstacle_ids = [self._add_obstacle(o) for o in world.obstacles]
        urdf = share_dir() / 'worlds' / 'models' / f'{world.robot.model}.urdf'
        x, y, yaw = world.robot.start
        self.robot_id = pybullet.loadURDF(
            str(urdf), [x, y, 0.0], pybullet.getQuaternionFromEuler([0.0, 0.0, yaw]),
            useFixedBase=not dynamic_robot, physicsClientId=self.client)
        robot_mask = WORLD_GROUP if dynamic_robot else ROBOT_GROUP
        if dynamic_robot:
            # pybullet's default filter lets a pair collide if either body's mask takes the
            # other's group (OR); these masks need both (AND) to keep the obstacles out.
            pybullet.setPhysicsEngineParameter(collisionFilterMode=0, physicsClientId=self.client)
        for link in range(-1, pybullet.getNumJoints(self.robot_id, physicsClientId=self.client)):
            self._set_group(self.robot_id, link, ROBOT_GROUP, robot_mask)

    def _set_group(self, body, link, group, mask):
        pybullet.setCollisionFilterGroupMask(body, link, group, mask,
                                             physicsClientId=self.client)

    def _add_obstacle(self, obstacle):
        color = [0.1, 0.1, 0.1, 1.0] if not obstacle.is_dynamic else [0.85, 0.3, 0.1, 1.0]
        if obstacle.shape == 'cylinder':
            geometry = dict(shapeType=pybullet.GEOM_CYLINDER, radius=obstacle.radius)
            collision = pybullet.createCollisionShape(height=obstacle.height,
                                                      physicsClientId=self.client, **geometry)
            visual = pybullet.createVisualShape(length=obstacle.height, rgbaColor=color,
                                                physicsClientId=self.client, **geometry)
        else:
            half = [0.5 * s for s in obstacle.size]
            collision = pybullet.createCollisionShape(pybullet.GEOM_BOX, halfExtents=half,
                                                      physicsClientId=self.client)
            visual = pybullet.createVisualShape(pybullet.GEOM_BOX, halfExtents=half,
                                                rgbaColor=color, physicsClientId=self.client)
        body = pybullet.createMultiBody(0, collision, visual, physicsClientId=self.client)
        self._set_group(body, -1, WORLD_GROUP, WORLD_GROUP)
        return body

    def update(self, t, pose):
        """Pose the obstacles at time ``t`` [s] and (unless dynamic) the robot at ``pose``.

        ``pose`` is (x [m], y [m], yaw [rad]); a dynamic robot is moved by the physics only.
        """
        for body, obstacle, row in zip(self.obstacle_ids, self.world.obstacles,
                                       self.world.obstacle_poses(t)):
            pybullet.resetBasePositionAndOrientation(
                body, [row[0], row[1], 0.5 * obstacle.height],
                pybullet.getQuaternionFromEuler([0.0, 0.0, row[2]]), physicsClientId=self.client)
        if not self.dynamic_robot:
            self.place_robot(pose)

    def place_robot(self, pose):
        """Put the robot base on the floor at ``pose`` (x [m], y [m], yaw [rad]), at rest."""
        pybullet.resetBasePositionAndOrientation(
            self.robot_id, [pose[0], pose[1], 0.0],
            pybullet.getQuaternionFromEuler([0.0, 0.0, pose[2]]), physicsClientId=self.client)
        if self.dynamic_robot:
            pybullet.resetBaseVelocity(self.robot_id, [0.0, 0.0, 0.0], [0.0, 0.0, 0.0],
                                       physicsClientId=self.client)

    def cast(self, origin, directions, max_range):
        """Cast rays with pybullet's ``rayTestBatch`` from ``origin`` along ``directions``.

        Parameters
        ----------
        origin : array_like, shape (3,)
            Ray start in the world [m].
        directions : numpy.ndarray, shape (..., 3)
            Unit ray directions in the world.
        max_range : float
            Ray length [m].

        Returns
        -------
        numpy.ndarray, shape (...)
            Distance to the first hit [m], +inf for a miss.
        """
        flat = np.asarray(directions, dtype=float).reshape(-1, 3)
        starts = np.broadcast_to(np.asarray(origin, dtype=float), flat.shape)
        ends = starts + flat * max_range
        distances = np.full(len(flat), np.inf)
        for first in range(0, len(flat), MAX_RAYS_PER_CALL):
            chunk = slice(first, first + MAX_RAYS_PER_CALL)
            results = pybullet.rayTestBatch(starts[chunk].tolist(), ends[chunk].tolist(),
                                            collisionFilterMask=WORLD_GROUP,
                                            physicsClientId=self.client)
            fractions = np.array([r[2] if r[0] >= 0 else math.inf for r in results])
            distances[chunk] = fractions * max_range
        return distances.reshape(np.shape(directions)[:-1])

    def close(self):
        """Disconnect the client (idempotent)."""
        if self.client is not None and pybullet.isConnected(physicsClientId=self.client):
            pybullet.disconnect(physicsClientId=self.client)
        self.client = None


class PhysicsPlant:
    """A TurtleBot3 body in pybullet, driven through velocity motors on its two wheel joints.

    The command passes the same speed and acceleration limits (and optional first-order lag) as
    the kinematic plant's twist, becoming the reference twist of the drive; its wheel speeds
    ``(v -+ w b / 2) / r`` are the targets of ``VELOCITY_CONTROL`` motors whose torque is at most
    ``torque_limit``. The body (2-D pose and twist from its base state) then moves as the
    contacts allow: transients, slip, load transfer onto the caster. Fixed time step,
    ``PHYSICS_STEPS_PER_SUBSTEP`` steps per substep, no real-time stepping: deterministic.

    Parameters
    ----------
    scene : BulletScene
        Built with ``dynamic_robot=True``; its client and robot body are used.
    model : dlgp_cbf_ros.sim.robot.RobotModel
        Wheel radius and separation [m].
    limits : dlgp_cbf_ros.sim.robot.Limits
    substep : float
        Duration of one ``advance`` [s] (the simulator's substep); fixes the physics time step.
    time_constant : float
        First-order lag of the reference twist [s] (0: none).
    torque_limit : float
        Largest motor torque per wheel [N m].

    Attributes
    ----------
    pose : tuple of float
        (x [m], y [m], yaw [rad]) of the base in ``odom``; setting it moves the robot, at rest.
    velocity : tuple of float
        (v [m/s], w [rad/s]): forward speed along the heading and yaw rate of the body.
    """

    def __init__(self, scene, model, limits, substep, time_constant=0.0, torque_limit=1.0):
        self.scene = scene
        self.model = model
        self.limits = limits
        self.time_constant = time_constant
        self.torque_limit = torque_limit
        self._client = scene.client
        self._robot = scene.robot_id
        self._wheels = [self._joint(name) for name in ('wheel_left_joint', 'wheel_right_joint')]
        pybullet.setGravity(0.0, 0.0, -GRAVITY, physicsClientId=self._client)
        pybullet.setPhysicsEngineParameter(
            fixedTimeStep=substep / PHYSICS_STEPS_PER_SUBSTEP, numSubSteps=0,
            deterministicOverlappingPairs=1, physicsClientId=self._client)
        pybullet.setRealTimeSimulation(0, physicsClientId=self._client)
        self._reference = (0.0, 0.0)
        for _ in range(int(round(SETTLE_TIME / substep))):
            self._step_physics()
        self._read_state()

    def _joint(self, name):
        for index in range(pybullet.getNumJoints(self._robot, physicsClientId=self._client)):
            info = pybullet.getJointInfo(self._robot, index, physicsClientId=self._client)
            if info[1].decode() == name:
                if info[2] != pybullet.JOINT_REVOLUTE:
                    raise ValueError(f'{self.model.urdf}: {name} must be a continuous joint '
                                     'for the physics plant')
                return index
        raise ValueError(f'{self.model.urdf}: no joint {name} for the physics plant')

    def _step_physics(self):
        v, w = self._reference
        half_track = 0.5 * self.model.wheel_separation * w
        targets = [(v - half_track) / self.model.wheel_radius,
                   (v + half_track) / self.model.wheel_radius]
        pybullet.setJointMotorControlArray(
            self._robot, self._wheels, pybullet.VELOCITY_CONTROL, targetVelocities=targets,
            forces=[self.torque_limit] * len(self._wheels), physicsClientId=self._client)
        for _ in range(PHYSICS_STEPS_PER_SUBSTEP):
            pybullet.stepSimulation(physicsClientId=self._client)

    def _read_state(self):
        position, orientation = pybullet.getBasePositionAndOrientation(
            self._robot, physicsClientId=self._client)
        linear, angular = pybullet.getBaseVelocity(self._robot, physicsClientId=self._client)
        yaw = pybullet.getEulerFromQuaternion(orientation)[2]
        self._pose = (position[0], position[1], wrap_angle(yaw))
        self.velocity = (linear[0] * math.cos(yaw) + linear[1] * math.sin(yaw), angular[2])

    @property
    def pose(self):
        """(x [m], y [m], yaw [rad]) of the base."""
        return self._pose

    @pose.setter
    def pose(self, pose):
        self.scene.place_robot(pose)
        self._reference = (0.0, 0.0)
        self._read_state()

    def advance(self, command, dt):
        """Drive toward the command (v [m/s], w [rad/s]) for one substep of ``dt`` seconds."""
        self._reference = limit_twist(self._reference, command, self.limits, dt,
                                      self.time_constant)
        self._step_physics()
        self._read_state()

    def stop(self):
        """Stop the body dead where it is (after a collision)."""
        pybullet.resetBaseVelocity(self._robot, [0.0, 0.0, 0.0], [0.0, 0.0, 0.0],
                                   physicsClientId=self._client)
        self._reference = (0.0, 0.0)
        self._read_state()
