"""The run's page process (pipeline.side_processes.PageProcess): it writes the page write_trial_report writes,
and a failure in it leaves the page to the run's own process."""

from __future__ import annotations

import base64
import os
import re

import pytest

from pipeline.side_processes import PageProcess


@pytest.fixture(scope="module")
def results(tmp_path_factory):
    from pipeline.config import default_config
    from pipeline.job import compute_and_write, shipped_spec

    spec = shipped_spec("subject01_walk1")
    return spec, compute_and_write(spec, default_config(), tmp_path_factory.mktemp("out"))[1]


_UUID = re.compile(rb"[0-9a-f]{8}-[0-9a-f]{4}-[0-9a-f]{4}-[0-9a-f]{4}-[0-9a-f]{12}")


def _without_uuids(page: bytes) -> bytes:
    """The page with meshcat's random object ids (in its base64 scene commands) made equal."""
    def plain(match):
        return _UUID.sub(b"uuid", base64.b64decode(match.group(1)))

    return re.sub(rb"base64,([A-Za-z0-9+/=]+)", plain, page)


def test_the_child_writes_the_page_this_process_writes(results, tmp_path):
    from pipeline.report import write_trial_report

    spec, h5 = results
    pager = PageProcess(spec.model, spec.side)
    assert pager.process is not None and pager.process.pid != os.getpid()
    assert pager.write(h5)
    written = pager.wait()
    assert written is not None and written[0] == h5.with_suffix(".html") and written[1] == written[0].stat().st_size
    mine, _ = write_trial_report(h5, tmp_path / "here.html")
    child_page, own_page = written[0].read_bytes(), mine.read_bytes()
    assert b"MeshCat" in child_page and len(child_page) > 1_000_000
    assert _without_uuids(child_page) == _without_uuids(own_page)


def test_a_failure_in_the_child_leaves_the_page_to_this_process(tmp_path):
    pager = PageProcess("subject01", "r")
    assert pager.write(tmp_path / "missing.h5")  # no such results file
    assert pager.wait() is None  # the caller writes the page itself (and raises its error)
    assert pager.process is None


def test_stopped_before_it_is_sent_anything(tmp_path):
    pager = PageProcess("no such model", "r")  # its warm-up fails quietly
    pid = pager.process.pid
    pager.stop()
    with pytest.raises(ProcessLookupError):
        os.kill(pid, 0)
    pager.stop()  # idempotent
