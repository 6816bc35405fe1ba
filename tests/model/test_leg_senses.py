"""The sense of the hip and ankle coordinates read off each model's kinematics, both legs.

OpenSim models mostly give a left-leg coordinate the right leg's anatomical sense, but JAM's
lenhart2015 and DM turn ``hip_add_l`` about +X with coefficient +1: + abducts the left hip. The
compressive-force estimate needs the anatomical moments (the iliotibial band pulls with the hip
abductors), so :func:`pipeline.knee_compression.leg_coordinate_senses` reads the sense from
forward kinematics. Checked here against the ``.osim`` files' own TransformAxis definitions,
and on the shipped trials: the iliotibial band pulls through single support on either leg.
"""

from __future__ import annotations

import dataclasses
import xml.etree.ElementTree as ET
from functools import lru_cache

import numpy as np
import pytest

from pipeline.config import default_config
from pipeline.datasets import trial_files
from pipeline.dynamics import inverse_dynamics
from pipeline.gait_events import vertical_grf
from pipeline.job import _load_trial, config_for, load_checked_model, shipped_spec
from pipeline.knee_compression import compression_from_dynamics, leg_coordinate_senses, leg_moment_columns

TRIALS = ["gait2392_walk1", "grand_challenge_dm", "lenhart2015_overground17", "rajagopal_walk", "walk_armless"]


@lru_cache(maxsize=None)
def _run(trial: str, side: str):
    spec = dataclasses.replace(shipped_spec(trial), side=side)
    config = config_for(spec, default_config())
    kmodel = load_checked_model(spec.model, geometry=False, side=side)
    data = _load_trial(spec, config, kmodel)
    return spec, kmodel, data, inverse_dynamics(data, kmodel, config.dynamics)


def _xml_adduction_sense(osim, side: str) -> float:
    """+1 when + of the side's hip adduction coordinate adducts, by its TransformAxis in the .osim:
    the femur hangs along −Y, so a rotation about +X by +θ swings the knee to −Z — medial on the
    right leg, lateral on the left."""
    root = ET.parse(osim).getroot()
    for axis in root.iter("TransformAxis"):
        coordinates = (axis.findtext("coordinates") or "").split()
        if len(coordinates) == 1 and coordinates[0] in (f"hip_adduction_{side}", f"hip_add_{side}"):
            x = float((axis.findtext("axis") or "0 0 0").split()[0])
            coefficients = axis.find(".//LinearFunction/coefficients")
            slope = float(coefficients.text.split()[0]) if coefficients is not None else 1.0
            if x != 0:
                return float(np.sign(x * slope)) * (1.0 if side == "r" else -1.0)
    raise AssertionError(f"no hip adduction axis in {osim}")


@pytest.mark.parametrize("side", ["r", "l"])
@pytest.mark.parametrize("trial", TRIALS)
def test_hip_adduction_sense_is_the_osim_files(trial, side):
    spec, kmodel, _, dynamics = _run(trial, side)
    senses = leg_coordinate_senses(kmodel, side, leg_moment_columns(dynamics, side))
    assert senses["hip_add"] == _xml_adduction_sense(trial_files(trial).osim, side)
    assert senses["hip_flex"] == 1.0 and senses["ankle_dorsi"] == 1.0
    assert (senses["hip_add"] < 0) == (trial in ("grand_challenge_dm", "lenhart2015_overground17") and side == "l")


@pytest.mark.parametrize("side", ["r", "l"])
@pytest.mark.parametrize("trial", ["grand_challenge_dm", "walk_armless"])
def test_iliotibial_band_pulls_through_single_support(trial, side):
    """Single support (the other foot off the ground): the internal hip abductor moment holds the
    pelvis, so the tensor fasciae latae / iliotibial band pulls on ≥ 90 % of those frames (without
    the sense, DM's left leg had it on 6.8 %)."""
    spec, kmodel, data, dynamics = _run(trial, side)
    forces, _ = compression_from_dynamics(dynamics, side, senses=leg_coordinate_senses(kmodel, side, leg_moment_columns(dynamics, side)))
    other = "l" if side == "r" else "r"
    t = np.asarray(dynamics.time)
    braced, free = vertical_grf(data.external_loads, side), vertical_grf(data.external_loads, other)
    single = (np.interp(t, *braced) > 100.0) & (np.interp(t, *free) < 20.0)
    assert single.sum() > 10
    assert np.mean(forces.iliotibial_band[single] > 0) >= 0.9


def test_senses_found_once_per_model(monkeypatch):
    """A batch worker finds a model's senses once: the kept senses are the computed ones, a copy each
    time (a caller's change does not reach the next trial), another side or model is computed."""
    from pipeline import knee_compression

    _, kmodel, _, dynamics = _run("lenhart2015_overground17", "l")
    columns = leg_moment_columns(dynamics, "l")
    computed = knee_compression._leg_coordinate_senses(kmodel, "l", columns, 1e-3)
    first = leg_coordinate_senses(kmodel, "l", columns)
    assert first == computed and first["hip_add"] == -1.0  # JAM turns hip_add_l about +X
    first["hip_add"] = 5.0
    with monkeypatch.context() as m:
        m.setattr(knee_compression, "_leg_coordinate_senses", lambda *a: pytest.fail("computed again"))
        assert leg_coordinate_senses(kmodel, "l", columns) == computed
    calls = []
    monkeypatch.setattr(knee_compression, "_leg_coordinate_senses", lambda *a: calls.append(a[1]) or {})
    leg_coordinate_senses(kmodel, "r", leg_moment_columns(dynamics, "r"))
    assert calls == ["r"]


def test_body_poses_on_the_scratch_data_are_the_kinematics_ones():
    """The senses' forward kinematics run on the thread's scratch data: the numbers of
    pipeline.model.kinematics.body_poses, which makes a new pin.Data per call."""
    from pipeline import knee_compression
    from pipeline.model import load_model
    from pipeline.model.kinematics import body_poses

    kmodel = load_model("lenhart2015", geometry=False)
    rng = np.random.default_rng(2)
    for coords in (np.asarray(kmodel.defaults, dtype=float)[None, :],
                   kmodel.defaults[None, :] + rng.normal(0.0, 0.1, (3, len(kmodel.coordinate_names)))):
        mine, theirs = knee_compression.body_poses(kmodel, coords), body_poses(kmodel, coords)
        assert np.array_equal(mine[0], theirs[0]) and np.array_equal(mine[1], theirs[1]) and mine[2] == theirs[2]
