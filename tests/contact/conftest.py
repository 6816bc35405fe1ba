"""Fixtures of the contact tests: subject01's knee joint reaction and its contact stage."""

from __future__ import annotations

import sys
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(Path(__file__).resolve().parent))  # contact_evidence, the shared evidence table
JR_FILE = REPO / "datasets" / "subject01" / "subject01_walk1_jr_knee_in_tibia.sto"
SUBJECT01_MASS = 72.6  # kg, OpenSim example subject01
RIGHT_HEEL_STRIKES = (0.6167, 1.8517)  # s, right vertical GRF > 20 N in subject01_walk1_grf.mot


def _minimal_sto(path: Path):
    """A Table-like view of an OpenSim .sto (inDegrees=no); used only until the ingest reader exists."""
    lines = path.read_text().splitlines()
    end = next(i for i, line in enumerate(lines) if line.strip().lower() == "endheader")
    names = lines[end + 1].split("\t")
    values = np.array([[float(x) for x in line.split()] for line in lines[end + 2 :] if line.strip()])
    columns = names[1:]
    return SimpleNamespace(time=values[:, 0], columns=columns, column=lambda c: values[:, 1 + columns.index(c)], path=path)


def read_joint_reaction(path: Path = JR_FILE):
    """subject01's JointReaction table: the project's reader when present, else the minimal parser."""
    try:
        from pipeline.opensim.storage import read_storage

        table = read_storage(path)
        table.column("knee_r_on_tibia_r_in_tibia_r_fy")
        return table
    except Exception:  # reader not merged yet (or a different signature): fall back
        return _minimal_sto(path)


def subject01_contact():
    """The contact stage on subject01 walk1 on the JointReaction alone (its fy and mx), default arms fixed."""
    from pipeline.contact import ContactConfig, contact_stage, knee_loads_from_trial

    trial = SimpleNamespace(joint_reaction=read_joint_reaction())
    loads = knee_loads_from_trial(trial, side="r", moment_source="joint_reaction")
    return contact_stage(loads.time, loads.F_axial, loads.M_add, ContactConfig(arms="fixed"), sources=loads.sources)


@pytest.fixture(scope="session")
def s01_contact():
    return subject01_contact()
