"""Units and docs of a stage's fields read back from the results file (pipeline.results.field_metadata)."""

from __future__ import annotations

import dataclasses

import h5py
import numpy as np

from pipeline.params import quantity
from pipeline.results import field_metadata, read_stage, write_results


@dataclasses.dataclass
class _Stage:
    force: np.ndarray = quantity("N", "compartment force", frame="tibia")
    peak: float = quantity("N·m", "peak moment")
    label: str = quantity("", "a name")


def test_units_and_docs_round_trip_with_one_attribute_per_group(tmp_path):
    stage = _Stage(force=np.arange(5.0), peak=3.5, label="x")
    path = write_results(tmp_path / "t.h5", {"stage": stage}, trial="s/t", config_toml="", inputs={})
    with h5py.File(path) as h5:
        group = h5["stage"]
        assert group["force"].attrs["units"] == "N" and group["force"].attrs["frame"] == "tibia"
        assert "doc" not in group["force"].attrs and "peak.units" not in group.attrs  # one JSON attribute each
        assert field_metadata(group, "force") == {"units": "N", "frame": "tibia", "doc": "compartment force"}
        assert field_metadata(group, "peak") == {"units": "N·m"}
        assert field_metadata(group, "label") == {}
    back = read_stage(path, "stage", _Stage)
    assert back.peak == 3.5 and back.label == "x" and np.array_equal(back.force, stage.force)
