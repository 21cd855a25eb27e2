"""Circle fit: its centre covariance describes the scatter of the centre over partial views."""

import math

import numpy as np

from dlgp_cbf_ros.perception.circle_fit import fit_circle

NOISE = 0.008
RADIUS = 0.3


def noisy_arc(span, rng, count=40):
    """Points on an arc of ``span`` [rad] of a circle at (2, 1), radial noise NOISE [m]."""
    angles = np.linspace(-span / 2, span / 2, count) + math.pi
    radii = RADIUS + rng.normal(0.0, NOISE, count)
    return np.column_stack([2.0 + radii * np.cos(angles), 1.0 + radii * np.sin(angles)])


def test_centre_covariance_matches_the_scatter_of_repeated_fits():
    rng = np.random.default_rng(0)
    fits = [fit_circle(noisy_arc(math.pi / 2, rng)) for _ in range(400)]
    scatter = np.cov(np.array([fit.centre for fit in fits]).T)
    predicted = np.mean([fit.centre_covariance for fit in fits], axis=0)
    # Along the line of sight (x here) and across it, within the sampling error of 400 fits.
    assert np.allclose(np.diag(scatter), np.diag(predicted), rtol=0.3)


def test_a_shorter_visible_arc_fixes_the_centre_less_well():
    rng = np.random.default_rng(1)
    wide = fit_circle(noisy_arc(math.pi, rng)).centre_covariance
    narrow = fit_circle(noisy_arc(math.pi / 3, rng)).centre_covariance
    assert np.trace(narrow) > 10.0 * np.trace(wide)


def test_collinear_points_have_no_circle():
    points = np.column_stack([np.linspace(0.0, 1.0, 10), np.zeros(10)])
    assert fit_circle(points) is None
