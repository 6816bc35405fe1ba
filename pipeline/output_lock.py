"""One writer per output directory: the lock ``unloader run`` and ``unloader batch`` hold,
and the removal of the temporary files an interrupted writer left.

The lock (``flock``) dies with its holders, so a SIGKILLed batch frees it as soon as its
workers have exited. Temporary files and staging directories are removed only while
holding it: then no one is writing them, and no finished result is ever a temporary file.
"""

from __future__ import annotations

import contextlib
import logging
import os
import stat
import time
from pathlib import Path

from pipeline.errors import UnloaderError

log = logging.getLogger(__name__)

LOCK_NAME = ".unloader-batch.lock"


@contextlib.contextmanager
def output_lock(out_dir: Path, timeout_s: float = 10.0):
    """Hold ``OUT/.unloader-batch.lock``: one batch or run at a time per directory.

    Waits up to ``timeout_s`` for another holder. Without ``fcntl`` (Windows) there is no
    lock. A lock path that is not a regular file (a FIFO planted there) is refused, not opened
    for blocking.
    """
    try:
        import fcntl
    except ImportError:  # pragma: no cover - not POSIX
        yield
        return
    path = Path(out_dir) / LOCK_NAME
    flags = os.O_WRONLY | os.O_CREAT | os.O_APPEND | os.O_NONBLOCK | getattr(os, "O_NOFOLLOW", 0) | os.O_CLOEXEC
    try:
        handle = os.open(path, flags, 0o666)
    except OSError as exc:
        raise UnloaderError(f"cannot create the output lock: {exc.strerror}", file=path) from None
    try:
        if not stat.S_ISREG(os.fstat(handle).st_mode):
            raise UnloaderError("the output lock is not a regular file; remove it", file=path)
        deadline = time.monotonic() + timeout_s
        while True:
            try:
                fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
                break
            except BlockingIOError:
                if time.monotonic() > deadline:
                    raise UnloaderError("another unloader run or batch is writing to this directory", file=out_dir) from None
                time.sleep(0.1)
        yield
    finally:
        os.close(handle)


def remove_stale_partials(out_dir: Path, summary_names: tuple[str, ...] = ()) -> list[Path]:
    """Delete the temporary files a killed writer left (``.NAME.*.partial`` results, the
    summaries' ``.NAME.*`` temporaries) and its staging directories. Call only while
    holding :func:`output_lock`."""
    from pipeline.files import remove_stale_staging

    out_dir = Path(out_dir)
    patterns = ("*/.*.h5.*.partial", *(f".{name}.*" for name in summary_names))
    stale = [path for pattern in patterns for path in out_dir.glob(pattern) if path.is_file()]
    for path in stale:
        path.unlink(missing_ok=True)
    stale += remove_stale_staging(out_dir)
    if stale:
        log.info("removed %d temporary file(s) left by an interrupted run", len(stale))
    return stale
