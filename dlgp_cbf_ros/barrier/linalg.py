"""Compiled dense linear algebra shared by the GP barriers: a guarded Cholesky and its solve.

The barriers are fitted at the LiDAR rate on N ~ 30 points, where the fixed cost of each numpy
or LAPACK call from Python (a few microseconds on a 2-core VM) outweighs the arithmetic. These
routines are therefore compiled with numba (nopython, IEEE arithmetic, no fastmath), so that a
whole fit runs as one call. They call LAPACK's ``dpotrf`` / ``dpotrs`` directly, the routines
scipy itself uses (taken from ``scipy.linalg.cython_lapack``): numba's ``np.linalg.cholesky``
would add a copy and a strided pass that zeroes the upper triangle, which costs milliseconds at
N = 1000. Signatures are fixed (float64, C-contiguous), so compilation happens once, at import,
and is cached on disk next to this file (or in the user cache if that is read-only).

Layout: a C-order matrix is the transpose of the Fortran-order matrix LAPACK sees, and the
kernel matrices are symmetric, so calling LAPACK with uplo = 'U' factorises A = U^T U with U^T,
the lower Cholesky factor L, landing in the lower triangle of the C-order array.
"""

import ctypes

from llvmlite import binding
import numpy as np
from numba import njit, types
from scipy.linalg import cython_lapack

EPSILON = float(np.finfo(float).eps)


def _lapack_routine(name, argument_count):
    """Numba external function for the LAPACK routine ``name`` of scipy's Cython table.

    The address is registered under a symbol name rather than embedded in the code, so that
    the compiled functions stay cacheable across processes.
    """
    capsule = cython_lapack.__pyx_capi__[name]
    get_name = ctypes.pythonapi.PyCapsule_GetName
    get_name.restype, get_name.argtypes = ctypes.c_char_p, [ctypes.py_object]
    get_pointer = ctypes.pythonapi.PyCapsule_GetPointer
    get_pointer.restype = ctypes.c_void_p
    get_pointer.argtypes = [ctypes.py_object, ctypes.c_char_p]
    symbol = f'dlgp_cbf_ros_lapack_{name}'
    binding.add_symbol(symbol, get_pointer(capsule, get_name(capsule)))
    return types.ExternalFunction(symbol, types.void(*[types.voidptr] * argument_count))


# dpotrf(uplo, n, a, lda, info) and dpotrs(uplo, n, nrhs, a, lda, b, ldb, info); every
# argument is a pointer (Fortran calling convention, 32-bit integers as in scipy's table).
_dpotrf = _lapack_routine('dpotrf', 5)
_dpotrs = _lapack_routine('dpotrs', 8)
_UPPER = np.array([ord('U')], dtype=np.uint8)


@njit('Tuple((float64[:, ::1], float64, boolean))(float64[:, ::1], float64, float64)',
      cache=True)
def cholesky_with_nugget(kernel_matrix, nugget, max_nugget):
    """Cholesky factor of ``kernel_matrix + nugget * I`` that cannot fail on PSD input.

    SE kernel matrices of grid cells are singular to machine precision, so a small requested
    nugget may leave the matrix numerically indefinite. The nugget is then raised tenfold (from
    at least N * eps) until the factorisation succeeds, up to ``max_nugget``.

    Parameters
    ----------
    kernel_matrix : ndarray, shape (N, N)
        Symmetric positive semi-definite kernel matrix [-]; not modified.
    nugget : float
        Requested diagonal term (>= 0) [-].
    max_nugget : float
        Largest diagonal term tried [-].

    Returns
    -------
    factor : ndarray, shape (N, N)
        Lower triangle: L with L L^T = kernel_matrix + used_nugget * I. The strict upper
        triangle is left over from the input; use the factor only with :func:`cholesky_solve`.
    used_nugget : float
        The diagonal term that made the factorisation succeed [-].
    factorised : bool
        False if even ``max_nugget`` failed (the matrix is not PSD).
    """
    size = np.array([kernel_matrix.shape[0]], dtype=np.int32)
    info = np.zeros(1, dtype=np.int32)
    trial = nugget
    floor = max(kernel_matrix.shape[0], 1) * EPSILON
    while True:
        factor = kernel_matrix.copy()
        for i in range(kernel_matrix.shape[0]):
            factor[i, i] += trial
        _dpotrf(_UPPER.ctypes, size.ctypes, factor.ctypes, size.ctypes, info.ctypes)
        if info[0] == 0:
            return factor, trial, True
        if trial >= max_nugget:
            return factor, trial, False
        trial = min(max(trial * 10.0, floor), max_nugget)


@njit('float64[::1](float64[:, ::1], float64[::1])', cache=True)
def cholesky_solve(factor, rhs):
    """Solve ``L L^T x = rhs`` for a factor from :func:`cholesky_with_nugget`.

    Parameters
    ----------
    factor : ndarray, shape (N, N)
        Factor from :func:`cholesky_with_nugget` (only its lower triangle L is read).
    rhs : ndarray, shape (N,)
        Right-hand side.

    Returns
    -------
    ndarray, shape (N,)
        x.
    """
    size = np.array([factor.shape[0]], dtype=np.int32)
    columns = np.ones(1, dtype=np.int32)
    info = np.zeros(1, dtype=np.int32)
    solution = rhs.copy()
    _dpotrs(_UPPER.ctypes, size.ctypes, columns.ctypes, factor.ctypes, size.ctypes,
            solution.ctypes, size.ctypes, info.ctypes)
    return solution


@njit('Tuple((int64[::1], float64[:, ::1], float64[:, ::1], float64[::1], float64, boolean))'
      '(float64[:, ::1], float64, float64, boolean)', cache=True)
def unit_label_weights(kernel_matrix, nugget, max_nugget, positive_weights):
    """GP weights a = (K + nugget I)^-1 1 of unit labels, optionally pruned to positive ones.

    With ``positive_weights``, points whose weight is not positive are dropped and the system
    is solved again on the rest until every weight is positive. (K + nugget I) a = 1 with
    K > 0 elementwise rules out a <= 0 everywhere, so at least one point survives.

    Parameters
    ----------
    kernel_matrix : ndarray, shape (N, N)
        Kernel matrix without nugget [-], entries > 0; not modified.
    nugget, max_nugget : float
        Requested and largest diagonal term [-] (see :func:`cholesky_with_nugget`).
    positive_weights : bool
        Prune until every weight is positive.

    Returns
    -------
    keep : ndarray of int64, shape (n_used,)
        Indices of the points that carry a weight.
    subset : ndarray, shape (n_used, n_used)
        The kernel matrix of those points (without nugget).
    factor : ndarray, shape (n_used, n_used)
        Cholesky factor of ``subset + used_nugget * I``.
    weights : ndarray, shape (n_used,)
        a on the kept points.
    used_nugget : float
        Diagonal term of the last factorisation [-].
    factorised : bool
        False if the matrix could not be factorised (not PSD); the other outputs are then
        placeholders.
    """
    keep = np.arange(kernel_matrix.shape[0])
    subset = kernel_matrix
    while True:
        factor, used_nugget, factorised = cholesky_with_nugget(subset, nugget, max_nugget)
        if not factorised:
            return keep, subset, factor, np.zeros(0), used_nugget, False
        weights = cholesky_solve(factor, np.ones(keep.shape[0]))
        if not positive_weights or weights.min() > 0.0:
            return keep, subset, factor, weights, used_nugget, True
        survivors = np.flatnonzero(weights > 0.0)
        keep = keep[survivors]
        subset = np.ascontiguousarray(subset[survivors][:, survivors])


def guarded_cholesky(kernel_matrix, nugget, max_nugget=1.0):
    """:func:`cholesky_with_nugget` for Python callers: returns ``(factor, used_nugget)``.

    Takes any array-like square matrix (converted to C-contiguous float64).

    Raises
    ------
    ValueError
        If even ``max_nugget`` does not make the matrix positive definite (it is not PSD).
    """
    factor, used_nugget, factorised = cholesky_with_nugget(
        np.ascontiguousarray(kernel_matrix, dtype=float), float(nugget), float(max_nugget))
    require_factorised(factorised, used_nugget)
    return factor, used_nugget


def require_factorised(factorised, used_nugget):
    """Raise ``ValueError`` for the ``factorised`` flag of :func:`cholesky_with_nugget`."""
    if not factorised:
        raise ValueError(f'kernel matrix is not positive semi-definite (nugget {used_nugget})')
