"""Where numba keeps the compiled kernels, and the one line a cold start logs.

`flop_ros.model` imports this module before any kernel module, so the directory is set before the
first `@njit(cache=True)` is decorated. Unless NUMBA_CACHE_DIR is set (then numba's own rule holds),
the kernels are cached in

    $XDG_CACHE_HOME/flop_ros/numba/<hash>   (XDG_CACHE_HOME defaults to ~/.cache)

or, when that is not writable, in <temp dir>/flop_ros-<user>/numba/<hash>. <hash> is that of the
model sources (every .py under flop_ros/model): numba checks each file's own time stamp only, not
those of the compiled functions it calls from other files, so an edit anywhere in the model starts a
fresh directory, and every way of starting flop_ros (make, a console script, a colcon install) finds
the same cache for the same sources. `flop_warmup` fills it.

numba writes each cache file under a unique temporary name and renames it into place, so processes
that start together on a cold cache compile side by side without corrupting it (test/model/test_startup.py).
"""

from __future__ import annotations

import contextlib
import getpass
import hashlib
import logging
import os
import pathlib
import tempfile
import threading
from collections.abc import Iterator

from numba.core import config

MODEL_DIR = pathlib.Path(__file__).resolve().parent
#: a compile that takes longer than this [s] is announced (loading a cached kernel takes well under it)
ANNOUNCE_AFTER = 3.0
_log = logging.getLogger('flop_ros')
_announced = threading.Event()


def source_hash() -> str:
    """sha1 (12 hex digits) of the model sources: every .py under flop_ros/model, by path and content."""
    digest = hashlib.sha1()
    for path in sorted(MODEL_DIR.rglob('*.py')):
        digest.update(path.relative_to(MODEL_DIR).as_posix().encode())
        digest.update(path.read_bytes())
    return digest.hexdigest()[:12]


def _writable(path: pathlib.Path) -> bool:
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError:
        return False
    return os.access(path, os.W_OK)


def default_cache_dir() -> pathlib.Path:
    """The cache directory flop_ros chooses when NUMBA_CACHE_DIR is not set (see the module docstring)."""
    base = pathlib.Path(os.environ.get('XDG_CACHE_HOME') or pathlib.Path.home() / '.cache')
    path = base / 'flop_ros' / 'numba' / source_hash()
    if _writable(path):
        return path
    return pathlib.Path(tempfile.gettempdir()) / f'flop_ros-{getpass.getuser()}' / 'numba' / source_hash()


def configure() -> str:
    """Point numba at the cache directory (unless NUMBA_CACHE_DIR is set) and return the directory in use."""
    if not os.environ.get('NUMBA_CACHE_DIR'):
        path = str(default_cache_dir())
        os.environ['NUMBA_CACHE_DIR'] = path  # child processes and a reload of numba's config agree
        config.CACHE_DIR = path  # type: ignore[attr-defined]
    return str(config.CACHE_DIR)  # type: ignore[attr-defined]


@contextlib.contextmanager
def compiling(what: str, estimate: str) -> Iterator[None]:
    """Announce, once per process, a compilation of `what` that outlasts ANNOUNCE_AFTER (a cold cache).

    estimate: how long the compilation takes about, in words ('about 30 s on 2 cores').
    """
    def announce() -> None:
        if not _announced.is_set():
            _announced.set()
            _log.warning('flop_ros: compiling the numba kernels of %s (first start with these sources, %s); '
                         'cached in %s for later starts (run flop_warmup to do this ahead)', what, estimate,
                         config.CACHE_DIR)  # type: ignore[attr-defined]

    timer = threading.Timer(ANNOUNCE_AFTER, announce)
    timer.daemon = True
    timer.start()
    try:
        yield
    finally:
        timer.cancel()


CACHE_DIR = configure()
