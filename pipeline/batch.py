"""Batch processing of a cohort: parallel, resumable, on local processes or a Dask cluster.

A cohort is a list of :class:`pipeline.job.TrialSpec`, from a manifest (TOML or CSV) or a
directory tree (see :func:`discover_cohort`). Each trial runs in its own worker process
through :func:`pipeline.job.run_spec`, which writes one results file atomically; the batch
records failures without stopping, skips trials whose results are complete and whose inputs
and configuration are unchanged (same :func:`pipeline.job.input_key`), and ends with a
cohort summary (one CSV row per trial) and cohort plots. Each trial's log lines go to
``OUT/<subject>/<trial>.log``.

Interruptions: the results files and the summary are written atomically; a batch holds a
lock on its output directory (:func:`output_lock`) and, holding it, deletes the temporary
files a killed batch left (:func:`remove_stale_partials`). Ctrl-C stops the workers at once,
writes the summary of what finished and re-raises KeyboardInterrupt (the CLI exits 130).

Local processes and a Dask cluster share one code path: both are a
:class:`concurrent.futures.Executor` (Dask's through ``Client.get_executor()``).
"""

from __future__ import annotations

import concurrent.futures as cf
import contextlib
import csv
import dataclasses
import importlib.util
import logging
import os
import signal
import threading
import time
import warnings
from concurrent.futures.process import BrokenProcessPool
from pathlib import Path
from typing import Iterable

import numpy as np
from tqdm import tqdm
from tqdm.contrib.logging import logging_redirect_tqdm

from pipeline.units import STANDARD_GRAVITY
from pipeline import __version__
from pipeline.config import RunConfig, read_toml
from pipeline.errors import UnloaderError, read_input_bytes
from pipeline.files import publish, temporary_beside
from pipeline.job import TrialSpec, TrialSummary, input_key, result_path, run_spec, stored_input_key

log = logging.getLogger(__name__)

SUMMARY_NAME = "cohort_summary.csv"
PARQUET_NAME = "cohort_summary.parquet"
LOCK_NAME = ".unloader-batch.lock"
SCHEDULER_TIMEOUT = "10s"  # connecting to a Dask scheduler
_SPEC_KEYS = {f.name for f in dataclasses.fields(TrialSpec)}


# ----------------------------------------------------------------------------- cohorts


def read_manifest(path: str | Path) -> list[TrialSpec]:
    """Trials listed in a TOML or CSV manifest; relative paths are relative to the manifest.

    TOML: a ``[[trial]]`` array of tables with the :class:`TrialSpec` fields, and optional
    ``[subject.NAME]`` tables of per-subject overrides (``mass``, ``height``,
    ``oa_fraction``, ``model``) applied to that subject's trials. CSV: one row per trial,
    columns named as the TrialSpec fields.

    Example
    -------
    A TOML manifest::

        [subject.s01]
        mass = 72.6
        height = 1.80
        oa_fraction = 0.75

        [[trial]]
        subject = "s01"
        trial = "walk1"
        model = "subject01"
        kinematics = "s01/walk1_ik.mot"
        external_loads = "s01/walk1_grf.xml"
    """
    path = Path(path)
    if not path.is_file():
        raise UnloaderError("manifest not found", file=path)
    if path.suffix.lower() == ".csv":
        try:
            text = read_input_bytes(path, "a CSV manifest").decode("utf-8")
        except UnicodeDecodeError:
            raise UnloaderError("not a CSV manifest: not UTF-8 text", file=path) from None
        rows = [(index + 2, row) for index, row in enumerate(csv.DictReader(text.splitlines()))]
        subjects: dict = {}
    else:
        document = read_toml(path, "a TOML manifest")
        trials, subjects = document.get("trial", []), document.get("subject", {})
        if not isinstance(trials, list) or not all(isinstance(row, dict) for row in trials):
            raise UnloaderError("'trial' must be an array of tables: [[trial]] ...", file=path)
        if not isinstance(subjects, dict) or not all(isinstance(v, dict) for v in subjects.values()):
            raise UnloaderError("'subject' must hold tables: [subject.NAME] ...", file=path)
        rows = [(None, row) for row in trials]
    if not rows:
        raise UnloaderError("the manifest lists no trials", file=path)
    return [_spec_from_row(row, subjects.get(str(row.get("subject", "")), {}), path, line) for line, row in rows]


def _spec_from_row(row: dict, subject_overrides: dict, manifest: Path, line: int | None) -> TrialSpec:
    merged = {**{k: v for k, v in subject_overrides.items()}, **{k: v for k, v in row.items() if v not in ("", None)}}
    unknown = set(merged) - _SPEC_KEYS
    if unknown:
        raise UnloaderError(f"unknown manifest field(s) {sorted(unknown)}", file=manifest, line=line)
    for required in ("subject", "trial", "kinematics", "external_loads", "mass", "height"):
        if required not in merged:
            raise UnloaderError(f"trial {row.get('trial', '?')!r} lacks {required!r}", file=manifest, line=line)
    for key in ("kinematics", "external_loads", "inverse_dynamics", "joint_reaction", "muscle_forces"):
        if merged.get(key):
            merged[key] = (manifest.parent / str(merged[key])).resolve()
    model = str(merged.get("model", "subject01"))
    if model.endswith((".osim", ".urdf")):
        model = str((manifest.parent / model).resolve())
    merged["model"] = model
    try:
        merged["mass"] = float(merged["mass"])
        merged["height"] = float(merged["height"])
        if merged.get("oa_fraction") is not None:
            merged["oa_fraction"] = float(merged["oa_fraction"])
    except ValueError as exc:
        raise UnloaderError(f"not a number: {exc}", file=manifest, line=line) from None
    return TrialSpec(**merged)


def discover_cohort(root: str | Path) -> list[TrialSpec]:
    """Trials in a directory tree: ``ROOT/<subject>/subject.toml`` plus trial files.

    ``subject.toml`` gives ``mass`` (kg), ``height`` (m), ``model`` (a shipped model name or
    a path relative to the folder) and optionally ``oa_fraction``. Each ``<trial>_ik.mot``
    is a trial; beside it ``<trial>_grf.xml`` (ExternalLoads, required),
    ``<trial>_jr*.sto`` (JointReaction) and ``<trial>_so_force.sto`` (muscle forces).
    """
    root = Path(root)
    specs = []
    for subject_file in sorted(root.glob("*/subject.toml")):
        folder = subject_file.parent
        subject = read_toml(subject_file, "a subject.toml")
        for ik in sorted(folder.glob("*_ik.mot")):
            stem = ik.name[: -len("_ik.mot")]
            row = {
                "subject": folder.name,
                "trial": stem,
                "kinematics": ik.name,
                "external_loads": f"{stem}_grf.xml",
                **subject,
            }
            jr = sorted(folder.glob(f"{stem}_jr*.sto"))
            if jr:
                row["joint_reaction"] = jr[0].name
            so = folder / f"{stem}_so_force.sto"
            if so.is_file():
                row["muscle_forces"] = so.name
            specs.append(_spec_from_row(row, {}, subject_file, None))
    if not specs:
        raise UnloaderError("no <subject>/subject.toml with *_ik.mot trials found", file=root)
    return specs


# ----------------------------------------------------------------------------- running


def check_cohort(specs: list[TrialSpec]) -> None:
    """UnloaderError unless every trial has its own, plain ``<subject>/<trial>`` output name."""
    seen: set[tuple[str, str]] = set()
    for spec in specs:
        for label, name in (("subject", spec.subject), ("trial", spec.trial)):
            if not name or name in (".", "..") or "/" in name or "\\" in name:
                raise UnloaderError(f"{label} name {name!r} cannot be a folder or file name")
        key = (spec.subject, spec.trial)
        if key in seen:
            raise UnloaderError(f"trial {spec.subject}/{spec.trial} is listed twice")
        seen.add(key)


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
        except Exception as exc:  # a bug, but one trial's bug must not stop the cohort
            log.exception("%s/%s failed with an internal error", spec.subject, spec.trial)
            return TrialSummary.failure(spec, f"internal error {type(exc).__name__}: {exc}")
        log.info("%s/%s: done", spec.subject, spec.trial)
        return summary


def _init_worker(parent_pid: int) -> None:
    """Set up a local worker process: Ctrl-C is the parent's to handle (it stops the workers),
    log records go to the trials' log files only (not over the progress bar), and the worker
    exits when its parent dies (a SIGKILLed batch must not leave orphans computing)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    logging.getLogger("pipeline").propagate = False
    threading.Thread(target=_exit_with_parent, args=(parent_pid,), daemon=True, name="unloader-parent-watch").start()


def _exit_with_parent(parent_pid: int, period_s: float = 0.25) -> None:
    while os.getppid() == parent_pid:
        time.sleep(period_s)
    os._exit(1)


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


@contextlib.contextmanager
def output_lock(out_dir: Path, timeout_s: float = 10.0):
    """Hold ``OUT/.unloader-batch.lock`` for the batch: one batch at a time per directory.

    The lock (``flock``) dies with its holders, so a SIGKILLed batch frees it as soon as its
    workers have exited; meanwhile this waits up to ``timeout_s``. Without ``fcntl``
    (Windows) there is no lock.
    """
    try:
        import fcntl
    except ImportError:  # pragma: no cover - not POSIX
        yield
        return
    path = out_dir / LOCK_NAME
    with open(path, "a") as handle:
        deadline = time.monotonic() + timeout_s
        while True:
            try:
                fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
                break
            except BlockingIOError:
                if time.monotonic() > deadline:
                    raise UnloaderError("another unloader batch is writing to this directory", file=out_dir) from None
                time.sleep(0.1)
        yield


def remove_stale_partials(out_dir: Path) -> list[Path]:
    """Delete the temporary files a killed batch left (``.NAME.*.partial`` results,
    ``.cohort_summary.csv.*``). Call only while holding :func:`output_lock`: then no one
    is writing them, and no finished result is ever a temporary file."""
    patterns = ("*/.*.h5.*.partial", f".{SUMMARY_NAME}.*", f".{PARQUET_NAME}.*")
    stale = [path for pattern in patterns for path in out_dir.glob(pattern) if path.is_file()]
    for path in stale:
        path.unlink(missing_ok=True)
    if stale:
        log.info("removed %d temporary file(s) left by an interrupted batch", len(stale))
    return stale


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
) -> BatchReport:
    """Run every trial of a cohort; resumable; returns one summary per trial.

    ``jobs`` local worker processes (default: the cores available), or ``scheduler`` the
    address of a running Dask distributed scheduler, or an ``executor`` of your own.
    Writes ``OUT/<subject>/<trial>.h5`` and ``.log`` per trial and ``OUT/cohort_summary.csv``
    (and ``.parquet`` when pyarrow is installed). On Ctrl-C the workers are stopped, the
    summary of what finished is written, and KeyboardInterrupt is re-raised.
    """
    out_dir = Path(out_dir)
    if jobs is not None and jobs < 1:
        raise UnloaderError(f"--jobs must be at least 1, not {jobs}")
    check_cohort(specs)
    out_dir.mkdir(parents=True, exist_ok=True)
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
                with _executor(jobs, scheduler, executor, len(todo)) as pool:
                    _run_all(pool, todo, config, out_dir, results, progress)
        except KeyboardInterrupt:
            remove_stale_partials(out_dir)  # the stopped workers' unfinished files
            results += _written_meanwhile(todo, results, config, out_dir)
            rows = _in_cohort_order(specs, results, missing="interrupted")
            write_summaries(out_dir, rows, specs)
            finished = len(results) - len(done)
            log.warning(
                "interrupted: %d of %d trials to run finished and are kept in %s; "
                "rerun the same command to run the other %d",
                finished, len(todo), out_dir, len(todo) - finished,
            )
            raise
        rows = _in_cohort_order(specs, results)
        csv_path = write_summaries(out_dir, rows, specs)
    return BatchReport(rows, csv_path, time.perf_counter() - started)


def _written_meanwhile(todo, results, config, out_dir: Path) -> list[TrialSummary]:
    """Summaries of the trials of ``todo`` not in ``results`` whose results file was
    nevertheless completed (a worker finished it just before the interruption)."""
    reported = {(s.subject, s.trial) for s in results}
    unreported = [spec for spec in todo if (spec.subject, spec.trial) not in reported]
    return pending_trials(unreported, config, out_dir)[1]


def _run_all(pool: cf.Executor, todo, config, out_dir, results: list, progress: bool) -> None:
    """Submit every trial, append each summary to ``results`` as it completes, show progress."""
    level = min(logging.INFO, logging.getLogger("pipeline").getEffectiveLevel())
    futures = {pool.submit(_run_one, spec, config, out_dir, level): spec for spec in todo}
    failed = 0
    with logging_redirect_tqdm(), tqdm(total=len(todo), unit="trial", disable=not progress, dynamic_ncols=True) as bar:
        for count, future in enumerate(cf.as_completed(futures), start=1):
            summary = _outcome(future, futures[future])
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
            row = TrialSummary(subject=spec.subject, trial=spec.trial, status=missing, mass_kg=spec.mass)
        if row is not None:
            rows.append(row)
    return rows


class _executor:
    """Context manager choosing local processes, a Dask cluster, or a given executor.

    On KeyboardInterrupt local workers are terminated at once (not waited for) and the Dask
    client is closed, which cancels its tasks.
    """

    def __init__(self, jobs, scheduler, executor, n_trials: int):
        self.jobs, self.scheduler, self.given, self.n_trials = jobs, scheduler, executor, n_trials
        self.client = None
        self.pool = None

    def __enter__(self) -> cf.Executor:
        if self.given is not None:
            return self.given
        if self.scheduler:
            return self._dask_executor()
        workers = max(1, min(self.jobs or available_cores(), self.n_trials))
        self.pool = cf.ProcessPoolExecutor(max_workers=workers, initializer=_init_worker, initargs=(os.getpid(),))
        return self.pool

    def _dask_executor(self) -> cf.Executor:
        try:
            from distributed import Client
        except ImportError:
            raise UnloaderError("--scheduler needs Dask: pip install 'unloader[batch]'") from None
        try:
            self.client = Client(self.scheduler, timeout=SCHEDULER_TIMEOUT)
        except (OSError, ValueError, TypeError) as exc:
            raise UnloaderError(f"cannot reach the Dask scheduler at {self.scheduler}: {exc}") from None
        return self.client.get_executor()

    def __exit__(self, exc_type, exc, traceback) -> bool:
        if self.pool is not None:
            if exc_type is not None and issubclass(exc_type, KeyboardInterrupt):
                _terminate_workers(self.pool)
            self.pool.shutdown(wait=True, cancel_futures=True)
        if self.client is not None:
            self.client.close()
        return False


def available_cores() -> int:
    """The cores this process may use (its CPU affinity, e.g. under a cluster's cgroup)."""
    if hasattr(os, "sched_getaffinity"):
        return max(1, len(os.sched_getaffinity(0)))
    return os.cpu_count() or 1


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


def summary_rows(summaries: list[TrialSummary], specs: list[TrialSpec] | None = None) -> list[dict]:
    """The summary table as dicts: every TrialSummary field and, when the specs are given,
    each trial's subject overrides ``height_m`` and ``oa_fraction`` after ``mass_kg``."""
    overrides = {(s.subject, s.trial): {"height_m": s.height, "oa_fraction": s.oa_fraction} for s in specs or []}
    rows = []
    for summary in summaries:
        row = dataclasses.asdict(summary)
        if specs is not None:
            extra = overrides.get((summary.subject, summary.trial), {"height_m": None, "oa_fraction": None})
            row = _insert_after(row, "mass_kg", extra)
        rows.append(row)
    return rows


def _insert_after(row: dict, key: str, extra: dict) -> dict:
    items = list(row.items())
    at = list(row).index(key) + 1
    return dict(items[:at] + list(extra.items()) + items[at:])


def write_summaries(out_dir: Path, summaries: list[TrialSummary], specs: list[TrialSpec] | None = None) -> Path:
    """``OUT/cohort_summary.csv`` (and ``.parquet`` when pyarrow is installed); returns the CSV."""
    rows = summary_rows(summaries, specs)
    path = write_summary_csv(out_dir / SUMMARY_NAME, rows)
    if importlib.util.find_spec("pyarrow") is not None:
        write_summary_parquet(out_dir / PARQUET_NAME, rows)
    return path


def _atomic_write(path: Path, write) -> Path:
    """Call ``write(temporary_path)``, then rename the temporary file onto ``path``."""
    temporary = temporary_beside(path, suffix="")
    try:
        write(temporary)
        return publish(temporary, path)
    except BaseException:
        temporary.unlink(missing_ok=True)
        raise


def write_summary_csv(path: Path, rows: list[TrialSummary] | list[dict]) -> Path:
    """One row per trial, written atomically (temporary file, then rename)."""
    rows = [dataclasses.asdict(r) if dataclasses.is_dataclass(r) else r for r in rows]
    fields = list(rows[0]) if rows else [f.name for f in dataclasses.fields(TrialSummary)]

    def write(temporary: str) -> None:
        with open(temporary, "w", newline="", encoding="utf-8") as stream:
            writer = csv.DictWriter(stream, fieldnames=fields)
            writer.writeheader()
            writer.writerows(rows)

    return _atomic_write(Path(path), write)


def write_summary_parquet(path: Path, rows: list[dict]) -> Path:
    """The same table as Parquet (needs pyarrow), written atomically."""
    import pandas as pd

    return _atomic_write(Path(path), lambda temporary: pd.DataFrame(rows).to_parquet(temporary, index=False))


def read_summary_csv(path: str | Path) -> list[dict]:
    """The rows of a cohort summary CSV, numbers as floats (NaN for blank)."""
    with open(path, newline="", encoding="utf-8") as stream:
        return [{key: _number_or_text(value) for key, value in row.items()} for row in csv.DictReader(stream)]


def _number_or_text(value: str):
    try:
        return float(value)
    except ValueError:
        return value


# ----------------------------------------------------------------------------- cohort outputs


def cohort_curves(report: BatchReport) -> dict[str, np.ndarray]:
    """Per-trial gait-cycle curves (101 points) of MCF and LCF before and after, in BW.

    Returns arrays of shape (n_trials, 101) keyed ``mcf``, ``lcf``, ``mcf_after``,
    ``lcf_after``, plus ``percent`` (101,). Trials that failed are left out.
    """
    from pipeline.contact import ContactResult
    from pipeline.ingest import normalise_to_gait_cycle
    from pipeline.results import read_stage
    from pipeline.trial import Trial
    from pipeline.unloading import UnloadingResult

    curves: dict[str, list] = {"mcf": [], "lcf": [], "mcf_after": [], "lcf_after": []}
    percent = np.linspace(0.0, 100.0, 101)
    for summary in report.summaries:
        if summary.status == "failed" or not summary.result_file:
            continue
        path = summary.result_file
        events = read_stage(path, "ingest", Trial).events
        contact = read_stage(path, "contact", ContactResult)
        unloading = read_stage(path, "unloading", UnloadingResult)
        case = unloading.chosen or unloading.medial_minimum
        bw = summary.mass_kg * STANDARD_GRAVITY
        for key, values in (("mcf", contact.MCF), ("lcf", contact.LCF), ("mcf_after", case.MCF), ("lcf_after", case.LCF)):
            curves[key].append(normalise_to_gait_cycle(contact.time, values / bw, events)[1])
    out = {key: np.array(values) for key, values in curves.items()}
    out["percent"] = percent
    return out


def cohort_plots(report: BatchReport, out_dir: str | Path) -> list[Path]:
    """Mean ± SD over the cohort of MCF and LCF, before and after the correction (PNG)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from pipeline.plots import _save

    curves = cohort_curves(report)
    if curves["mcf"].size == 0:
        return []
    fig, axes = plt.subplots(2, 1, figsize=(7, 6.4), sharex=True)
    for ax, side in zip(axes, ("mcf", "lcf")):
        for key, colour, label in ((side, "k", "unbraced"), (f"{side}_after", "tab:green", "corrected")):
            data = curves[key]
            with warnings.catch_warnings():  # gait-cycle points no trial covers are NaN: expected
                warnings.simplefilter("ignore", RuntimeWarning)
                mean, sd = np.nanmean(data, axis=0), np.nanstd(data, axis=0)
            ax.plot(curves["percent"], mean, color=colour, label=f"{label} (mean ± SD, n = {len(data)})")
            ax.fill_between(curves["percent"], mean - sd, mean + sd, color=colour, alpha=0.2)
        ax.set_ylabel(f"{side.upper()} [BW]")
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    axes[0].set_title("Cohort compartment forces")
    axes[1].set_xlabel("gait cycle [%]")
    return [_save(fig, Path(out_dir) / "cohort_compartment_forces.png")]


def report_text(report: BatchReport, plots: list[Path]) -> str:
    """The printable end-of-batch report."""
    counts = {status: sum(s.status == status for s in report.summaries) for status in ("done", "skipped", "failed")}
    lines = [
        f"{len(report.summaries)} trials in {report.elapsed_s:.1f} s: "
        f"{counts['done']} done, {counts['skipped']} unchanged (skipped), {counts['failed']} failed",
        f"summary  {report.summary_csv}",
    ]
    lines += [f"plot     {p}" for p in plots]
    for failure in report.failed:
        trial_log = report.summary_csv.parent / failure.subject / f"{failure.trial}.log"
        lines.append(f"FAILED   {failure.subject}/{failure.trial}: {failure.error}  (log: {trial_log})")
    return "\n".join(lines)
