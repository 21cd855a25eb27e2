"""Locate the package's shared files (worlds, config, models) in a checkout or a colcon install."""

from pathlib import Path

PACKAGE_NAME = 'dlgp_cbf_ros'


def share_dir():
    """Return the directory that holds ``worlds/`` and ``config/``.

    A source checkout (the Makefile route) keeps them beside the Python package; a colcon install
    keeps them in ``share/dlgp_cbf_ros``. The checkout wins so that edits take effect at once.

    Returns
    -------
    pathlib.Path
        Directory containing ``worlds/`` and ``config/``.
    """
    checkout = Path(__file__).resolve().parent.parent
    if (checkout / 'worlds').is_dir() and (checkout / 'config').is_dir():
        return checkout
    from ament_index_python.packages import get_package_share_directory
    return Path(get_package_share_directory(PACKAGE_NAME))


def world_path(name):
    """Resolve a world given as a path or as a bare name such as ``'paper'``.

    Parameters
    ----------
    name : str or pathlib.Path
        An existing file path, or the stem of a file in ``worlds/``.

    Returns
    -------
    pathlib.Path
        Path of the world YAML file (it may not exist if neither form matched).
    """
    path = Path(name)
    if path.exists():
        return path
    return share_dir() / 'worlds' / f'{path.stem}.yaml'


def config_path(name):
    """Return the path of ``config/<name>`` (``name`` with or without ``.yaml``)."""
    name = name if name.endswith('.yaml') else f'{name}.yaml'
    return share_dir() / 'config' / name
