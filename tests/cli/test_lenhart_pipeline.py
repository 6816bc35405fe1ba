"""The whole pipeline on the second shipped trial (lenhart2015, 6-DOF knee, no JointReaction file).

This trial takes the other branches: the muscle-group axial force from the RNEA hip, knee and
ankle moments, the measured knee_add_r as the adduction angle, a correction that meets both
limits. Expected values: the pipeline's own output when the golden file was written
(reviewed against the stage tests: dynamics agrees with OpenSim 4.6 on this model's right
leg to rounding), regressed with the tolerances below.
"""

from __future__ import annotations

import numpy as np
from regression import Quantity, check_golden

from pipeline.config import default_config
from pipeline.job import compute_stages, shipped_spec


def test_lenhart2015_pipeline_regression(update_golden):
    outputs = compute_stages(shipped_spec("lenhart2015_overground17"), default_config())
    contact, unloading = outputs.stages["contact"], outputs.stages["unloading"]
    sweep = outputs.stages["control_sweep"]
    assert contact.sources["F_axial"].startswith("muscle-group estimate")
    assert unloading.adduction_source == "measured knee_add_r"
    assert unloading.chosen is not None  # this subject can be unloaded within both limits
    t = contact.time
    check_golden(
        "lenhart2015_overground17",
        "pipeline",
        {
            "F_axial": Quantity(t, contact.F_axial, atol=1.0, unit="N", time_atol=0.011),
            "MCF": Quantity(t, contact.MCF, atol=1.0, unit="N", time_atol=0.011),
            "LCF": Quantity(t, contact.LCF, atol=1.0, unit="N", time_atol=0.011),
            # δ_M and the corrected MCF sit on a plateau near the cartilage-layer limit: their peak time
            # is not a stable statistic, so it gets a loose tolerance
            "delta_M": Quantity(t, contact.delta_M, atol=1e-6, unit="m", time_atol=0.3),
            "chosen_peak_separation": Quantity(None, np.array([unloading.chosen.peak_separation]), atol=1e-4, unit="rad"),
            "chosen_MCF": Quantity(t, unloading.chosen.MCF, atol=1.0, unit="N", time_atol=0.3),
            "smallest_t_max": Quantity(None, np.array([sweep.smallest_t_max_nm]), atol=0.2, unit="N·m"),
        },
        obtained_by=(
            "pipeline.job.compute_stages on the shipped lenhart2015_overground17 (walking_values.sto, "
            "overground_17 GRF, 62 kg) with the default config: RNEA (6 Hz OpenSim filter), muscle-group "
            "F_axial (pipeline.knee_compression), RNEA net KAM, mesh arms, soft-tissue balance at lift-off, "
            "measured knee_add_r; reviewed: peak F_axial 3.68 BW (JAM COMAK 4.64 BW, r 0.95, "
            "tests/contact/test_evidence.py), peak MCF 3.18 BW, required T_max from the knee-coupled plant "
            "of issue #12"
        ),
        update=update_golden,
    )
