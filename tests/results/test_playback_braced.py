"""Playback of the braced knee: the frontal DOF follows the controller's last cycle by gait phase.

Expected values are closed form: a controlled angle that is a known function of the phase
must come back at the trial's times shifted by the cycle start.
"""

import h5py
import numpy as np

from pipeline.viewer import _controlled_adduction, _corrected_forces  # the compatibility names


def test_controlled_angle_is_mapped_by_gait_phase(tmp_path):
    period, start = 1.2, 0.6
    t_control = np.linspace(0.0, 3 * period, 3601)
    theta = np.sin(2 * np.pi * t_control / period) * 0.03  # periodic: same in every cycle
    path = tmp_path / "r.h5"
    with h5py.File(path, "w") as h5:
        control = h5.create_group("control")
        control["time"], control["theta"] = t_control, theta
        control.attrs["period_s"] = period
        h5.create_group("ingest/events").attrs["cycle_start"] = start
    trial_time = np.linspace(0.4, 1.6, 13)
    with h5py.File(path) as h5:
        mapped = _controlled_adduction(h5, trial_time)
    expected = np.sin(2 * np.pi * (trial_time - start) / period) * 0.03
    np.testing.assert_allclose(mapped, expected, atol=2e-4)


def test_corrected_forces_prefer_the_chosen_case(tmp_path):
    path = tmp_path / "r.h5"
    with h5py.File(path, "w") as h5:
        for case, value in (("unloading/chosen", 1.0), ("unloading/medial_minimum", 2.0)):
            group = h5.create_group(case)
            group["MCF"], group["LCF"] = np.full(3, value), np.full(3, value)
    with h5py.File(path) as h5:
        assert _corrected_forces(h5)["MCF"][0] == 1.0
    with h5py.File(path, "a") as h5:
        del h5["unloading/chosen"]
    with h5py.File(path) as h5:
        assert _corrected_forces(h5)["MCF"][0] == 2.0


def test_playback_of_a_left_braced_trial_draws_the_brace_on_the_left_knee(tmp_path):
    """The results file's braced side (provenance ``side``) decides which knee the brace is drawn on."""
    from pipeline.model import load_model
    from pipeline.playback.results import playback_scene

    right = load_model("subject01", brace=True, geometry=True, side="r")
    names = list(right.coordinate_names)
    time = np.linspace(0.0, 1.0, 6)
    path = tmp_path / "left.h5"
    strings = h5py.string_dtype()
    with h5py.File(path, "w") as h5:
        provenance = h5.create_group("provenance")
        provenance.attrs.update(trial="s/left", model="subject01", side="l")
        ingest = h5.create_group("ingest")
        ingest["time"], ingest["coordinates"] = time, np.zeros((6, len(names)))
        ingest.create_dataset("coordinate_names", data=np.array(names, dtype=object), dtype=strings)
    _, trial, views = playback_scene(path, fps=5)
    assert trial["side"] == "l"
    braced = load_model("subject01", brace=True, geometry=True, side="l")
    cuffs = {g.name: braced.model.names[g.parentJoint] for g in braced.visual_model.geometryObjects if g.name.startswith("brace_")}
    assert cuffs and all(joint.endswith("_l") for joint in cuffs.values()), cuffs
    assert views["Knee"] == views_of(braced)["Knee"] != views_of(right)["Knee"]  # the camera's knee view: the left tibia
    with h5py.File(path, "a") as h5:
        h5["provenance"].attrs["side"] = "x"
    import pytest

    from pipeline.errors import UnloaderError

    with pytest.raises(UnloaderError, match="'side'"):
        playback_scene(path, fps=5)


def views_of(brace_model):
    from pipeline.playback.results import knee_view

    return knee_view(brace_model)
