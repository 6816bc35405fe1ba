"""Resumability: unchanged trials are skipped by input key, changed ones (inputs, per-subject
overrides, configuration) are redone, and temporary files of a killed batch are removed."""

from __future__ import annotations

import pytest

from batch_cohort import BROKEN_TRIALS, GOOD_TRIALS, make_cohort
from batch_helpers import comparable, is_complete_result, temporary_files
from pipeline import batch
from pipeline.errors import UnloaderError


def _stamps(out, keys) -> dict:
    """(inode, mtime in ns) of each trial's results file: changes only when it is rewritten."""
    stamps = {}
    for subject, trial in keys:
        stat = (out / subject / f"{trial}.h5").stat()
        stamps[(subject, trial)] = (stat.st_ino, stat.st_mtime_ns)
    return stamps


def _statuses(report) -> dict:
    return {(s.subject, s.trial): s.status for s in report.summaries}


def _edit_one_number(path) -> None:
    """Change the last digit of the first data row's second cell of a .mot (still valid)."""
    lines = path.read_text().splitlines(keepends=True)
    row = next(i for i, line in enumerate(lines) if line.strip() == "endheader") + 2
    cells = lines[row].split("\t")
    cells[1] = cells[1][:-1] + ("1" if cells[1][-1] != "1" else "2")
    lines[row] = "\t".join(cells)
    path.write_text("".join(lines))


def test_rerun_redoes_only_changed_trials(tmp_path, config):
    cohort, out = make_cohort(tmp_path / "cohort"), tmp_path / "out"
    first = batch.run_batch(batch.discover_cohort(cohort), config, out, jobs=2, progress=False)
    assert _statuses(first) == {**dict.fromkeys(GOOD_TRIALS, "done"), **dict.fromkeys(BROKEN_TRIALS, "failed")}
    before = _stamps(out, GOOD_TRIALS)

    # temporary files as a SIGKILLed batch leaves them (names as results.write_results and
    # batch._atomic_write make them)
    (out / "s01" / ".walk1.h5.k3j9x.partial").write_bytes(b"\x89HDF truncated")
    (out / f".{batch.SUMMARY_NAME}.a8b7").write_text("subject,trial\n")

    # nothing changed: the good trials are skipped and their files untouched; failed ones retried
    second = batch.run_batch(batch.discover_cohort(cohort), config, out, jobs=2, progress=False)
    assert _statuses(second) == {**dict.fromkeys(GOOD_TRIALS, "skipped"), **dict.fromkeys(BROKEN_TRIALS, "failed")}
    assert _stamps(out, GOOD_TRIALS) == before
    assert temporary_files(out) == []
    # a skipped trial's row is the one stored in its results file: the same as when it ran
    assert [comparable(s) for s in second.summaries if s.status == "skipped"] == [
        {**comparable(s), "status": "skipped"} for s in first.summaries if s.status == "done"
    ]

    # s02's kinematics and s03's OA grade change: those two are redone, s01 is skipped
    _edit_one_number(cohort / "s02" / "walk1_ik.mot")
    subject_file = cohort / "s03" / "subject.toml"
    subject_file.write_text(subject_file.read_text().replace("oa_fraction = 0.9", "oa_fraction = 0.8"))
    third = batch.run_batch(batch.discover_cohort(cohort), config, out, jobs=2, progress=False)
    assert _statuses(third) == {
        ("s01", "walk1"): "skipped",
        ("s02", "walk1"): "done",
        ("s03", "walk1"): "done",
        **dict.fromkeys(BROKEN_TRIALS, "failed"),
    }
    after = _stamps(out, GOOD_TRIALS)
    assert after[("s01", "walk1")] == before[("s01", "walk1")]
    assert after[("s02", "walk1")] != before[("s02", "walk1")]
    assert after[("s03", "walk1")] != before[("s03", "walk1")]
    assert all(is_complete_result(out / s / f"{t}.h5") for s, t in GOOD_TRIALS)


def test_config_change_makes_every_trial_pending(serial_run, cohort_dir, config):
    _, out = serial_run
    specs = batch.discover_cohort(cohort_dir)
    todo, done = batch.pending_trials(specs, config, out)
    assert [(s.subject, s.trial) for s in done] == GOOD_TRIALS
    assert [(s.subject, s.trial) for s in todo] == BROKEN_TRIALS
    changed = config.replace("unloading", lateral_max_force_bw=config.unloading.lateral_max_force_bw + 0.5)
    todo, done = batch.pending_trials(specs, changed, out)
    assert done == [] and len(todo) == len(specs)


def test_a_truncated_results_file_is_redone(serial_run, cohort_dir, config, tmp_path):
    """A results file that is not a complete HDF5 file (e.g. copied half-way) is pending."""
    _, out = serial_run
    spec = batch.discover_cohort(cohort_dir)[0]
    copy = tmp_path / spec.subject / f"{spec.trial}.h5"
    copy.parent.mkdir()
    copy.write_bytes((out / spec.subject / f"{spec.trial}.h5").read_bytes()[:50_000])
    todo, done = batch.pending_trials([spec], config, tmp_path)
    assert (todo, done) == ([spec], [])


def test_a_missing_input_file_is_left_to_its_worker(cohort_dir, config, tmp_path):
    """Hashing the inputs of a trial whose file vanished must not stop the batch."""
    spec = batch.discover_cohort(cohort_dir)[0]
    gone = batch.dataclasses.replace(spec, kinematics=tmp_path / "gone_ik.mot")
    report = batch.run_batch([gone], config, tmp_path / "out", jobs=1, progress=False)
    assert report.summaries[0].status == "failed" and "gone_ik.mot" in report.summaries[0].error


def test_one_batch_at_a_time_per_output_directory(tmp_path):
    with batch.output_lock(tmp_path):
        with pytest.raises(UnloaderError, match="another unloader run or batch"):
            with batch.output_lock(tmp_path, timeout_s=0.3):
                pass
    with batch.output_lock(tmp_path, timeout_s=0.3):  # released with the first
        pass


def test_runs_share_an_output_directory_and_a_batch_excludes_them(tmp_path):
    """``unloader run``s of several trials into one folder hold the lock together (the red team's
    five parallel walks lost two to a 10-s wait); a batch waits for them, and they for a batch."""
    with batch.output_lock(tmp_path, shared=True):
        with batch.output_lock(tmp_path, timeout_s=0.3, shared=True):  # a second run: at once
            pass
        with pytest.raises(UnloaderError, match="another unloader run or batch"):
            with batch.output_lock(tmp_path, timeout_s=0.3):  # a batch
                pass
    with batch.output_lock(tmp_path):
        with pytest.raises(UnloaderError, match="another unloader batch is writing"):
            with batch.output_lock(tmp_path, timeout_s=0.3, shared=True):
                pass


def test_a_run_cleans_up_only_when_no_one_else_writes(tmp_path, config):
    """What an interrupted run left (a staging folder) is removed by the next run that finds the
    directory to itself, never while another run may be writing its own staging folder."""
    from pipeline.files import new_staging_dir
    from pipeline.job import run_trial

    leftover = new_staging_dir(tmp_path)
    with batch.output_lock(tmp_path, shared=True):  # another run, busy
        outcome = run_trial("subject01_walk1", config, tmp_path, plots=False, html=False)
        assert outcome.results_file.is_file() and leftover.is_dir()
    run_trial("subject01_walk1", config, tmp_path, plots=False, html=False)
    assert not leftover.exists()


def test_changing_the_grf_data_file_redoes_the_trial(tmp_path, config):
    cohort = make_cohort(tmp_path / "cohort", broken=False)
    specs = [s for s in batch.discover_cohort(cohort) if s.subject == "s01"]
    batch.run_batch(specs, config, tmp_path / "out", jobs=1, progress=False)
    _edit_one_number(cohort / "s01" / "walk1_grf.mot")
    todo, _ = batch.pending_trials(specs, config, tmp_path / "out")
    assert todo == specs


def test_results_of_other_code_are_redone(tmp_path, config, monkeypatch):
    """Results a different pipeline made (an update at the same version number, a local change)
    are run again, not kept as done with the old numbers (the red team's folder from this morning's
    tree kept its torques)."""
    from pipeline import job

    cohort = make_cohort(tmp_path / "cohort", broken=False)
    specs = [s for s in batch.discover_cohort(cohort) if s.subject == "s01"]
    batch.run_batch(specs, config, tmp_path / "out", jobs=1, progress=False)
    assert batch.pending_trials(specs, config, tmp_path / "out")[0] == []
    monkeypatch.setattr(job, "code_digest", lambda: "another pipeline")
    assert batch.pending_trials(specs, config, tmp_path / "out")[0] == specs
