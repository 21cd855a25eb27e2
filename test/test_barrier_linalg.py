"""Compiled guarded Cholesky and solve: agreement with numpy, nugget escalation, failure flag."""

import numpy as np
import pytest

from dlgp_cbf_ros.barrier.base import se_kernel
from dlgp_cbf_ros.barrier.linalg import cholesky_solve, cholesky_with_nugget, guarded_cholesky


def spd_matrix(seed, size):
    rng = np.random.default_rng(seed)
    points = rng.uniform(-3.0, 3.0, size=(size, 2))
    return se_kernel(points, points, 0.9)


@pytest.mark.parametrize('size', [1, 7, 60])
def test_factor_lower_triangle_equals_numpy_cholesky(size):
    kernel = spd_matrix(size, size)
    factor, used_nugget, factorised = cholesky_with_nugget(kernel, 1e-3, 1.0)
    assert factorised and used_nugget == 1e-3
    reference = np.linalg.cholesky(kernel + 1e-3 * np.eye(size))
    np.testing.assert_allclose(np.tril(factor), reference, rtol=1e-12, atol=1e-14)


@pytest.mark.parametrize('size', [1, 7, 60])
def test_solve_equals_numpy_solve(size):
    kernel = spd_matrix(100 + size, size)
    rhs = np.random.default_rng(size).normal(size=size)
    factor, _ = guarded_cholesky(kernel, 1e-3)
    expected = np.linalg.solve(kernel + 1e-3 * np.eye(size), rhs)
    np.testing.assert_allclose(cholesky_solve(factor, rhs), expected, rtol=1e-9, atol=1e-12)


def test_input_matrix_is_not_modified():
    kernel = spd_matrix(3, 20)
    before = kernel.copy()
    guarded_cholesky(kernel, 1e-4)
    np.testing.assert_array_equal(kernel, before)


def test_singular_matrix_factorises_with_a_tiny_raised_nugget():
    kernel = np.ones((5, 5))  # five identical points: rank one
    factor, used_nugget = guarded_cholesky(kernel, 0.0)
    assert 0.0 < used_nugget <= 1e-10
    np.testing.assert_allclose(np.tril(factor) @ np.tril(factor).T,
                               kernel + used_nugget * np.eye(5), atol=1e-12)


def test_indefinite_matrix_is_refused():
    indefinite = np.array([[1.0, 3.0], [3.0, 1.0]])  # eigenvalue -2 < -max_nugget
    assert not cholesky_with_nugget(indefinite, 0.0, 1.0)[2]
    with pytest.raises(ValueError, match='not positive semi-definite'):
        guarded_cholesky(indefinite, 0.0)


def test_python_entry_accepts_fortran_order_lists_and_integers():
    kernel = spd_matrix(4, 6)
    factor_c, _ = guarded_cholesky(kernel, 1e-4)
    factor_f, _ = guarded_cholesky(np.asfortranarray(kernel), 1e-4)
    np.testing.assert_array_equal(np.tril(factor_c), np.tril(factor_f))
    factor_int, _ = guarded_cholesky([[2, 1], [1, 2]], 0)
    np.testing.assert_allclose(np.tril(factor_int), np.linalg.cholesky([[2.0, 1.0], [1.0, 2.0]]))
