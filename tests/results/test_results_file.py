"""The HDF5 results file: round trip into the same dataclasses, units, atomic replacement.

Expected values are closed-form: what goes in must come out unchanged.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import h5py
import numpy as np
import pytest

from pipeline.params import quantity
from pipeline.trial import GaitEvents
from pipeline.results import is_complete, read_provenance, read_stage, sha256, write_results


@dataclasses.dataclass
class Inner:
    gain: float
    label: str


@dataclasses.dataclass
class StageOut:
    time: np.ndarray = quantity("s")
    force: np.ndarray = quantity("N", frame="tibia_r")
    names: list[str] = dataclasses.field(default_factory=list)
    source: str = "joint_reaction"
    peak: float = 0.0
    settings: Inner | None = None
    extras: dict = dataclasses.field(default_factory=dict)
    missing: float | None = None


def _sample() -> StageOut:
    t = np.linspace(0.0, 1.0, 11)
    return StageOut(
        time=t,
        force=np.column_stack([t, 2 * t, 3 * t]),
        names=["fx", "fy", "fz"],
        peak=3.0,
        settings=Inner(gain=1.5, label="butterworth"),
        extras={"order": 3, "cutoff_hz": 6.0},
    )


def _inputs(tmp_path: Path) -> dict[str, Path]:
    source = tmp_path / "walk.mot"
    source.write_text("some input bytes\n")
    return {"kinematics": source}


def test_round_trip_returns_the_same_dataclass(tmp_path):
    out = tmp_path / "trial.h5"
    write_results(out, {"contact": _sample()}, trial="t", config_toml="[a]\nb = 1\n", inputs=_inputs(tmp_path))
    back = read_stage(out, "contact", StageOut)
    original = _sample()
    np.testing.assert_array_equal(back.time, original.time)
    np.testing.assert_array_equal(back.force, original.force)
    assert back.names == original.names
    assert back.source == original.source and back.peak == original.peak
    assert back.settings == original.settings
    assert back.extras == {"order": 3, "cutoff_hz": 6.0}
    assert back.missing is None


def test_units_and_frames_are_attributes(tmp_path):
    out = tmp_path / "trial.h5"
    write_results(out, {"contact": _sample()}, trial="t", config_toml="", inputs=_inputs(tmp_path))
    with h5py.File(out) as h5:
        assert h5["contact/force"].attrs["units"] == "N"
        assert h5["contact/force"].attrs["frame"] == "tibia_r"
        assert h5["contact/time"].attrs["units"] == "s"


def test_provenance_records_inputs_with_their_hash(tmp_path):
    inputs = _inputs(tmp_path)
    out = tmp_path / "trial.h5"
    write_results(out, {}, trial="t", config_toml="[x]\n", inputs=inputs, extra={"axial_source": "jr"})
    info = read_provenance(out)
    assert info["inputs"]["kinematics"]["sha256"] == sha256(inputs["kinematics"])
    assert info["axial_source"] == "jr"
    assert info["config_toml"] == "[x]\n"
    assert info["trial"] == "t"


def test_interrupted_write_keeps_the_earlier_good_file(tmp_path):
    out = tmp_path / "trial.h5"
    write_results(out, {"contact": _sample()}, trial="t", config_toml="", inputs=_inputs(tmp_path))
    before = out.read_bytes()

    @dataclasses.dataclass
    class Broken:
        value: object

    with pytest.raises(TypeError):
        write_results(out, {"contact": _sample(), "bad": Broken(object())}, trial="t", config_toml="", inputs={})
    assert out.read_bytes() == before  # the good file is untouched
    assert [p.name for p in tmp_path.iterdir() if p.suffix == ".partial"] == []  # no leftovers
    assert is_complete(out, ["contact"])


def test_is_complete_rejects_truncated_and_partial_files(tmp_path):
    out = tmp_path / "trial.h5"
    write_results(out, {"contact": _sample()}, trial="t", config_toml="", inputs=_inputs(tmp_path))
    truncated = tmp_path / "cut.h5"
    truncated.write_bytes(out.read_bytes()[:500])
    assert not is_complete(truncated, ["contact"])
    assert not is_complete(out, ["contact", "control"])
    assert not is_complete(tmp_path / "absent.h5", [])


@dataclasses.dataclass
class Holder:
    items: list[Inner]
    by_name: dict


def test_lists_and_dicts_of_dataclasses_round_trip(tmp_path):
    out = tmp_path / "trial.h5"
    events = GaitEvents(side="r", heel_strikes=np.array([0.5, 1.6]), toe_offs=np.array([1.1]), threshold_n=20.0)
    holder = Holder(items=[Inner(1.0, "a"), Inner(2.0, "b")], by_name={"x": events})
    write_results(out, {"h": holder}, trial="t", config_toml="", inputs={})
    back = read_stage(out, "h", Holder)
    assert back.items == holder.items
    rebuilt = back.by_name["x"]  # no type hint inside a dict: rebuilt from the stored class name
    assert isinstance(rebuilt, GaitEvents)
    np.testing.assert_array_equal(rebuilt.heel_strikes, events.heel_strikes)


def test_a_remembered_digest_follows_the_file(tmp_path, monkeypatch):
    """sha256 remembers the digest of a settled file by its stat; a rewrite (same size, even with
    the old modification time put back) changes the change time and is hashed again; a file
    changed within SETTLED_S is never remembered."""
    import hashlib
    import os

    from pipeline import results

    path = tmp_path / "model.osim"
    path.write_bytes(b"a" * 100)
    old = path.stat()
    os.utime(path, ns=(old.st_atime_ns - 10**10, old.st_mtime_ns - 10**10))
    monkeypatch.setattr(results, "SETTLED_S", 0.0)
    assert sha256(path) == hashlib.sha256(b"a" * 100).hexdigest()
    assert any(key[0] == os.path.abspath(path) for key in results._DIGESTS)
    settled = path.stat()
    path.write_bytes(b"b" * 100)
    os.utime(path, ns=(settled.st_atime_ns, settled.st_mtime_ns))  # size and mtime as before: ctime differs
    assert sha256(path) == hashlib.sha256(b"b" * 100).hexdigest()
    monkeypatch.setattr(results, "SETTLED_S", 3600.0)
    fresh = tmp_path / "fresh.mot"
    fresh.write_bytes(b"c")
    sha256(fresh)
    assert not any(key[0] == os.path.abspath(fresh) for key in results._DIGESTS)
