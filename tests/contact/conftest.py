"""Fixtures of the contact tests: subject01's knee joint reaction and its contact stage."""

from __future__ import annotations

import sys
from pathlib import Path
from types import SimpleNamespace

import pytest

REPO = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(Path(__file__).resolve().parent))  # contact_evidence, the shared evidence table
JR_FILE = REPO / "datasets" / "subject01" / "subject01_walk1_jr_knee_in_tibia.sto"
SUBJECT01_MASS = 72.6  # kg, OpenSim example subject01
RIGHT_HEEL_STRIKES = (0.6167, 1.8517)  # s, right vertical GRF > 20 N in subject01_walk1_grf.mot


def read_joint_reaction(path: Path = JR_FILE):
    """subject01's JointReaction table (OpenSim 4.6's SO JointReaction, knee on the tibia in the tibia)."""
    from pipeline.opensim.storage import read_storage

    return read_storage(path)


def subject01_contact():
    """The contact stage on subject01 walk1 on the JointReaction alone (its fy and mx), default arms fixed."""
    from pipeline.contact import ContactConfig, contact_stage, knee_loads_from_trial

    trial = SimpleNamespace(joint_reaction=read_joint_reaction())
    loads = knee_loads_from_trial(trial, side="r", moment_source="joint_reaction")
    return contact_stage(loads.time, loads.F_axial, loads.M_add, ContactConfig(arms="fixed"), sources=loads.sources)


@pytest.fixture(scope="session")
def s01_contact():
    return subject01_contact()
