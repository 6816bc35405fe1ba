"""Live cross-check with OpenSim 4.6 (runs only where ``opensim`` is installed, e.g. CI).

Regenerates the walker-knee references with reference/make_reference.py into a temporary
directory and checks that the committed files are what OpenSim gives today: the tests in
test_walker_knee.py then rest on OpenSim's current output, not on a stale copy.
"""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import numpy as np
import pytest

from _opensim import require_opensim  # noqa: E402

require_opensim()  # a failure in CI (UNLOADER_REQUIRE_OPENSIM=1), a skip elsewhere

REFERENCE = Path(__file__).resolve().parent / "reference"


@pytest.fixture(scope="module")
def fresh(tmp_path_factory):
    spec = importlib.util.spec_from_file_location("make_reference", REFERENCE / "make_reference.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules["make_reference_walker"] = module
    spec.loader.exec_module(module)
    out = tmp_path_factory.mktemp("walker")
    module.osim.Logger.setLevelString("error")
    module.walker_knee_finite_differences(out)
    module.walker_knee_inverse_dynamics(str(tmp_path_factory.mktemp("tmp")), out)
    return out


@pytest.mark.parametrize("family", ["rajagopal_walk", "walk_armless"])
def test_committed_finite_difference_reference_is_opensims(fresh, family):
    with np.load(fresh / f"{family}_fd_kinematics.npz") as new, np.load(REFERENCE / f"{family}_fd_kinematics.npz") as old:
        for key in ("q", "u", "udot", "omega_minus", "omega_plus", "alpha", "a"):
            np.testing.assert_allclose(new[key], old[key], rtol=1e-12, atol=1e-12, err_msg=key)


@pytest.mark.parametrize("family", ["rajagopal_walk", "walk_armless"])
def test_committed_id_reference_is_opensims(fresh, family, sto_reader):
    t_new, names_new, new = sto_reader(fresh / f"{family}_id46_6hz.sto")
    t_old, names_old, old = sto_reader(REFERENCE / f"{family}_id46_6hz.sto")
    assert names_new == names_old
    np.testing.assert_allclose(new, old, atol=1e-7)
    np.testing.assert_allclose(t_new, t_old, atol=1e-9)
