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


PUBLISH_LOCK_NAME = ".unloader-publish.lock"


@contextlib.contextmanager
def output_lock(out_dir: Path, timeout_s: float = 10.0, *, shared: bool = False, when_alone=None,
                name: str = LOCK_NAME):
    """Hold ``OUT/.unloader-batch.lock``: a batch alone (exclusive), runs side by side (``shared``).

    A batch takes the lock exclusively: no other batch or run writes there meanwhile. ``unloader
    run`` takes it shared, so runs of several trials into one directory (a shell loop with ``&``,
    ``xargs -P``) proceed together; each publishes its set under the short exclusive publish
    lock (:func:`publish_lock`). ``when_alone(out_dir)`` is called first when no one else holds
    the lock at all (then no one is writing: the time to remove what an interrupted writer left).
    Waits up to ``timeout_s`` for a conflicting holder. Without ``fcntl`` (Windows) there is no
    lock. A lock path that is not a regular file (a FIFO planted there) is refused, not opened
    for blocking.
    """
    try:
        import fcntl
    except ImportError:  # pragma: no cover - not POSIX
        if when_alone is not None:
            when_alone(out_dir)
        yield
        return
    path = Path(out_dir) / name
    flags = os.O_WRONLY | os.O_CREAT | os.O_APPEND | os.O_NONBLOCK | getattr(os, "O_NOFOLLOW", 0) | os.O_CLOEXEC
    try:
        handle = os.open(path, flags, 0o666)
    except OSError as exc:
        raise UnloaderError(f"cannot create the output lock: {exc.strerror}", file=path) from None
    try:
        if not stat.S_ISREG(os.fstat(handle).st_mode):
            raise UnloaderError("the output lock is not a regular file; remove it", file=path)
        if when_alone is not None and _try_flock(handle, fcntl.LOCK_EX):
            when_alone(out_dir)  # exclusive for now; turned shared below if asked
            if not shared:
                yield
                return
        _wait_flock(handle, fcntl.LOCK_SH if shared else fcntl.LOCK_EX, timeout_s, out_dir)
        yield
    finally:
        os.close(handle)


def publish_lock(out_dir: Path, timeout_s: float = 60.0):
    """The exclusive lock a run holds while it moves its staged set into place (milliseconds)."""
    return output_lock(out_dir, timeout_s, name=PUBLISH_LOCK_NAME)


def _try_flock(handle: int, mode: int) -> bool:
    import fcntl

    try:
        fcntl.flock(handle, mode | fcntl.LOCK_NB)
        return True
    except BlockingIOError:
        return False


def _wait_flock(handle: int, mode: int, timeout_s: float, out_dir: Path) -> None:
    import fcntl

    started = time.monotonic()
    deadline = started + timeout_s
    who = "batch" if mode == fcntl.LOCK_SH else "run or batch"  # only a batch excludes a run
    waiting = False
    while not _try_flock(handle, mode):
        if time.monotonic() > deadline:
            raise UnloaderError(f"another unloader {who} is writing to this directory", file=out_dir)
        if not waiting and time.monotonic() - started > 1.0:  # not for another run's publish (ms)
            log.warning("%s: another unloader %s is writing here; waiting up to %g s", out_dir, who, timeout_s)
            waiting = True
        time.sleep(0.1)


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
