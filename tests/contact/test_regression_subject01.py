"""Contact-stage regression on subject01 walk1 (OpenSim JointReaction knee loads, default config)."""

from __future__ import annotations

import numpy as np
from regression import Quantity, check_golden

from pipeline.contact import G

MASS = 72.6


def test_subject01_contact_golden(s01_contact, update_golden):
    c = s01_contact
    t = c.time
    bw = MASS * G
    check_golden(
        "subject01_walk1",
        "contact",
        {
            "F_axial": Quantity(t, c.F_axial, atol=0.5, unit="N"),
            "M_add": Quantity(t, c.M_add, atol=0.05, unit="N·m"),
            "MCF": Quantity(t, c.MCF, atol=0.5, unit="N"),
            "LCF": Quantity(t, c.LCF, atol=0.5, unit="N"),
            "MCF_bw": Quantity(t, c.MCF / bw, atol=1e-3, unit="BW"),
            "LCF_bw": Quantity(t, c.LCF / bw, atol=1e-3, unit="BW"),
            "delta_M": Quantity(t, c.delta_M, atol=1e-7, unit="m"),
            "delta_L": Quantity(t, c.delta_L, atol=1e-7, unit="m"),
            "delta_H": Quantity(t, c.delta_H, atol=1e-7, unit="m"),
            "bone_contact_medial": Quantity(t, c.bone_contact_medial.astype(float), atol=0.0, unit=""),
            "bone_contact_medial_fraction": Quantity(None, np.array([c.bone_contact_medial.mean()]), atol=1e-9),
            "tissue_moment": Quantity(t, c.tissue_moment, atol=0.01, unit="N·m"),
        },
        obtained_by=(
            "pipeline.contact.contact_stage on datasets/subject01/subject01_walk1_jr_knee_in_tibia.sto "
            "(F_axial = -fy, M_add = -mx), default ContactConfig (K1 8e7, K2 1.6e9 N/m^1.5, n 1.5, "
            "h_s1 0.5 mm, 20/20 mm fixed arms, quasi-static), soft-tissue balance at lift-off; values checked "
            "by hand against the closed forms (peak MCF 3348 N = 3125 N + (71.43 − 3125·0.02)/0.04 N of "
            "lateral tissue tension)"
        ),
        update=update_golden,
    )
