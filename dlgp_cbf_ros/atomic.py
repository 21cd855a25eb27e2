"""Atomic file writes: a reader sees the old file or the whole new one, never a part.

A campaign reuses a run whose ``metrics.json`` exists (``--resume``), so a process killed while
writing it (SIGKILL, a lost cluster worker) must not leave a truncated file behind.
"""

import os
from pathlib import Path
import tempfile


def write_atomic(path, text):
    """Write ``text`` to ``path`` through a temporary file in the same directory.

    The temporary file is flushed to disk and then renamed over ``path`` (``os.replace``, atomic
    on POSIX within one file system); on an error it is removed and ``path`` is left as it was.

    Parameters
    ----------
    path : str or pathlib.Path
        Destination; its directory must exist.
    text : str
        The whole new content (UTF-8).
    """
    path = Path(path)
    handle = tempfile.NamedTemporaryFile('w', encoding='utf-8', dir=path.parent,
                                         prefix=f'.{path.name}.', suffix='.tmp', delete=False)
    try:
        with handle:
            handle.write(text)
            handle.flush()
            os.fsync(handle.fileno())
        os.replace(handle.name, path)
    except BaseException:
        Path(handle.name).unlink(missing_ok=True)
        raise
