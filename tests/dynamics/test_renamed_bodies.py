"""Body names are the model's own: the knee and the hip found by structure, whatever they are called.

Grand Challenge DM with its right leg's bodies and knee named as OpenSim-JAM's knee models name
them (``femur_distal_r``, ``tibia_proximal_r``, ``tf_r``): the same dynamics as the original (the
red team's run stopped at "model 'DM' has no body 'femur_l'", though the knee was found).
"""

from __future__ import annotations

import numpy as np

from pipeline.dynamics import DynamicsConfig, inverse_dynamics
from pipeline.ingest import load_trial
from pipeline.model import load_model
from pipeline.paths import shipped_file

DM = shipped_file("datasets", "grand_challenge_dm/DM.osim").parent
RENAMES = (("femur_r", "femur_distal_r"), ("tibia_r", "tibia_proximal_r"), ("knee_r", "tf_r"))


def _dynamics(model_file):
    kmodel = load_model(str(model_file), geometry=False, side="r")
    trial = load_trial(DM / "DM_ngait_og1_ik.mot", DM / "DM_ngait_og1_external_loads.xml", mass=69.98, height=1.69,
                       model_coordinates=dict(zip(kmodel.coordinate_names, kmodel.rotational.tolist())))
    return kmodel, inverse_dynamics(trial, kmodel, DynamicsConfig(start_time=1.0, end_time=3.5))


def test_a_thigh_named_otherwise_gives_the_same_knee_and_hip_loads(tmp_path):
    text = (DM / "DM.osim").read_text()
    for old, new in RENAMES:
        text = text.replace(f'"{old}"', f'"{new}"').replace(f">{old}<", f">{new}<").replace(f"/{old}", f"/{new}")
    renamed = tmp_path / "DM_jam_names.osim"
    renamed.write_text(text)
    km_new, new = _dynamics(renamed)
    km_old, old = _dynamics(DM / "DM.osim")
    assert (km_new.knee.joint_name, km_new.knee.femur_body, km_new.knee.tibia_body) == ("tf_r", "femur_distal_r", "tibia_proximal_r")
    for name in ("kam", "kfm", "f_knee_tibia", "n_knee_tibia", "f_hip_femur", "n_hip_femur"):
        a, b = getattr(old, name), getattr(new, name)
        np.testing.assert_allclose(b, a, rtol=0, atol=1e-9 * np.abs(a).max(), err_msg=name)
