"""Reserve a ROS_DOMAIN_ID that no other process on this machine is using.

Concurrent test runs, launcher runs and campaign workers must not hear each other. Each of them
takes an exclusive ``flock`` on a per-domain lock file and keeps it for its lifetime; the lock is
released by the kernel when the process exits, so a crashed run never leaks a domain.
"""

import fcntl
import os
import tempfile
from pathlib import Path

LOCK_DIR = Path(tempfile.gettempdir()) / 'dlgp_cbf_ros_domains'
# Domain ids valid for Fast DDS with localhost-only discovery; 0 is left to users' own robots.
FIRST_DOMAIN_ID = 1
LAST_DOMAIN_ID = 100

_held_locks = {}


def reserve_domain_id(preferred=None):
    """Lock and return a free ROS domain id in [FIRST_DOMAIN_ID, LAST_DOMAIN_ID].

    Parameters
    ----------
    preferred : int, optional
        Tried first (for example the id a parent process already chose).

    Returns
    -------
    int
        A domain id held by this process until it exits or calls :func:`release_domain_id`.

    Raises
    ------
    RuntimeError
        If every id in the range is held by another process.
    """
    LOCK_DIR.mkdir(parents=True, exist_ok=True)
    candidates = list(range(FIRST_DOMAIN_ID, LAST_DOMAIN_ID + 1))
    start = (os.getpid() * 7) % len(candidates)
    candidates = candidates[start:] + candidates[:start]
    if preferred is not None:
        candidates.insert(0, int(preferred))
    for domain_id in candidates:
        if domain_id in _held_locks:
            continue
        handle = open(LOCK_DIR / f'{domain_id}.lock', 'w')
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            handle.close()
            continue
        _held_locks[domain_id] = handle
        return domain_id
    raise RuntimeError(
        f'all ROS domain ids {FIRST_DOMAIN_ID}..{LAST_DOMAIN_ID} are in use on this machine')


def release_domain_id(domain_id):
    """Release a domain id taken by :func:`reserve_domain_id` (no-op if not held)."""
    handle = _held_locks.pop(domain_id, None)
    if handle is not None:
        handle.close()


def localhost_environment(domain_id, base=None):
    """Return a copy of ``base`` (default ``os.environ``) confined to this machine and domain.

    ``ROS_AUTOMATIC_DISCOVERY_RANGE`` is set to ``LOCALHOST`` unless ``base`` already sets it
    (a user's explicit override is respected), and ``ROS_DOMAIN_ID`` to ``domain_id``.
    """
    env = dict(os.environ if base is None else base)
    env.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    env['ROS_DOMAIN_ID'] = str(domain_id)
    return env
