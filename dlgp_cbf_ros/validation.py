"""Input checks shared by the pure cores: every stage refuses NaN/inf and wrong shapes loudly."""

import numpy as np


def finite_array(values, shape, name):
    """Return ``values`` as a float64 array of ``shape`` with only finite entries.

    Parameters
    ----------
    values : array_like
        The input.
    shape : tuple of int
        Required shape.
    name : str
        Name used in the error message.

    Raises
    ------
    ValueError
        If the shape differs or an entry is NaN or infinite.
    """
    array = np.asarray(values, dtype=float)
    if array.shape != tuple(shape):
        raise ValueError(f'{name} must have shape {tuple(shape)}, got {array.shape}')
    if not np.all(np.isfinite(array)):
        raise ValueError(f'{name} must be finite (no NaN or inf), got {array.tolist()}')
    return array
