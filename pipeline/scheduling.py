"""Where a batch's trials run: local worker processes or a Dask cluster, behind one
:class:`concurrent.futures.Executor` (Dask's through ``Client.get_executor()``).

A ``--scheduler`` address is checked before use (``[tcp://|tls://]HOST:PORT``); for plain
TCP the endpoint is first probed with a bounded wait for the scheduler's opening handshake,
whose announced length must be small: an endpoint that accepts and never answers, or answers
something that is not Dask (which would make Dask allocate whatever size its first 8 bytes
claim), is one error instead of a hang or an allocation of exabytes. Dask's own connect and
connect timeout is set to the same bound.

Local workers are forked (where that is the start method) from the batch's process after it has
loaded the compiled kernels from numba's cache, with its objects frozen for the collector: each
worker starts warm instead of paying numba's set-up again (:func:`load_compiled_kernels`).
"""

from __future__ import annotations

import concurrent.futures as cf
import logging
import os
import re
import signal
import socket
import struct
import threading
import time

from pipeline.errors import UnloaderError
from pipeline.threads import available_cores

log = logging.getLogger(__name__)

SCHEDULER_TIMEOUT = "10s"  # connecting to a Dask scheduler, and waiting for its first answer
MAX_HANDSHAKE_BYTES = 1 << 20  # a Dask handshake is ~100 bytes; anything larger is not Dask
_ADDRESS = re.compile(r"^(?:(?P<scheme>tcp|tls)://)?(?P<host>\[[0-9A-Fa-f:.]+\]|[A-Za-z0-9._-]+):(?P<port>\d{1,5})$")


def _timeout_s() -> float:
    import dask.utils

    return float(dask.utils.parse_timedelta(SCHEDULER_TIMEOUT))


def check_scheduler_address(address: str) -> tuple[str, str, int]:
    """(scheme, host, port) of a Dask scheduler address; anything else is an UnloaderError."""
    if address.startswith("inproc://") and len(address) > len("inproc://"):  # a cluster in this process
        return "inproc", address, 0
    match = _ADDRESS.match(address.strip())
    if not match or not 0 < int(match["port"]) < 65536:
        raise UnloaderError(f"--scheduler {address!r} is not a Dask scheduler address (tcp://HOST:PORT)")
    return match["scheme"] or "tcp", match["host"].strip("[]"), int(match["port"])


def probe_scheduler(host: str, port: int, timeout_s: float) -> None:
    """Connect and read the scheduler's handshake length within ``timeout_s`` in all; check it is plausible."""
    deadline = time.monotonic() + timeout_s
    try:
        with socket.create_connection((host, port), timeout=timeout_s) as sock:
            header = b""
            while len(header) < 8:
                sock.settimeout(max(0.01, deadline - time.monotonic()))
                chunk = sock.recv(8 - len(header))
                if not chunk:
                    raise UnloaderError(f"the Dask scheduler at {host}:{port} closed the connection without a handshake")
                header += chunk
    except socket.timeout:
        raise UnloaderError(f"the Dask scheduler at {host}:{port} did not answer within {timeout_s:g} s") from None
    except OSError as exc:
        raise UnloaderError(f"cannot reach the Dask scheduler at {host}:{port}: {exc.strerror or exc}") from None
    (length,) = struct.unpack("<Q", header)
    if not 0 < length <= MAX_HANDSHAKE_BYTES:
        raise UnloaderError(f"{host}:{port} does not speak the Dask protocol (its first message claims {length} bytes)")


def connect_scheduler(address: str):
    """A ``distributed.Client`` on a checked, probed address, every wait bounded by SCHEDULER_TIMEOUT."""
    try:
        import dask
        from distributed import Client
    except ImportError:
        raise UnloaderError("--scheduler needs Dask: pip install 'unloader[batch]'") from None
    scheme, host, port = check_scheduler_address(address)
    timeout = _timeout_s()
    if scheme == "tcp":
        probe_scheduler(host, port, timeout)
    settings = {"distributed.comm.timeouts.connect": f"{timeout}s"}  # (the tcp keep-alive timeout stays Dask's)
    try:
        with dask.config.set(settings):
            return Client(address, timeout=f"{timeout}s")
    except (OSError, ValueError, TypeError, MemoryError) as exc:
        raise UnloaderError(f"cannot reach the Dask scheduler at {address}: {exc}") from None


YOUNG_COLLECTION_THRESHOLD = 50_000  # a worker's allocations between young collections (Python's default: 700)
MALLOC_MMAP_THRESHOLD = 64 << 20  # bytes: a worker's blocks below this come from the heap (glibc: 128 kB, rising)
MALLOC_TRIM_THRESHOLD = 64 << 20  # bytes of free heap a worker keeps instead of returning them (glibc: 128 kB)


def _init_worker(parent_pid: int) -> None:
    """Set up a local worker process: Ctrl-C is the parent's to handle (it stops the workers),
    log records go to the trials' log files only (not over the progress bar), the worker
    exits when its parent dies (a SIGKILLed batch must not leave orphans computing), and its
    garbage collector makes young passes every 50,000 allocations instead of 700, as the
    command line's (``pipeline.cli``) does for a process that runs one command: a trial's few
    MB of reference cycles wait a little longer and are still collected."""
    import gc

    _, middle, oldest = gc.get_threshold()
    gc.set_threshold(max(YOUNG_COLLECTION_THRESHOLD, gc.get_threshold()[0]), max(middle, 20), oldest)
    _keep_freed_memory()
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)  # not the CLI's handler: the parent stops its workers
    logging.getLogger("pipeline").propagate = False
    threading.Thread(target=_exit_with_parent, args=(parent_pid,), daemon=True, name="unloader-parent-watch").start()


def _keep_freed_memory() -> None:
    """Let glibc's allocator keep the memory a trial frees for the next one (``mallopt``).

    A trial's arrays of a few MB are each mapped anew and unmapped when freed, and the heap's
    free top is returned to the system, under glibc's defaults: the next trial faults every page
    in again (some 3,000 page faults per trial). Blocks under 64 MB from the heap, and up to
    64 MB of free heap kept, spare those (≈ 2 % of a trial's CPU time) for at most 64 MB more
    per worker. Nothing is done where the C library has no ``mallopt`` (not glibc)."""
    import ctypes

    try:
        mallopt = ctypes.CDLL(None).mallopt
    except (AttributeError, OSError):
        return
    M_TRIM_THRESHOLD, M_MMAP_THRESHOLD = -1, -3  # glibc's <malloc.h>
    mallopt(M_MMAP_THRESHOLD, MALLOC_MMAP_THRESHOLD)
    mallopt(M_TRIM_THRESHOLD, MALLOC_TRIM_THRESHOLD)


def _exit_with_parent(parent_pid: int, period_s: float = 0.25) -> None:
    while os.getppid() == parent_pid:
        time.sleep(period_s)
    os._exit(1)


def load_compiled_kernels() -> int:
    """Load the compiled (numba) kernels a trial calls from numba's on-disk cache, in this process.

    Before the local workers are forked: they inherit the loaded kernels instead of each paying
    numba's set-up again (its import, its compiler's registries, every kernel read from the
    cache: ~0.35 s of CPU per worker, spent in parallel by each one otherwise). Only signatures
    already in the cache and still valid for this machine and this source are loaded, never
    compiled (a kernel not cached yet is compiled by the first trial that calls it, as before).
    Returns how many were loaded; 0 without numba (UNLOADER_NUMBA=0 or not installed) or with a
    numba whose cache is laid out otherwise (then each worker loads what it calls, as before).
    """
    from pipeline.control import compiled

    if not compiled.available():
        return 0
    try:
        kernels = _trial_kernels()
    except (AttributeError, ImportError) as exc:  # a stage's kernels renamed: each worker loads what it calls
        log.debug("compiled kernels not preloaded: %s", exc)
        return 0
    loaded = 0
    for kernel in kernels:
        try:
            loaded += _load_cached_signatures(kernel)
        except Exception as exc:  # numba's cache internals differ: each worker loads what it calls
            log.debug("kernel %s not preloaded: %s", getattr(kernel, "__name__", kernel), exc)
    return loaded


def _trial_kernels() -> list:
    """The numba dispatchers of the stages a trial runs (mesh contact arms, control, sweep, number text)."""
    from pipeline import contact_arms
    from pipeline.control import compiled
    from pipeline.opensim import fast_text

    return [contact_arms._gap_kernel(), compiled._kernel(), compiled._scalar_kernel(),
            *(compiled._jit(name) for name in ("_settle_loop", "_knee_torque_loop", "_bisect_settle_loop")),
            compiled._bounds_kernel(), fast_text._compiled("parse"), fast_text._compiled("format")]


def _load_cached_signatures(dispatcher) -> int:
    """Load into ``dispatcher`` every signature its cache index holds for this machine and source."""
    cache = dispatcher._cache
    codegen = dispatcher.targetctx.codegen()
    count = 0
    for key in list(cache._cache_file._load_index()):  # {} when the source changed since
        signature = key[0]
        if cache._index_key(signature, codegen) == key and signature not in dispatcher.overloads:
            dispatcher.compile(signature)  # found in the cache: loaded, not compiled
            count += 1
    return count


class Executor:
    """Context manager choosing local processes, a Dask cluster, or a given executor.

    On KeyboardInterrupt local workers are terminated at once (not waited for) and the Dask
    client is closed, which cancels its tasks.
    """

    def __init__(self, jobs, scheduler, executor, n_trials: int):
        self.jobs, self.scheduler, self.given, self.n_trials = jobs, scheduler, executor, n_trials
        self.client = None
        self.pool = None
        self.local_workers: int | None = None  # the local pool's processes (None: a given executor or Dask)

    def __enter__(self) -> cf.Executor:
        if self.given is not None:
            return self.given
        if self.scheduler:
            return self._dask_executor()
        workers = max(1, min(self.jobs or available_cores(), self.n_trials))
        self.pool = _forked_pool(workers) if _forks() else cf.ProcessPoolExecutor(
            max_workers=workers, initializer=_init_worker, initargs=(os.getpid(),))
        self.local_workers = workers
        return self.pool

    def _dask_executor(self) -> cf.Executor:
        self.client = connect_scheduler(self.scheduler)
        return self.client.get_executor()

    def __exit__(self, exc_type, exc, traceback) -> bool:
        if self.pool is not None:
            if exc_type is not None and issubclass(exc_type, KeyboardInterrupt):
                _terminate_workers(self.pool)
            self.pool.shutdown(wait=True, cancel_futures=True)
        if self.client is not None:
            self.client.close()
        return False


def _forks() -> bool:
    """Do local workers start as forks of this process (Linux's default before Python 3.14)?"""
    import multiprocessing

    return multiprocessing.get_start_method(allow_none=False) == "fork"


def _forked_pool(workers: int) -> cf.ProcessPoolExecutor:
    """A process pool whose ``workers`` are forked now, from this process with the compiled
    kernels loaded (:func:`load_compiled_kernels`) and its objects frozen for the collector
    (``gc.freeze``: a worker's collections then pass over none of the objects it inherited,
    so they neither cost it time nor copy the pages that hold them). The collector is unfrozen
    here once the workers exist."""
    import gc

    loaded = load_compiled_kernels()
    log.debug("%d compiled kernels loaded before the workers start", loaded)
    pool = cf.ProcessPoolExecutor(max_workers=workers, initializer=_init_worker, initargs=(os.getpid(),))
    gc.freeze()
    try:
        pool.submit(int)  # a fork pool starts all its workers at the first submission (a no-op here)
    finally:
        gc.unfreeze()
    return pool


def _terminate_workers(pool: cf.ProcessPoolExecutor) -> None:
    """Stop a process pool's workers now (SIGTERM), without waiting for their trials."""
    if hasattr(pool, "terminate_workers"):  # Python >= 3.14
        pool.terminate_workers()
        return
    processes = list((getattr(pool, "_processes", None) or {}).values())  # private before 3.14
    for process in processes:
        if process.is_alive():
            process.terminate()
    for process in processes:
        process.join(timeout=5)
