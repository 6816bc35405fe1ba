"""The results file's low-level writer (issue #14) against h5py's high-level API.

:func:`pipeline.results.results_image` makes the HDF5 calls h5py's ``attrs[...] =``,
``create_group`` and ``create_dataset`` make, with types and property lists made once. The
reference below is the writer as it was before (the high-level calls, verbatim): both must give
the same bytes, on every kind of value a stage output holds and on a whole shipped trial, so every
reader (``read_stage``, the report, ``unloader compare``) sees the same file.
"""

from __future__ import annotations

import dataclasses
import datetime
import io
import json
from pathlib import Path

import h5py
import numpy as np
import pytest

from pipeline import __version__, results
from pipeline.params import quantity
from pipeline.results import read_provenance, read_stage, results_image, sha256

_STRING = h5py.string_dtype("utf-8")


# ----------------------------------------------------------------------------- the reference


def _ref_value(group, name, value, meta):
    if value is None:
        group.attrs[name] = results._NONE
    elif dataclasses.is_dataclass(value):
        _ref_dataclass(group.create_group(name), value)
    elif isinstance(value, dict):
        sub = group.create_group(name)
        sub.attrs["__kind__"] = "dict"
        for key, item in value.items():
            _ref_value(sub, str(key), item, {})
    elif isinstance(value, np.ndarray):
        dataset = group.create_dataset(name, data=value, **results._compression(value))
        if "unit" in meta:
            dataset.attrs["units"] = meta["unit"] or "1"
        if meta.get("frame"):
            dataset.attrs["frame"] = meta["frame"]
    elif isinstance(value, (list, tuple)) and value and all(dataclasses.is_dataclass(v) for v in value):
        sub = group.create_group(name)
        sub.attrs["__kind__"] = "list"
        for index, item in enumerate(value):
            _ref_dataclass(sub.create_group(str(index)), item)
    elif isinstance(value, (list, tuple)) and all(isinstance(v, str) for v in value):
        dataset = group.create_dataset(name, data=np.array(value, dtype=object), dtype=_STRING)
        dataset.attrs["__kind__"] = type(value).__name__
    elif isinstance(value, (list, tuple)):
        dataset = group.create_dataset(name, data=np.asarray(value))
        dataset.attrs["__kind__"] = type(value).__name__
    elif isinstance(value, Path):
        group.attrs[name] = str(value)
    else:
        group.attrs[name] = value


def _ref_dataclass(group, instance):
    group.attrs["__class__"] = f"{type(instance).__module__}.{type(instance).__qualname__}"
    docs, units = {}, {}
    for f in dataclasses.fields(instance):
        value = getattr(instance, f.name)
        _ref_value(group, f.name, value, f.metadata)
        if f.metadata.get("doc") and isinstance(value, np.ndarray):
            docs[f.name] = f.metadata["doc"]
        if f.metadata.get("unit") and isinstance(value, (bool, int, float, str, np.generic)):
            units[f.name] = f.metadata["unit"]
    if docs:
        group.attrs["__docs__"] = json.dumps(docs, ensure_ascii=False)
    if units:
        group.attrs["__units__"] = json.dumps(units, ensure_ascii=False)


def _reference_image(stages, *, trial, config_toml, inputs, extra, created):
    buffer = io.BytesIO()
    with h5py.File(buffer, "w") as h5:
        group = h5.create_group("provenance")
        group.attrs["package_version"] = __version__
        group.attrs["created_utc"] = created
        group.attrs["trial"] = trial
        group.create_dataset("config_toml", data=config_toml, dtype=_STRING)
        files = group.create_group("inputs")
        for role, file in inputs.items():
            entry = files.create_group(role)
            entry.attrs["path"] = str(Path(file).resolve())
            entry.attrs["sha256"] = sha256(file)
        for key, value in extra.items():
            _ref_value(group, key, value, {})
        for name, output in stages.items():
            _ref_dataclass(h5.create_group(name), output)
    return buffer.getvalue()


# ----------------------------------------------------------------------------- the cases


@dataclasses.dataclass
class Inner:
    gain: float
    label: str
    flag: bool = True


@dataclasses.dataclass
class Everything:
    """One field of every kind the writer stores."""

    time: np.ndarray = quantity("s", "sample times")
    force: np.ndarray = quantity("N", "a force", frame="tibia_r")
    ratio: np.ndarray = quantity("", "dimensionless")
    big: np.ndarray = quantity("rad", "large enough to be compressed")
    mask: np.ndarray = dataclasses.field(default_factory=lambda: np.array([True, False, True]))
    counts: np.ndarray = dataclasses.field(default_factory=lambda: np.arange(5, dtype=np.int32))
    strided: np.ndarray = dataclasses.field(default_factory=lambda: np.arange(20.0).reshape(4, 5)[:, ::2])
    scalar_array: np.ndarray = dataclasses.field(default_factory=lambda: np.array(2.5))
    empty: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros((0, 3)))
    names: list = dataclasses.field(default_factory=lambda: ["fx", "fy", "größe"])
    pair: tuple = (1.0, 2.0)
    numbers: list = dataclasses.field(default_factory=lambda: [1, 2, 3])
    source: str = "joint_reaction — résumé"
    peak: float = quantity("N", "the peak", default=3.0)
    count: int = 7
    on: bool = False
    np_float: np.float64 = dataclasses.field(default_factory=lambda: np.float64(1.25))
    np_int: np.int64 = dataclasses.field(default_factory=lambda: np.int64(-4))
    np_bool: np.bool_ = dataclasses.field(default_factory=lambda: np.bool_(True))
    np_single: np.float32 = dataclasses.field(default_factory=lambda: np.float32(0.5))
    file: Path = Path("/some/where.mot")
    missing: float | None = None
    settings: Inner | None = None
    cases: list[Inner] = dataclasses.field(default_factory=list)
    extras: dict = dataclasses.field(default_factory=dict)


def _everything() -> Everything:
    t = np.linspace(0.0, 1.0, 11)
    return Everything(
        time=t, force=np.column_stack([t, 2 * t, 3 * t]), ratio=t / 2,
        big=np.sin(np.linspace(0.0, 30.0, 300_000)).reshape(10_000, 30),  # above _COMPRESS_FROM: deflated
        settings=Inner(gain=1.5, label="butterworth"),
        cases=[Inner(gain=1.0, label="a"), Inner(gain=2.0, label="b", flag=False)],
        extras={"order": 3, "cutoff_hz": 6.0, "ünïcode key": "x", "nested": {"a": np.ones(3)},
                "none": None},
    )


@pytest.fixture
def fixed_clock(monkeypatch):
    created = "2026-01-02T03:04:05+00:00"

    class Clock(datetime.datetime):
        @classmethod
        def now(cls, tz=None):
            return datetime.datetime.fromisoformat(created)

    monkeypatch.setattr(results._dt, "datetime", Clock)
    return created


def _inputs(tmp_path: Path) -> dict:
    source = tmp_path / "walk.mot"
    source.write_text("some input bytes\n")
    return {"kinematics": source}


def test_every_kind_of_value_gives_the_same_bytes(tmp_path, fixed_clock):
    kwargs = dict(trial="s/t", config_toml="[a]\nb = 1\n", inputs=_inputs(tmp_path),
                  extra={"input_key": "abc", "window_s": (0.5, 1.5), "filter": {"cutoff_hz": 6.0}})
    odd = _everything()
    odd.extras = {"__kind__": "an attribute written twice"}  # replaced, as h5py's attrs[...] = replaces
    stages = {"contact": _everything(), "odd": odd, "other": Inner(gain=3.0, label="z")}
    fast = results_image(stages, **kwargs)
    assert fast == _reference_image(stages, created=fixed_clock, **kwargs)
    path = tmp_path / "x.h5"
    path.write_bytes(fast)
    back = read_stage(path, "contact", Everything)
    assert back.source == "joint_reaction — résumé" and back.names == ["fx", "fy", "größe"]
    assert back.extras["order"] == 3 and back.cases[1].flag is False and back.np_bool and back.missing is None
    np.testing.assert_array_equal(back.strided, np.arange(20.0).reshape(4, 5)[:, ::2])
    assert read_provenance(path)["created_utc"] == fixed_clock
    with h5py.File(path, "r") as h5:
        assert h5["contact/big"].compression == "gzip" and h5["contact/force"].compression is None


def test_a_shipped_trial_gives_the_same_bytes(tmp_path, fixed_clock):
    """The whole subject01 walk1 results file: ~200 datasets, ~500 attributes, compressed arrays."""
    from pipeline.config import config_to_toml, default_config
    from pipeline.job import compute_stages, config_for, input_key, run_input_files, shipped_spec

    spec = shipped_spec("subject01_walk1")
    config = config_for(spec, default_config())
    outputs = compute_stages(spec, config)
    kwargs = dict(trial=f"{spec.subject}/{spec.trial}", config_toml=config_to_toml(config),
                  inputs=run_input_files(spec, config), extra={**outputs.provenance, "input_key": input_key(spec, config)})
    fast = results_image(outputs.stages, **kwargs)
    assert fast == _reference_image(outputs.stages, created=fixed_clock, **kwargs)
    with h5py.File(io.BytesIO(fast), "r") as h5:
        counts = {"datasets": 0, "attributes": len(h5.attrs)}

        def visit(_, node):
            counts["datasets"] += isinstance(node, h5py.Dataset)
            counts["attributes"] += len(node.attrs)

        h5.visititems(visit)
    assert counts["datasets"] > 150 and counts["attributes"] > 400  # the case the fast path is for
