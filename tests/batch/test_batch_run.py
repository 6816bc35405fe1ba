"""A batch over the generated cohort: parallel equals serial, failures stay isolated,
one log per trial, the summary and the cohort plots."""

from __future__ import annotations

import math
import warnings

import pytest

from batch_cohort import BROKEN_TRIALS, GOOD_TRIALS, SUBJECTS
from batch_helpers import assert_same_datasets, by_trial, comparable, is_complete_result
from pipeline import batch
from pipeline.trial_summary import TrialSummary


def test_parallel_results_equal_serial(serial_run, parallel_run):
    (serial, _), (parallel, _) = serial_run, parallel_run
    assert [comparable(s) for s in parallel.summaries] == [comparable(s) for s in serial.summaries]
    serial_by, parallel_by = by_trial(serial.summaries), by_trial(parallel.summaries)
    for key in GOOD_TRIALS:
        assert_same_datasets(serial_by[key].result_file, parallel_by[key].result_file)


def test_summary_csv_holds_the_report_rows(parallel_run):
    report, out = parallel_run
    rows = batch.read_summary_csv(out / batch.SUMMARY_NAME)
    assert [comparable({k: v for k, v in r.items() if k not in ("height_m", "oa_fraction", "side")}) for r in rows] == [
        comparable(s) for s in report.summaries
    ]
    # the per-subject overrides are in the table, as written in each subject.toml (conftest)
    good = {(r["subject"], r["trial"]): r for r in rows if r["status"] == "done"}
    assert {key: (r["mass_kg"], r["oa_fraction"]) for key, r in good.items()} == {
        (subject, "walk1"): SUBJECTS[subject] for subject in SUBJECTS
    }
    assert {r["side"] for r in rows} == {"r"}  # the braced knee of every trial (the default)


def test_body_weight_columns_are_newtons_over_mass_times_g(parallel_run):
    for s in parallel_run[0].summaries:
        if s.status != "done":
            continue
        weight = s.mass_kg * 9.80665
        for newtons, bw in ((s.peak_mcf_n, s.peak_mcf_bw), (s.peak_lcf_after_n, s.peak_lcf_after_bw)):
            assert bw == pytest.approx(newtons / weight, rel=1e-12)


def test_oa_grade_changes_the_correction(parallel_run):
    """The subjects share the gait; P_OA thins the medial cartilage (h_s1 = (1 - P_OA) h), so
    the correction grows with it (measured when this test was written: 1.05, 1.50, 1.78 deg
    for P_OA 0.60, 0.75, 0.90)."""
    summaries = by_trial(parallel_run[0].summaries)
    angles = [summaries[(subject, "walk1")].correction_deg for subject in sorted(SUBJECTS, key=lambda s: SUBJECTS[s][1])]
    assert angles == sorted(angles) and angles[0] < angles[-1]


def test_broken_trials_fail_alone_with_the_file_named(parallel_run, cohort_dir):
    report, out = parallel_run
    summaries = by_trial(report.summaries)
    assert {key: summaries[key].status for key in GOOD_TRIALS + BROKEN_TRIALS} == {
        **{key: "done" for key in GOOD_TRIALS},
        **{key: "failed" for key in BROKEN_TRIALS},
    }
    assert str(cohort_dir / "s04" / "walk1_ik.mot") in summaries[BROKEN_TRIALS[0]].error
    assert "'abc'" in summaries[BROKEN_TRIALS[0]].error
    assert str(cohort_dir / "s04" / "walk2_grf.xml") in summaries[BROKEN_TRIALS[1]].error
    assert "walk2_grf.mot" in summaries[BROKEN_TRIALS[1]].error
    assert [(s.subject, s.trial) for s in report.failed] == BROKEN_TRIALS
    for subject, trial in BROKEN_TRIALS:
        assert not (out / subject / f"{trial}.h5").exists()
    for subject, trial in GOOD_TRIALS:
        assert is_complete_result(out / subject / f"{trial}.h5")


def test_each_trial_logs_to_its_own_file(parallel_run):
    report, out = parallel_run
    for s in report.summaries:
        text = (out / s.subject / f"{s.trial}.log").read_text()
        assert f"{s.subject}/{s.trial}: started" in text
        others = [f"{o.subject}/{o.trial}" for o in report.summaries if o is not s]
        assert not any(f"{other}:" in text or f"{other} " in text for other in others), text
        if s.status == "failed":
            assert "ERROR" in text and s.error in text
        else:
            assert f"{s.subject}/{s.trial}: done" in text


def test_cohort_plots_without_nan_warnings(serial_run, tmp_path):
    """subject01 covers 0-80 % of its cycle: the curves end in NaN, and plotting them must
    not warn (mean/SD of all-NaN columns)."""
    report, _ = serial_run
    curves = batch.cohort_curves(report)
    assert curves["mcf"].shape == (len(GOOD_TRIALS), 101)
    assert math.isnan(curves["mcf"][0, -1]) and not math.isnan(curves["mcf"][0, 0])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        paths = batch.cohort_plots(report, tmp_path)
    assert [p.name for p in paths] == ["cohort_compartment_forces.png"] and paths[0].stat().st_size > 10_000


def test_a_dead_worker_fails_its_trial_not_the_batch(monkeypatch, tmp_path, cohort_dir, config):
    """A worker process that dies (segfault, OOM kill: here os._exit) is reported as a failure."""
    import multiprocessing
    import os

    if multiprocessing.get_start_method() != "fork":
        pytest.skip("the patched run_spec reaches the workers only when they are forked")
    monkeypatch.setattr(batch, "run_spec", lambda spec, config, out_dir: os._exit(3))
    specs = [s for s in batch.discover_cohort(cohort_dir) if (s.subject, s.trial) in GOOD_TRIALS[:1]]
    report = batch.run_batch(specs, config, tmp_path, jobs=1, progress=False)
    assert [s.status for s in report.summaries] == ["failed"]
    assert "worker process died" in report.summaries[0].error


def test_a_dead_worker_fails_the_trials_left_not_the_batch(monkeypatch, tmp_path, cohort_dir, config):
    """With trials handed to the pool one by one, a worker that dies breaks the pool: the trials not yet
    handed fail with the same reason instead of the batch raising."""
    import multiprocessing
    import os

    if multiprocessing.get_start_method() != "fork":
        pytest.skip("the patched run_spec reaches the workers only when they are forked")
    monkeypatch.setattr(batch, "run_spec", lambda spec, config, out_dir: os._exit(3))
    specs = [s for s in batch.discover_cohort(cohort_dir) if (s.subject, s.trial) in GOOD_TRIALS]
    assert len(specs) >= 3
    report = batch.run_batch(specs, config, tmp_path, jobs=1, progress=False)
    assert [s.status for s in report.summaries] == ["failed"] * len(specs)
    assert all("worker process died" in s.error for s in report.summaries)


def test_bad_cohorts_are_user_errors(cohort_dir, config, tmp_path):
    specs = batch.discover_cohort(cohort_dir)
    with pytest.raises(batch.UnloaderError, match="listed twice"):
        batch.run_batch(specs + specs[:1], config, tmp_path, progress=False)
    with pytest.raises(batch.UnloaderError, match="--jobs"):
        batch.run_batch(specs, config, tmp_path, jobs=0, progress=False)


def test_failure_rows_keep_subject_and_mass(cohort_dir):
    spec = batch.discover_cohort(cohort_dir)[0]
    row = TrialSummary.failure(spec, "x")
    assert (row.subject, row.trial, row.status, row.mass_kg) == (spec.subject, spec.trial, "failed", spec.mass)


def test_trials_run_longest_first_and_are_reported_in_cohort_order(tmp_path, cohort_dir, config):
    """Submission order: the largest kinematics file first (LPT), a missing file last; the
    summary keeps the cohort's order."""
    import dataclasses

    from pipeline.job import TrialSpec

    files = {name: tmp_path / f"{name}.mot" for name in ("short", "long", "middle")}
    for size, path in zip((10, 1000, 100), files.values()):
        path.write_text("x" * size)
    specs = [TrialSpec(subject=name, trial="walk", kinematics=path, external_loads=path, mass=70.0, height=1.7)
             for name, path in files.items()]
    missing = dataclasses.replace(specs[0], subject="gone", kinematics=tmp_path / "absent.mot")
    order = [s.subject for s in batch.longest_first([missing, *specs])]
    assert order == ["long", "middle", "short", "gone"]

    cohort = batch.discover_cohort(cohort_dir)
    submitted = []

    class Recording(batch.cf.ThreadPoolExecutor):
        def submit(self, fn, *args, **kwargs):
            submitted.append((args[0].subject, args[0].trial))
            return super().submit(fn, *args, **kwargs)

    with Recording(max_workers=1) as pool:
        report = batch.run_batch(cohort, config, tmp_path / "out", executor=pool, progress=False)
    assert submitted == [(s.subject, s.trial) for s in batch.longest_first(cohort)]
    assert [(s.subject, s.trial) for s in report.summaries] == [(s.subject, s.trial) for s in cohort]


def test_model_queue_keeps_a_worker_on_its_model_longest_first(tmp_path):
    """A free worker gets the longest remaining trial of the model it ran, else the longest trial of a
    model no other worker runs, else the longest of all; every trial exactly once."""
    from pipeline.job import TrialSpec

    def spec(model, name, size):
        path = tmp_path / f"{model}_{name}.mot"
        path.write_text("x" * size)
        return TrialSpec(subject=f"{model}_{name}", trial="walk", kinematics=path, external_loads=path, mass=70.0,
                         height=1.7, model=model)

    specs = [spec("a", "1", 50), spec("b", "1", 900), spec("a", "2", 400), spec("c", "1", 300), spec("b", "2", 100),
             spec("c", "2", 20)]
    queue = batch.ModelQueue(specs)
    first = queue.next()
    second = queue.next(busy=[batch._model_key(first)])
    assert (first.subject, second.subject) == ("b_1", "a_2")  # the longest; then the longest of another model
    assert queue.next(first, busy=[batch._model_key(second)]).subject == "b_2"  # the same model, though shorter
    assert queue.next(second, busy=["b"]).subject == "a_1"
    assert queue.next(second, busy=[batch._model_key(first)]).subject == "c_1"  # a's done: a model nobody runs
    last = queue.next(first, busy=[("c", "r")])  # b's done, only c is left though another worker runs it
    assert last.subject == "c_2" and queue.next(first) is None and queue.remaining == 0


def test_a_local_pool_runs_every_trial_once_with_model_affinity(tmp_path, cohort_dir, config):
    """With local workers only as many trials as workers are in the pool: every trial runs once (the
    cohort's bad file fails alone), the summary keeps the cohort's order."""
    from pathlib import Path

    cohort = batch.discover_cohort(cohort_dir)
    report = batch.run_batch(cohort, config, tmp_path / "out", jobs=2, progress=False)
    assert [(s.subject, s.trial) for s in report.summaries] == [(s.subject, s.trial) for s in cohort]
    failed = [s.subject for s in report.summaries if s.status == "failed"]
    assert set(failed) == {"s04"} and len(failed) < len(cohort) - 2
    assert all(Path(s.result_file).is_file() for s in report.summaries if s.status == "done")
