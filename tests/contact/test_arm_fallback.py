"""A knee whose surfaces cannot be registered still runs, on the fixed split (``contact.arms = 'auto'``).

Gait2392's left knee with its two spline translations turned into coordinates ``knee_tx_l`` and
``knee_ty_l``, each driven by a CoordinateCouplerConstraint with the same function of the knee
angle (a layout OpenSim 4.6 loads, and some labs' models use): the MR surfaces do not sit on that
knee, and the run used to stop with "the femur surface does not straddle the knee reference point".
The arms are a refinement of the split; the loads come out as with the fixed split on the
original model. ``contact.arms = 'mesh'`` still refuses.
"""

from __future__ import annotations

import logging
import re
from pathlib import Path

import h5py
import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[2]
GAIT2392 = ROOT / "datasets" / "gait2392"
TRANSLATIONS = {"translation1": "knee_tx_l", "translation2": "knee_ty_l"}


def _coordinate(name: str, default: float) -> str:
    return (f'<Coordinate name="{name}"><default_value>{default!r}</default_value><default_speed_value>0'
            f'</default_speed_value><range>-1 1</range><clamped>false</clamped><locked>false</locked>'
            f'<prescribed_function /><motion_type>translational</motion_type></Coordinate>')


def _coupler_knee_model(out: Path) -> tuple[Path, dict]:
    """The .osim with the left knee's translations as coupled coordinates; their functions' XML."""
    from pipeline.model.coupling import function_from_xml
    import xml.etree.ElementTree as ET

    text = (GAIT2392 / "subject01_gait2392.osim").read_text()
    joint = re.search(r'<CustomJoint name="knee_l">.*?</CustomJoint>', text, re.S)
    body, functions = joint.group(0), {}
    for axis, name in TRANSLATIONS.items():
        found = re.search(rf'(<TransformAxis name="{axis}">.*?<coordinates>)knee_angle_l(</coordinates>.*?)'
                          r'(<MultiplierFunction name="function">.*?</MultiplierFunction>)', body, re.S)
        functions[name] = found.group(3).replace('<MultiplierFunction name="function">', "<MultiplierFunction>")
        body = body.replace(found.group(0), found.group(1) + name + found.group(2)
                            + '<LinearFunction name="function"><coefficients> 1 0</coefficients></LinearFunction>')
    defaults = {name: float(function_from_xml(ET.fromstring(xml)).value(0.0)) for name, xml in functions.items()}
    body = body.replace("</Coordinate>", "</Coordinate>" + "".join(_coordinate(n, d) for n, d in defaults.items()), 1)
    couplers = "".join(
        f'<CoordinateCouplerConstraint name="{name}_coupler"><isEnforced>true</isEnforced>'
        f"<coupled_coordinates_function>{xml}</coupled_coordinates_function>"
        f"<independent_coordinate_names>knee_angle_l</independent_coordinate_names>"
        f"<dependent_coordinate_name>{name}</dependent_coordinate_name><scale_factor>1</scale_factor>"
        f"</CoordinateCouplerConstraint>" for name, xml in functions.items())
    text = text[: joint.start()] + body + text[joint.end():]
    text, count = re.subn(r'(<ConstraintSet name="constraintset">\s*<objects)\s*/>', r"\1>" + couplers + "</objects>", text)
    if not count:
        text, count = re.subn(r'(<ConstraintSet name="constraintset">\s*<objects>)', r"\1" + couplers, text)
    assert count == 1
    path = out / "coupler_knee.osim"
    path.write_text(text)
    return path, functions


def _kinematics_with_translations(out: Path, functions: dict) -> Path:
    """The IK with the coupled translations written as OpenSim's IK writes them: f(knee angle)."""
    from pipeline.model.coupling import function_from_xml
    import xml.etree.ElementTree as ET

    lines = (GAIT2392 / "subject01_walk1_ik.mot").read_text().splitlines()
    end = next(i for i, line in enumerate(lines) if line.strip().lower() == "endheader")
    names = lines[end + 1].split("\t")
    rows = np.array([[float(x) for x in line.split()] for line in lines[end + 2:] if line.strip()])
    angle = np.deg2rad(rows[:, names.index("knee_angle_l")])
    added = [function_from_xml(ET.fromstring(functions[n])).value(angle) for n in TRANSLATIONS.values()]
    header = [re.sub(r"nColumns=\d+", f"nColumns={len(names) + 2}", line) for line in lines[:end + 1]]
    body = ["\t".join(f"{v:.10g}" for v in row) for row in np.column_stack([rows, *added])]
    path = out / "walk_ik.mot"
    path.write_text("\n".join(header + ["\t".join(names + list(TRANSLATIONS.values()))] + body) + "\n")
    return path


def _run(model: Path, kinematics: Path, out: Path, *extra: str) -> int:
    from pipeline.cli import main

    return main(["-q", "run", "--model", str(model), "--kinematics", str(kinematics),
                 "--loads", str(GAIT2392 / "subject01_walk1_grf.xml"), "--mass", "72.6", "--side", "l",
                 "--subject", "s", "--name", "walk", "-o", str(out), "--no-html", "--no-plots", *extra])


def _summary(out: Path) -> dict:
    with h5py.File(out / "s" / "walk.h5", "r") as f:
        return dict(f["summary"].attrs)


@pytest.fixture(scope="module")
def coupler_inputs(tmp_path_factory):
    work = tmp_path_factory.mktemp("coupler")
    model, functions = _coupler_knee_model(work)
    return model, _kinematics_with_translations(work, functions)


def test_a_knee_the_surfaces_do_not_fit_runs_on_the_fixed_split(coupler_inputs, tmp_path, caplog):
    model, kinematics = coupler_inputs
    with caplog.at_level(logging.WARNING, logger="pipeline.contact_arms"):
        assert _run(model, kinematics, tmp_path / "coupler") == 0
    assert any("knee surfaces not usable" in r.message and "fixed 40-mm split" in r.message for r in caplog.records)
    fixed = tmp_path / "fixed.toml"
    fixed.write_text('[contact]\narms = "fixed"\n')
    assert _run(GAIT2392 / "subject01_gait2392.osim", GAIT2392 / "subject01_walk1_ik.mot", tmp_path / "original",
                "--config", str(fixed)) == 0
    ours, original = _summary(tmp_path / "coupler"), _summary(tmp_path / "original")
    for key in ("peak_mcf_bw", "peak_lcf_bw", "required_torque_nm"):
        assert ours[key] == pytest.approx(original[key], rel=2e-3), key


def test_mesh_arms_asked_for_are_still_refused_on_such_a_knee(coupler_inputs, tmp_path, capsys):
    model, kinematics = coupler_inputs
    mesh = tmp_path / "mesh.toml"
    mesh.write_text('[contact]\narms = "mesh"\n')
    assert _run(model, kinematics, tmp_path / "o", "--config", str(mesh)) == 2
    assert "straddle" in capsys.readouterr().err


def test_its_report_page_is_written(coupler_inputs, tmp_path):
    """The knee surfaces that did not fit leave empty display meshes: skipped, not a TypeError in the scene's bounds."""
    from pipeline.cli import main

    model, kinematics = coupler_inputs
    code = main(["-q", "run", "--model", str(model), "--kinematics", str(kinematics),
                 "--loads", str(GAIT2392 / "subject01_walk1_grf.xml"), "--mass", "72.6", "--side", "l",
                 "--subject", "s", "--name", "walk", "-o", str(tmp_path), "--no-plots"])
    assert code == 0 and (tmp_path / "s" / "walk.html").stat().st_size > 100_000
