"""Gait2392 (subject01 walk1 on the 23-DOF, 92-muscle model) against OpenSim 4.6's ID tool.

Reference: datasets/gait2392/subject01_walk1_id_opensim46.sto (InverseDynamicsTool, muscles
excluded, 6 Hz, 0.5-1.6 s; /work/shared/reference/opensim-4.6/gait2392/id_6hz.sto made by
that folder's make_reference.py). Its knee is Gait2354's (one rotation, spline
translations): no Simbody Hdot term, agreement to rounding.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from pipeline.paths import shipped_file


def test_gait2392_id_matches_opensim(sto_reader):
    from pipeline.dynamics import DynamicsConfig, inverse_dynamics
    from pipeline.model import load_model
    from pipeline.opensim.external_loads import read_external_loads
    from pipeline.trial import Trial
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from test_walker_knee import read_coordinates

    d = lambda f: shipped_file("datasets", "gait2392/" + f)  # noqa: E731
    km = load_model(d("subject01_gait2392.osim"), brace=False, geometry=False)
    # read directly: the IK (0.5-4 s) outlasts the GRF (0-2.5 s), which load_trial refuses today
    time, columns, values = read_coordinates(Path(d("subject01_walk1_ik.mot")), km)
    trial = Trial(name="gait2392", time=time, coordinate_names=columns, coordinates=values,
                  external_loads=read_external_loads(d("subject01_walk1_grf.xml")), subject_mass=72.6,
                  subject_height=float("nan"))
    result = inverse_dynamics(trial, km, DynamicsConfig(start_time=0.5, end_time=1.6))
    t, names, ref = sto_reader(d("subject01_walk1_id_opensim46.sto"))
    worst = 0.0
    for j, name in enumerate(names):
        ours = np.interp(t, result.time, result.force(name))
        worst = max(worst, np.abs(ours - ref[:, j]).max() / max(np.abs(ref[:, j]).max(), 1.0))
    assert worst < 1e-5, f"{100 * worst:.2e} % of peak"
