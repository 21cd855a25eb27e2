"""Robot pose at a scan stamp from a short odometry history (there is no ``/tf``)."""

from bisect import bisect_left
from dataclasses import dataclass
import math

EXACT = 'exact'
INTERPOLATED = 'interpolated'
EXTRAPOLATED = 'extrapolated'
NOT_YET = 'not_yet'            # stamp newer than the odometry (beyond the extrapolation limit)
TOO_OLD = 'too_old'            # stamp older than the history kept
NO_EXACT_MATCH = 'no_exact_match'


@dataclass(frozen=True)
class PoseLookup:
    """Result of :meth:`PoseBuffer.lookup`: ``pose`` (x, y, yaw) or None, and how it was got."""

    pose: tuple
    status: str


def _blend(earlier, later, fraction):
    """Interpolate (or extrapolate, fraction > 1) two poses; yaw along the shorter arc."""
    x = earlier[0] + fraction * (later[0] - earlier[0])
    y = earlier[1] + fraction * (later[1] - earlier[1])
    turn = math.remainder(later[2] - earlier[2], 2.0 * math.pi)
    return (x, y, math.remainder(earlier[2] + fraction * turn, 2.0 * math.pi))


class PoseBuffer:
    """Time-ordered odometry poses of the last ``history`` seconds, at most ``max_poses``.

    Parameters
    ----------
    history : float
        Poses older than the newest by more than this are forgotten [s].
    max_extrapolation : float
        A stamp at most this far past the newest pose is extrapolated at constant velocity; later
        stamps are refused (``NOT_YET``) [s]. 0 means never extrapolate.
    max_poses : int
        Bound on the poses kept, whatever their stamps (the oldest go first): memory stays
        bounded when stamps come closer together than expected.
    """

    def __init__(self, history=2.0, max_extrapolation=0.0, max_poses=10_000):
        self.history = history
        self.max_extrapolation = max_extrapolation
        self.max_poses = max_poses
        self._stamps = []
        self._poses = []

    @property
    def newest_stamp(self):
        """Stamp of the newest pose [s], or None when empty."""
        return self._stamps[-1] if self._stamps else None

    def __len__(self):
        """Return the number of poses kept."""
        return len(self._stamps)

    def add(self, stamp, pose):
        """Insert a pose; return False (and ignore it) if it is older than the newest one.

        Raises
        ------
        ValueError
            If the stamp or pose is not finite.
        """
        pose = tuple(float(v) for v in pose)
        if not (math.isfinite(stamp) and len(pose) == 3 and all(map(math.isfinite, pose))):
            raise ValueError(f'odometry must be finite, got stamp {stamp}, pose {pose}')
        if self._stamps and stamp < self._stamps[-1]:
            return False
        if self._stamps and stamp == self._stamps[-1]:
            self._poses[-1] = pose
        else:
            self._stamps.append(float(stamp))
            self._poses.append(pose)
        keep_from = max(bisect_left(self._stamps, stamp - self.history),
                        len(self._stamps) - self.max_poses)
        del self._stamps[:keep_from], self._poses[:keep_from]
        return True

    def lookup(self, stamp, exact=False):
        """Return the pose at ``stamp`` [s].

        Parameters
        ----------
        stamp : float
            Query time [s].
        exact : bool
            Lockstep mode: only a pose with exactly this stamp is accepted.

        Returns
        -------
        PoseLookup
        """
        index = bisect_left(self._stamps, stamp)
        if index < len(self._stamps) and self._stamps[index] == stamp:
            return PoseLookup(self._poses[index], EXACT)
        if exact:
            newer_exists = index < len(self._stamps)
            return PoseLookup(None, NO_EXACT_MATCH if newer_exists else NOT_YET)
        if index == 0:
            return PoseLookup(None, TOO_OLD if self._stamps else NOT_YET)
        if index < len(self._stamps):
            t0, t1 = self._stamps[index - 1], self._stamps[index]
            fraction = (stamp - t0) / (t1 - t0)
            return PoseLookup(_blend(self._poses[index - 1], self._poses[index], fraction),
                              INTERPOLATED)
        if len(self._stamps) >= 2 and stamp - self._stamps[-1] <= self.max_extrapolation:
            t0, t1 = self._stamps[-2], self._stamps[-1]
            fraction = (stamp - t0) / (t1 - t0)
            return PoseLookup(_blend(self._poses[-2], self._poses[-1], fraction), EXTRAPOLATED)
        return PoseLookup(None, NOT_YET)
