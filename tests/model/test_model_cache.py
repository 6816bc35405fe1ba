"""The per-process model cache of :func:`pipeline.model.load_model` (issue #14).

A batch worker loads each model once: the cache is keyed by the model file's path, size and
modification time and the options; every call gets its own Pinocchio model; a trial computed
with a cached model equals the same trial computed with the cache off.
"""

from __future__ import annotations

import os
import shutil

import numpy as np
import pytest

from pipeline.model import load_model
from pipeline.model.loader import _MODEL_CACHE, clear_model_cache


def test_a_second_load_is_the_cached_model_with_its_own_pinocchio_model():
    clear_model_cache()
    first = load_model("subject01", geometry=False)
    second = load_model("subject01", geometry=False)
    assert len(_MODEL_CACHE) == 1
    assert second.model is not first.model and second.sidecar is first.sidecar
    i = first.joint_index(first.knee.flexion_coordinate)
    first.model.lowerPositionLimit[i] = -9.0  # a caller changing its copy
    assert load_model("subject01", geometry=False).model.lowerPositionLimit[i] != -9.0
    assert load_model("subject01", geometry=False, side="l").knee.side == "l"  # options are part of the key
    assert len(_MODEL_CACHE) == 2


def test_a_changed_model_file_is_reloaded(tmp_path):
    from pipeline.paths import data_dir

    folder = tmp_path / "subject01"
    shutil.copytree(data_dir("models") / "subject01", folder)
    urdf = folder / "subject01.urdf"
    before = load_model(urdf, geometry=False)
    text = urdf.read_text()
    mass = 'value="3.58100089669871"'
    assert mass in text
    urdf.write_text(text.replace(mass, 'value="4.0"', 1))
    stat = urdf.stat()
    os.utime(urdf, ns=(stat.st_atime_ns, stat.st_mtime_ns + 10**9))
    after = load_model(urdf, geometry=False)
    masses = [sum(i.mass for i in km.model.inertias) for km in (before, after)]
    assert masses[1] == pytest.approx(masses[0] + 4.0 - 3.58100089669871)


def test_a_trial_is_the_same_with_and_without_the_cache(monkeypatch):
    from pipeline.config import default_config
    from pipeline.job import compute_stages, shipped_spec

    spec, config = shipped_spec("lenhart2015_overground17"), default_config()
    clear_model_cache()
    load_model(spec.model, geometry=False, side=spec.side)  # warm the cache with another load's options
    cached = compute_stages(spec, config).stages
    cached_again = compute_stages(spec, config).stages  # model from the cache
    monkeypatch.setenv("UNLOADER_MODEL_CACHE", "0")
    fresh = compute_stages(spec, config).stages
    for stages in (cached, cached_again):
        np.testing.assert_array_equal(stages["dynamics"].generalized_forces, fresh["dynamics"].generalized_forces)
        for name in ("MCF", "LCF", "r_MA", "r_LA"):
            np.testing.assert_array_equal(getattr(stages["contact"], name), getattr(fresh["contact"], name))
        assert stages["control_sweep"].smallest_t_max_nm == fresh["control_sweep"].smallest_t_max_nm
        np.testing.assert_array_equal(stages["control"].theta, fresh["control"].theta)
