"""Analytic LiDAR scans of circles and wall segments, for the perception tests.

Every beam is intersected exactly with every shape (no ray-casting library involved), then
Gaussian range noise is added, as the standard Gazebo VLP-16 model does (sigma 8 mm).
"""

from dataclasses import dataclass

import numpy as np

BEAMS = 1800
ANGLE_MIN = -np.pi
ANGLE_INCREMENT = 2.0 * np.pi / BEAMS
RANGE_MIN = 0.1
RANGE_MAX = 30.0
NOISE = 0.008


@dataclass(frozen=True)
class Circle:
    """Circle of ``radius`` [m] centred at ``start + velocity * t`` [m]."""

    start: tuple
    radius: float
    velocity: tuple = (0.0, 0.0)

    def centre(self, t):
        return np.asarray(self.start, dtype=float) + t * np.asarray(self.velocity, dtype=float)


@dataclass(frozen=True)
class Wall:
    """Static segment from ``p0`` to ``p1`` [m]."""

    p0: tuple
    p1: tuple


def beam_angles():
    """Beam angles of the synthetic scanner [rad], shape (BEAMS,)."""
    return ANGLE_MIN + ANGLE_INCREMENT * np.arange(BEAMS)


def render(shapes, pose, t, rng, noise=NOISE):
    """Return the ranges (BEAMS,) [m] seen from ``pose`` (x, y, yaw) at time ``t`` [s]."""
    origin = np.asarray(pose[:2], dtype=float)
    directions = beam_angles() + pose[2]
    d = np.column_stack([np.cos(directions), np.sin(directions)])
    best = np.full(BEAMS, np.inf)
    for shape in shapes:
        if isinstance(shape, Circle):
            offset = origin - shape.centre(t)
            half_b = d @ offset
            disc = half_b ** 2 - (offset @ offset - shape.radius ** 2)
            with np.errstate(invalid='ignore'):
                hit = -half_b - np.sqrt(disc)
            hit[(disc < 0) | (hit <= 0)] = np.inf
        else:
            p0, p1 = np.asarray(shape.p0, float), np.asarray(shape.p1, float)
            edge = p1 - p0
            denom = d[:, 0] * (-edge[1]) - d[:, 1] * (-edge[0])
            rel = p0 - origin
            with np.errstate(divide='ignore', invalid='ignore'):
                hit = (rel[0] * (-edge[1]) - rel[1] * (-edge[0])) / denom
                along = (d[:, 0] * rel[1] - d[:, 1] * rel[0]) / denom
            hit[~((hit > 0) & (along >= 0) & (along <= 1))] = np.inf
        best = np.minimum(best, hit)
    noisy = best + rng.normal(0.0, noise, BEAMS)
    noisy[~np.isfinite(best) | (best > RANGE_MAX)] = np.inf
    return noisy
