"""Batch processing of a cohort: parallel, resumable, on local processes or a Dask cluster.

A cohort is a list of :class:`pipeline.job.TrialSpec`, from a manifest (TOML or CSV) or a
directory tree (:mod:`pipeline.manifest`). Each trial runs in its own worker process
(:mod:`pipeline.scheduling`) through :func:`pipeline.job.run_spec`, which writes one results
file atomically; the batch records failures without stopping, skips trials whose results are
complete and whose inputs and configuration are unchanged (same :func:`pipeline.job.input_key`),
and ends with a cohort summary (:mod:`pipeline.cohort_summary`) and cohort plots
(:mod:`pipeline.cohort_plots`). Each trial's log lines go to ``OUT/<subject>/<trial>.log``.

Interruptions: the results files and the summary are written atomically; a batch holds a
lock on its output directory (:mod:`pipeline.output_lock`; ``unloader run``s share it with
each other, not with a batch) and, holding it, deletes the temporary files a killed batch left. Ctrl-C or SIGTERM (which the CLI turns into a
KeyboardInterrupt) stops the workers at once, writes the summary of what finished and
re-raises (the CLI exits 130 or 143).
"""

from __future__ import annotations

import concurrent.futures as cf
import dataclasses
import logging
import os
import threading
import time
from concurrent.futures.process import BrokenProcessPool
from pathlib import Path
from typing import Iterable

from tqdm import tqdm
from tqdm.contrib.logging import logging_redirect_tqdm

from pipeline import __version__
from pipeline.cohort_plots import cohort_curves, cohort_plots, report_text  # noqa: F401 - the batch API
from pipeline.cohort_summary import (  # noqa: F401 - the batch API
    PARQUET_NAME,
    SUMMARY_NAME,
    read_summary_csv,
    summary_rows,
    write_summaries,
    write_summary_csv,
    write_summary_parquet,
)
from pipeline.config import RunConfig
from pipeline.errors import UnloaderError
from pipeline.files import check_writable_dir, inside_output
from pipeline.job import TrialSpec, input_key, result_path, run_spec, stored_input_key
from pipeline.trial_summary import TrialSummary
from pipeline.manifest import check_cohort, discover_cohort, read_manifest  # noqa: F401 - the batch API
from pipeline.output_lock import LOCK_NAME, output_lock  # noqa: F401 - the batch API
from pipeline.output_lock import remove_stale_partials as _remove_stale
from pipeline.scheduling import Executor, available_cores  # noqa: F401 - the batch API

log = logging.getLogger(__name__)


def remove_stale_partials(out_dir: Path) -> list[Path]:
    """Delete what a killed batch left: temporary results and summaries, staging directories."""
    return _remove_stale(out_dir, (SUMMARY_NAME, PARQUET_NAME))


# ----------------------------------------------------------------------------- running


MAX_JOBS = 1024  # local worker processes; more would exhaust process and file limits


def log_path(out_dir: Path, spec: TrialSpec) -> Path:
    """Where a trial's log goes: ``OUT/<subject>/<trial>.log``, beside its results file."""
    return result_path(out_dir, spec).with_suffix(".log")


class _TrialLog:
    """Copies the package's log records emitted in this thread to one trial's log file.

    Filtering by thread keeps trials apart when a Dask worker runs several at once in
    threads. While any trial runs, the ``pipeline`` logger passes records of ``level`` and
    above (whatever the process's logging set-up); its level is restored afterwards.
    """

    _lock = threading.Lock()
    _active = 0
    _saved_level = logging.NOTSET

    def __init__(self, path: Path, level: int = logging.INFO):
        self.path, self.level = path, level
        self.logger = logging.getLogger("pipeline")
        self.handler: logging.Handler | None = None

    def __enter__(self) -> "_TrialLog":
        self.path.parent.mkdir(parents=True, exist_ok=True)
        handler = logging.FileHandler(self.path, mode="w", encoding="utf-8")
        handler.setLevel(self.level)
        handler.setFormatter(logging.Formatter("%(asctime)s %(levelname)s %(name)s: %(message)s"))
        thread = threading.get_ident()
        handler.addFilter(lambda record: record.thread == thread)
        with _TrialLog._lock:
            if _TrialLog._active == 0:
                _TrialLog._saved_level = self.logger.level
            _TrialLog._active += 1
            if self.logger.getEffectiveLevel() > self.level:
                self.logger.setLevel(self.level)
            self.logger.addHandler(handler)
        self.handler = handler
        return self

    def __exit__(self, *exc_info) -> bool:
        with _TrialLog._lock:
            self.logger.removeHandler(self.handler)
            _TrialLog._active -= 1
            if _TrialLog._active == 0:
                self.logger.setLevel(_TrialLog._saved_level)
        self.handler.close()
        return False


def _run_one(spec: TrialSpec, config: RunConfig, out_dir: Path, log_level: int = logging.INFO) -> TrialSummary:
    """Worker entry point: one trial, logged to its own file; never raises for the trial's
    own failure (bad input, solver failure, bug), returns it as a ``failed`` summary."""
    with _TrialLog(log_path(out_dir, spec), log_level):
        log.info("%s/%s: started (unloader %s, pid %d)", spec.subject, spec.trial, __version__, os.getpid())
        try:
            summary = run_spec(spec, config, out_dir)
        except UnloaderError as exc:
            log.error("%s/%s failed: %s", spec.subject, spec.trial, exc.one_line())
            return TrialSummary.failure(spec, exc.one_line())
        except OSError as exc:  # a full disk, a read-only folder: the trial's results were not written
            message = f"cannot write its results: {exc.filename or ''} {exc.strerror or exc}".replace("  ", " ")
            log.error("%s/%s failed: %s", spec.subject, spec.trial, message)
            return TrialSummary.failure(spec, message)
        except Exception as exc:  # a bug, but one trial's bug must not stop the cohort
            log.exception("%s/%s failed with an internal error", spec.subject, spec.trial)
            return TrialSummary.failure(spec, f"internal error {type(exc).__name__}: {exc}")
        log.info("%s/%s: done", spec.subject, spec.trial)
        return summary


def pending_trials(specs: Iterable[TrialSpec], config: RunConfig, out_dir: Path) -> tuple[list, list]:
    """Split ``specs`` into (to run, already done): done means a complete results file
    whose stored input key equals the current one (inputs, config and version unchanged).

    A trial whose inputs cannot be read is left to run, so that its worker reports the error.
    """
    todo, done = [], []
    for spec in specs:
        path = result_path(out_dir, spec)
        try:
            key = stored_input_key(path)
            if key is not None and key == input_key(spec, config):
                done.append(TrialSummary.from_results(spec, path))
                continue
        except (UnloaderError, OSError, KeyError, TypeError, ValueError) as exc:
            log.debug("%s/%s will run: %s", spec.subject, spec.trial, exc)
        todo.append(spec)
    return todo, done


@dataclasses.dataclass
class BatchReport:
    """What a batch did: one summary per trial (done, skipped, failed or interrupted)."""

    summaries: list[TrialSummary]
    summary_csv: Path
    elapsed_s: float

    @property
    def failed(self) -> list[TrialSummary]:
        return [s for s in self.summaries if s.status == "failed"]


def run_batch(
    specs: list[TrialSpec],
    config: RunConfig,
    out_dir: str | Path,
    *,
    jobs: int | None = None,
    scheduler: str | None = None,
    executor: cf.Executor | None = None,
    progress: bool = True,
    refused: list | None = None,
) -> BatchReport:
    """Run every trial of a cohort; resumable; returns one summary per trial.

    ``jobs`` local worker processes (default: the cores available), or ``scheduler`` the
    address of a running Dask distributed scheduler, or an ``executor`` of your own.
    Writes ``OUT/<subject>/<trial>.h5`` and ``.log`` per trial and ``OUT/cohort_summary.csv``
    (and ``.parquet`` when pyarrow is installed). On Ctrl-C the workers are stopped, the
    summary of what finished is written, and KeyboardInterrupt is re-raised. ``refused``: the
    manifest's rows that could not be read as trials (:class:`pipeline.manifest.RefusedTrial`),
    listed as failed trials after the others.
    """
    out_dir = Path(out_dir)
    if jobs is not None and not 1 <= jobs <= MAX_JOBS:
        raise UnloaderError(f"--jobs must be 1 to {MAX_JOBS}, not {jobs}")
    check_cohort(specs)
    check_writable_dir(out_dir)  # before any trial runs
    for spec in specs:  # a planted link OUT/<subject> -> elsewhere is refused
        inside_output(out_dir, result_path(out_dir, spec).parent)
    started = time.perf_counter()
    with output_lock(out_dir):
        remove_stale_partials(out_dir)
        todo, done = pending_trials(specs, config, out_dir)
        for summary in done:
            summary.status = "skipped"
        log.info("%d trials: %d to run, %d unchanged and skipped", len(specs), len(todo), len(done))
        results = list(done)
        try:
            if todo:
                chosen = Executor(jobs, scheduler, executor, len(todo))
                with chosen as pool:
                    _run_all(pool, todo, config, out_dir, results, progress, chosen.local_workers)
        except KeyboardInterrupt:
            remove_stale_partials(out_dir)  # the stopped workers' unfinished files
            results += _written_meanwhile(todo, results, config, out_dir)
            rows = _in_cohort_order(specs, results, missing="interrupted") + _refused_rows(refused)
            write_summaries(out_dir, rows, specs)
            finished = len(results) - len(done)
            log.warning(
                "interrupted: %d of %d trials to run finished and are kept in %s; "
                "rerun the same command to run the other %d",
                finished, len(todo), out_dir, len(todo) - finished,
            )
            raise
        rows = _in_cohort_order(specs, results) + _refused_rows(refused)
        csv_path = write_summaries(out_dir, rows, specs)
    return BatchReport(rows, csv_path, time.perf_counter() - started)


def _refused_rows(refused) -> list[TrialSummary]:
    """Failed summary rows for the manifest rows that could not be read as trials."""
    return [TrialSummary(subject=r.subject, trial=r.trial, status="failed", error=r.error)
            for r in refused or []]


def _written_meanwhile(todo, results, config, out_dir: Path) -> list[TrialSummary]:
    """Summaries of the trials of ``todo`` not in ``results`` whose results file was
    nevertheless completed (a worker finished it just before the interruption)."""
    reported = {(s.subject, s.trial) for s in results}
    unreported = [spec for spec in todo if (spec.subject, spec.trial) not in reported]
    return pending_trials(unreported, config, out_dir)[1]


def longest_first(specs: list[TrialSpec]) -> list[TrialSpec]:
    """The trials in the order to submit them: the largest kinematics file (most frames) first.

    The pool hands each free worker the next trial, so a long trial submitted last would run
    alone at the end while the other workers idle; longest-first (LPT) scheduling leaves only
    short trials for the end. The summary keeps the cohort's order whatever the order of runs.
    """
    def size(spec: TrialSpec) -> int:
        try:
            return os.stat(spec.kinematics).st_size
        except (OSError, TypeError, ValueError):
            return 0

    return sorted(specs, key=size, reverse=True)


class ModelQueue:
    """The trials still to run, handed out longest first with an affinity to models.

    A worker that finishes a trial gets the longest remaining trial of the same model (and side),
    whose loaded model, knee-arm geometry and couplers it already holds; else the longest trial of
    a model no other worker is running; else the longest of all (it helps with a model at the
    end). Models are taken in the order of their longest trial (LPT over the models' heads); so
    with two workers each model is loaded by about one worker instead of by both.
    """

    def __init__(self, specs: list[TrialSpec]):
        self.queues: dict[tuple, list[TrialSpec]] = {}  # models in the order of their longest trial
        for spec in longest_first(specs):
            self.queues.setdefault(_model_key(spec), []).append(spec)
        for queue in self.queues.values():
            queue.reverse()  # each model's longest trial last: popped first
        self.remaining = len(specs)

    def next(self, after: TrialSpec | None = None, busy: Iterable[tuple] = ()) -> TrialSpec | None:
        """The trial for a worker that ran ``after`` (None: a new worker) while the others run ``busy`` models."""
        if not self.remaining:
            return None
        key = _model_key(after) if after is not None else None
        if key not in self.queues:
            busy = set(busy)
            key = next((k for k in self.queues if k not in busy), next(iter(self.queues)))
        queue = self.queues[key]
        spec = queue.pop()
        if not queue:
            del self.queues[key]
        self.remaining -= 1
        return spec


def _model_key(spec: TrialSpec) -> tuple:
    return (str(spec.model), spec.side)


def _run_all(pool: cf.Executor, todo, config, out_dir, results: list, progress: bool, workers: int | None = None) -> None:
    """Run every trial, append each summary to ``results`` as it completes, show progress.

    ``workers``: the local pool's processes. Then only as many trials as workers are in the pool
    at a time, so that the next trial goes to the worker that just became free, chosen by
    :class:`ModelQueue`. Otherwise (an executor of the caller's, a Dask cluster, which schedule
    themselves) every trial is submitted at once, longest first.
    """
    level = min(logging.INFO, logging.getLogger("pipeline").getEffectiveLevel())
    futures: dict = {}

    def submit(spec: TrialSpec) -> cf.Future:
        try:
            future = pool.submit(_run_one, spec, config, out_dir, level)
        except BrokenProcessPool as exc:  # a worker died: the pool takes no more trials, each is that failure
            future = cf.Future()
            future.set_exception(exc)
        futures[future] = spec
        return future

    queue = ModelQueue(todo) if workers is not None else None
    if queue is None:
        for spec in longest_first(todo):
            submit(spec)
    else:
        for _ in range(min(workers, len(todo))):
            submit(queue.next(busy=[_model_key(s) for s in futures.values()]))
    failed, count, pending = 0, 0, set(futures)
    with logging_redirect_tqdm(), tqdm(total=len(todo), unit="trial", disable=not progress, dynamic_ncols=True) as bar:
        while pending:
            done, pending = cf.wait(pending, return_when=cf.FIRST_COMPLETED)
            for future in done:
                spec = futures[future]
                if queue is not None:  # the free worker's next trial first, then the bookkeeping
                    following = queue.next(spec, busy=[_model_key(futures[f]) for f in pending])
                    if following is not None:
                        pending.add(submit(following))
                count += 1
                summary = _outcome(future, spec)
                results.append(summary)
                if summary.status == "failed":
                    failed += 1
                    log.error("%s/%s failed: %s", summary.subject, summary.trial, summary.error)
                bar.set_postfix(done=count - failed, failed=failed, remaining=len(todo) - count, refresh=False)
                bar.update(1)


def _outcome(future: cf.Future, spec: TrialSpec) -> TrialSummary:
    """A future's summary; a worker that died or a cluster error is that trial's failure."""
    try:
        return future.result()
    except BrokenProcessPool:
        return TrialSummary.failure(spec, "its worker process died (crashed or was killed, e.g. out of memory); rerun to retry")
    except Exception as exc:  # e.g. dask's KilledWorker, CancelledError
        return TrialSummary.failure(spec, f"the executor failed: {type(exc).__name__}: {exc}")


def _in_cohort_order(specs: list[TrialSpec], results: list[TrialSummary], missing: str | None = None) -> list[TrialSummary]:
    """``results`` in the order of ``specs``; specs without a result get status ``missing``."""
    by_key = {(s.subject, s.trial): s for s in results}
    rows = []
    for spec in specs:
        row = by_key.get((spec.subject, spec.trial))
        if row is None and missing is not None:
            row = TrialSummary(subject=spec.subject, trial=spec.trial, status=missing,
                               mass_kg=spec.mass if spec.mass is not None else float("nan"))
        if row is not None:
            rows.append(row)
    return rows
