"""pybullet mirror of a world: the GUI view and the reference ray caster.

The simulator's state (robot pose, obstacle poses) is authoritative and analytic; this scene is
posed to match it on demand. Its ``cast`` is pybullet's own ``rayTestBatch`` and serves as the
reference the analytic caster is tested against.
"""

import math

import numpy as np
import pybullet

from dlgp_cbf_ros.resources import share_dir

# rayTestBatch accepts at most 16383 rays per call (16384 silently returns nothing).
MAX_RAYS_PER_CALL = 16383
# Collision groups: rays test the world group only, so the robot never occludes its own sensor.
WORLD_GROUP = 1
ROBOT_GROUP = 2


class BulletScene:
    """A pybullet client holding the floor, the obstacles and the robot of one world.

    Parameters
    ----------
    world : dlgp_cbf_ros.sim.world.World
    gui : bool
        Open the pybullet GUI (needs a display) instead of the headless DIRECT client.
    """

    def __init__(self, world, gui=False):
        self.world = world
        self.client = pybullet.connect(pybullet.GUI if gui else pybullet.DIRECT)
        if self.client < 0:
            raise RuntimeError('pybullet could not connect (no display for the GUI?)')
        floor = pybullet.createMultiBody(
            0, pybullet.createCollisionShape(pybullet.GEOM_PLANE, physicsClientId=self.client),
            physicsClientId=self.client)
        self._set_group(floor, WORLD_GROUP)
        self.obstacle_ids = [self._add_obstacle(o) for o in world.obstacles]
        urdf = share_dir() / 'worlds' / 'models' / f'{world.robot.model}.urdf'
        self.robot_id = pybullet.loadURDF(str(urdf), useFixedBase=True,
                                          physicsClientId=self.client)
        for link in range(-1, pybullet.getNumJoints(self.robot_id, physicsClientId=self.client)):
            pybullet.setCollisionFilterGroupMask(self.robot_id, link, ROBOT_GROUP, ROBOT_GROUP,
                                                 physicsClientId=self.client)

    def _set_group(self, body, group):
        pybullet.setCollisionFilterGroupMask(body, -1, group, group, physicsClientId=self.client)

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
        self._set_group(body, WORLD_GROUP)
        return body

    def update(self, t, pose):
        """Pose the obstacles at time ``t`` [s] and the robot at ``pose`` (x, y, yaw)."""
        for body, obstacle, row in zip(self.obstacle_ids, self.world.obstacles,
                                       self.world.obstacle_poses(t)):
            pybullet.resetBasePositionAndOrientation(
                body, [row[0], row[1], 0.5 * obstacle.height],
                pybullet.getQuaternionFromEuler([0.0, 0.0, row[2]]), physicsClientId=self.client)
        pybullet.resetBasePositionAndOrientation(
            self.robot_id, [pose[0], pose[1], 0.0],
            pybullet.getQuaternionFromEuler([0.0, 0.0, pose[2]]), physicsClientId=self.client)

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
