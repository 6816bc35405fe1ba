"""The Dask path (``--scheduler``): the same code path on a LocalCluster gives the same results."""

from __future__ import annotations

import logging

import pytest

from batch_cohort import GOOD_TRIALS
from batch_helpers import assert_same_datasets, by_trial, comparable
from pipeline import batch
from pipeline.errors import UnloaderError

distributed = pytest.importorskip("distributed")


@pytest.fixture(scope="module")
def cluster():
    """Two single-threaded worker processes, as ``dask worker`` would start them."""
    with distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0", silence_logs=logging.ERROR
    ) as local:
        yield local


def test_dask_results_equal_serial(cluster, cohort_dir, config, serial_run, tmp_path):
    serial, _ = serial_run
    report = batch.run_batch(
        batch.discover_cohort(cohort_dir), config, tmp_path, scheduler=cluster.scheduler_address, progress=False
    )
    assert [comparable(s) for s in report.summaries] == [comparable(s) for s in serial.summaries]
    ours, theirs = by_trial(report.summaries), by_trial(serial.summaries)
    for key in GOOD_TRIALS:
        assert_same_datasets(ours[key].result_file, theirs[key].result_file)
    for s in report.summaries:  # the per-trial logs are written on the Dask workers too
        assert f"{s.subject}/{s.trial}: started" in (tmp_path / s.subject / f"{s.trial}.log").read_text()


def test_threaded_dask_worker_keeps_trial_logs_apart(cohort_dir, config, tmp_path):
    """One worker running two trials at once in threads: each log holds only its trial."""
    specs = [s for s in batch.discover_cohort(cohort_dir) if (s.subject, s.trial) in GOOD_TRIALS[:2]]
    with distributed.LocalCluster(
        n_workers=1, threads_per_worker=2, processes=False, dashboard_address=":0", silence_logs=logging.ERROR
    ) as local:
        report = batch.run_batch(specs, config, tmp_path, scheduler=local.scheduler_address, progress=False)
    assert [s.status for s in report.summaries] == ["done", "done"]
    for spec, other in zip(specs, reversed(specs)):
        text = (tmp_path / spec.subject / f"{spec.trial}.log").read_text()
        assert f"{spec.subject}/{spec.trial}: started" in text and f"{spec.subject}/{spec.trial}: done" in text
        assert f"{other.subject}/{other.trial}" not in text, text


def test_unreachable_scheduler_is_a_user_error(cohort_dir, config, tmp_path, monkeypatch):
    from pipeline import scheduling

    monkeypatch.setattr(scheduling, "SCHEDULER_TIMEOUT", "1s")
    with pytest.raises(UnloaderError, match="cannot reach the Dask scheduler"):
        batch.run_batch(batch.discover_cohort(cohort_dir)[:1], config, tmp_path, scheduler="tcp://127.0.0.1:9", progress=False)
