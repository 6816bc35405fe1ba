"""The compressive-force estimate's hip and ankle moments with coupled coordinates as constrained.

The shipped ``rajagopal_walk`` kinematics (opensim-core's example3DWalking) carry the patella's
``knee_angle_{r,l}_beta`` in degrees in a radians file (21.7 where the knee is 0.378 rad), while
the model's enforced CoordinateCouplerConstraint says beta = knee angle. OpenSim's ID (and the
dynamics stage, which matches it, tests/dynamics/test_walker_knee.py) takes the file as written:
the hip flexion moment then swings ±3.8 N·m/kg within 5 ms. Evidence, none of it produced by the
correction under test:

- the correction equals the dynamics stage run on a copy of the file with beta = knee angle
  (another path: ingest, filter and RNEA of the whole trial with its GRF);
- the corrected hip moments lie in the normative walking range (Winter 2009: hip extensor
  ≈ 0.5-1.0 N·m/kg in loading response, flexor ≈ 0.6-0.9 N·m/kg in pre-swing); the file's do not;
- a file that obeys its constraints (walk_armless) is left exactly as it is.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
import pytest

from pipeline.config import default_config
from pipeline.job import _load_trial, config_for, shipped_spec
from pipeline.knee_compression import coupler_constraints, leg_moments, with_consistent_couplers
from pipeline.model import load_model
from pipeline.paths import data_dir

WINTER_HIP_MAX_NM_PER_KG = 1.3  # |hip flexion moment| in level walking, with margin (Winter 2009 Table A.5: < 1.0)


@lru_cache(maxsize=None)
def _dynamics(trial: str, kinematics: str | None = None):
    import dataclasses

    from pipeline.dynamics import inverse_dynamics

    spec = shipped_spec(trial)
    spec = dataclasses.replace(spec, joint_reaction=None, muscle_forces=None, inverse_dynamics=None)
    if kinematics:
        spec = dataclasses.replace(spec, kinematics=kinematics)
    config = config_for(spec, default_config())
    kmodel = load_model(spec.model, geometry=False, side=spec.side)
    return spec, kmodel, inverse_dynamics(_load_trial(spec, config, kmodel), kmodel, config.dynamics)


def _beta_as_constrained(src, dst):
    lines = src.read_text().splitlines()
    end = next(i for i, line in enumerate(lines) if line.strip().lower() == "endheader")
    labels = lines[end + 1].split("\t")
    pairs = [(labels.index(f"/jointset/patellofemoral_{s}/knee_angle_{s}_beta/value"),
              labels.index(f"/jointset/walker_knee_{s}/knee_angle_{s}/value")) for s in "rl"]
    rows = []
    for line in lines[end + 2:]:
        values = line.split("\t")
        for beta, knee in pairs:
            values[beta] = values[knee]
        rows.append("\t".join(values))
    dst.write_text("\n".join(lines[: end + 2] + rows) + "\n")
    return dst


def test_rajagopal_couples_the_patella_to_the_knee():
    couplers = {c.dependent: c for c in coupler_constraints(data_dir("datasets") / "rajagopal_walk/subject_walk_scaled.osim")}
    assert set(couplers) == {"knee_angle_r_beta", "knee_angle_l_beta"}
    assert couplers["knee_angle_r_beta"].independent == "knee_angle_r"
    assert float(couplers["knee_angle_r_beta"].function.value(0.3)) == pytest.approx(0.3)


@pytest.fixture(scope="module")
def rajagopal(tmp_path_factory):
    spec, kmodel, dyn = _dynamics("rajagopal_walk")
    fixed = _beta_as_constrained(spec.kinematics, tmp_path_factory.mktemp("beta") / "coordinates.sto")
    _, _, reference = _dynamics("rajagopal_walk", str(fixed))
    corrected, violations = with_consistent_couplers(dyn, kmodel, coupler_constraints(spec.model))
    return spec, dyn, corrected, violations, reference


@pytest.mark.parametrize("side", ["r", "l"])
def test_correction_equals_the_dynamics_of_the_constrained_file(rajagopal, side):
    spec, dyn, corrected, violations, reference = rajagopal
    assert violations[f"knee_angle_{side}_beta"] > 10  # rad: degrees in a radians file
    for column in (f"hip_flexion_{side}_moment", f"ankle_angle_{side}_moment", f"knee_angle_{side}_moment"):
        ref = reference.force(column)
        assert np.abs(corrected.force(column) - ref).max() < 0.01 * np.abs(ref).max(), column


@pytest.mark.parametrize("side", ["r", "l"])
def test_corrected_hip_moment_is_that_of_walking(rajagopal, side):
    spec, dyn, corrected, _, _ = rajagopal
    raw, fixed = leg_moments(dyn, side)["hip_flex"], leg_moments(corrected, side)["hip_flex"]
    assert np.abs(raw).max() / spec.mass > 2.5  # the file as written: implausible
    assert np.abs(fixed).max() / spec.mass < WINTER_HIP_MAX_NM_PER_KG
    assert fixed.max() / spec.mass > 0.4 and -fixed.min() / spec.mass > 0.4  # both a flexor and an extensor phase


def test_a_file_that_obeys_its_constraints_is_untouched():
    spec, kmodel, dyn = _dynamics("walk_armless")
    couplers = coupler_constraints(spec.model)
    assert couplers  # the armless subject has the patella coupler too
    corrected, violations = with_consistent_couplers(dyn, kmodel, couplers)
    assert corrected is dyn and violations == {}


def test_models_without_couplers():
    assert coupler_constraints(data_dir("datasets") / "subject01/subject01_simbody.osim") == []
    assert coupler_constraints("model.urdf") == []


def test_couplers_parsed_once_per_model_file_version(tmp_path, monkeypatch):
    """A batch worker parses a model's couplers once; a rewritten file (new size and times) is read again,
    and a file changed within the last SETTLED_S is not remembered (its times may not show the next rewrite)."""
    import shutil

    from pipeline import knee_compression

    model = tmp_path / "model.osim"
    shutil.copy(data_dir("datasets") / "rajagopal_walk/subject_walk_scaled.osim", model)
    monkeypatch.setattr(knee_compression, "SETTLED_S", 0.0)  # the copy counts as settled
    first = coupler_constraints(model)
    assert len(first) >= 1
    with monkeypatch.context() as m:
        m.setattr(knee_compression, "_read_couplers", lambda path: pytest.fail("parsed again"))
        assert coupler_constraints(model) == first
    text = model.read_text()
    model.write_text(text.replace("<CoordinateCouplerConstraint", "<CoordinateCouplerConstraintX", 1)
                     .replace("</CoordinateCouplerConstraint>", "</CoordinateCouplerConstraintX>", 1))
    assert len(coupler_constraints(model)) == len(first) - 1  # rewritten: read again
    monkeypatch.setattr(knee_compression, "SETTLED_S", 2.0)
    model.write_text(text)
    assert coupler_constraints(model) == first
    with monkeypatch.context() as m:
        calls = []
        m.setattr(knee_compression, "_read_couplers", lambda path: calls.append(path) or [])
        coupler_constraints(model)
    assert calls  # read again: the file changed less than 2 s ago, so it was not remembered


def _full_parse_couplers(path, monkeypatch):
    from pipeline import knee_compression

    with monkeypatch.context() as m:
        m.setattr(knee_compression, "_coupler_elements", lambda data: None)  # the whole file through ElementTree
        return knee_compression._read_couplers(path)


def test_couplers_found_by_their_tags_equal_the_whole_files_parse(tmp_path, monkeypatch):
    """The couplers read from the constraint elements alone (comments taken out) are those of parsing the
    whole .osim, on every shipped OpenSim model; a commented-out, a disabled and a self-closing coupler,
    and a file the fast path leaves to the full parser (CDATA), give the same as the full parse too."""
    import re

    from pipeline import knee_compression

    models = sorted(data_dir("datasets").rglob("*.osim"))
    assert len(models) >= 5
    found = 0
    for model in models:
        fast = knee_compression._read_couplers(model)
        assert fast == _full_parse_couplers(model, monkeypatch), model
        found += len(fast)
    assert found >= 4  # rajagopal_walk and walk_armless: both knees' patellae

    text = (data_dir("datasets") / "rajagopal_walk/subject_walk_scaled.osim").read_text()
    start = text.index("<CoordinateCouplerConstraint")
    end = text.index("</CoordinateCouplerConstraint>") + len("</CoordinateCouplerConstraint>")
    element = text[start:end]
    variants = {
        "commented": text[:start] + "<!-- " + re.sub(r"<!--.*?-->", "", element, flags=re.S) + " -->" + text[end:],
        "disabled": text[:start] + element.replace("<isEnforced>true", "<isEnforced>false") + text[end:],
        "self_closing": text[:start] + '<CoordinateCouplerConstraint name="empty"/>' + element + text[end:],
        "cdata": text.replace("<Model ", "<Model><![CDATA[ <CoordinateCouplerConstraint> ]]></Model><Model ", 1),
    }
    counts = {}
    for name, variant in variants.items():
        path = tmp_path / f"{name}.osim"
        path.write_text(variant)
        fast = knee_compression._read_couplers(path)
        assert fast == _full_parse_couplers(path, monkeypatch), name
        counts[name] = len(fast)
    assert knee_compression._coupler_elements(variants["cdata"].encode()) is None
    whole = len(knee_compression._read_couplers(data_dir("datasets") / "rajagopal_walk/subject_walk_scaled.osim"))
    assert counts["commented"] == whole - 1 and counts["self_closing"] == whole
    assert counts["disabled"] == whole - ("<isEnforced>true" in element)
