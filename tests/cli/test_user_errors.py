"""A user's mistake is one line on stderr naming what is wrong, exit status 2, no traceback.

Each case is a mistake found by trying the commands as a user would (directories for files,
binary files, wrong types, unsupported options). Expected: exit 2, a one-line message
containing the given fragment, and no results file written.
"""

from __future__ import annotations

import shutil

import pytest

from pipeline.cli import main
from pipeline.datasets import trial_files

FILES = trial_files("subject01_walk1")


def _copy_trial(tmp_path):
    for path in FILES.osim.parent.iterdir():
        shutil.copy(path, tmp_path / path.name)
    return tmp_path


def _own(d, kinematics="subject01_walk1_ik.mot", *extra):
    return ["run", "--kinematics", str(d / kinematics), "--loads", str(d / "subject01_walk1_grf.xml"),
            "--mass", "72.6", "--height", "1.8", "-o", str(d / "out"), "--no-html", "--no-plots", *extra]


def _without_column(d, column):
    lines = (d / "subject01_walk1_ik.mot").read_text().splitlines()
    header = lines.index("endheader") + 1
    names = lines[header].split("\t")
    keep = [i for i, n in enumerate(names) if n.strip() != column]
    rows = ["\t".join(line.split("\t")[i] for i in keep) for line in lines[header:]]
    text = "\n".join(lines[:header] + rows) + "\n"
    (d / "dropped_ik.mot").write_text(text.replace(f"nColumns={len(names)}", f"nColumns={len(keep)}"))
    return "dropped_ik.mot"


def _short(d, rows):
    lines = (d / "subject01_walk1_ik.mot").read_text().splitlines()
    header = lines.index("endheader") + 1
    text = "\n".join(lines[: header + 1 + rows]).replace("nRows=73", f"nRows={rows}") + "\n"
    (d / "short_ik.mot").write_text(text)
    return "short_ik.mot"


CASES = {
    "config is a directory": (lambda d: ["config", "-c", str(d)], "is a directory"),
    "config is binary": (lambda d: (d / "c.toml").write_bytes(b"\xff\xfe\x00") and ["config", "-c", str(d / "c.toml")], "not UTF-8"),
    "nan cutoff": (lambda d: (d / "c.toml").write_text("[dynamics.filter]\ncutoff_hz = nan\n") and ["config", "-c", str(d / "c.toml")], "nan"),
    "case peaks wrong": (lambda d: (d / "c.toml").write_text('[unloading]\ncase_peaks_deg = ["a"]\n') and ["config", "-c", str(d / "c.toml")], "case_peaks_deg"),
    "negative brace mass": (lambda d: (d / "c.toml").write_text("[brace]\nupper_cuff_mass = -1.0\n") and ["config", "-c", str(d / "c.toml")], "upper_cuff_mass"),
    "manifest trial not a table": (lambda d: (d / "m.toml").write_text("trial = 3\n") and ["batch", str(d / "m.toml"), "-o", str(d / "out")], "array of tables"),
    "output is a file": (lambda d: (d / "f").write_text("") or ["run", "-o", str(d / "f")], "not a directory"),
    "fps zero": (lambda d: ["view", str(d / "none.h5"), "--html", str(d / "p.html"), "--fps", "0"], "--fps"),
    "own-trial flag alone": (lambda d: ["run", "--mass", "50", "-o", str(d / "out")], "--kinematics"),
    "knee override names no joint": (lambda d: (d / "c.toml").write_text('[model]\nknee_joint_l = "kne_l"\n') and _own(_copy_trial(d), "subject01_walk1_ik.mot", "--side", "l", "-c", str(d / "c.toml")), "knee_joint_l = 'kne_l'"),
    "braced knee not in the kinematics": (lambda d: _own(_copy_trial(d), _without_column(d, "knee_angle_r")), "knee_angle_r"),
    "a second hinge stop": (lambda d: (d / "c.toml").write_text("[control]\nhard_stop_rad = 0.1\n") and ["run", "-c", str(d / "c.toml"), "-o", str(d / "out")], "unknown parameter 'hard_stop_rad'"),
    "too little of the gait cycle": (lambda d: _own(_copy_trial(d), _short(_copy_trial(d), 19)), "covers only"),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_user_mistake_is_one_line_and_exit_2(case, tmp_path, capsys):
    argv, fragment = CASES[case]
    status = main(argv(tmp_path))
    err = capsys.readouterr().err.strip()
    assert status == 2, err
    assert fragment in err and "\n" not in err and "Traceback" not in err
    assert not list(tmp_path.glob("out/**/*.h5"))
