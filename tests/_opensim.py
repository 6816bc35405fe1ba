"""The ``opensim`` package for tests that compare with OpenSim 4.6 itself.

Skipped when the package is missing, except where ``UNLOADER_REQUIRE_OPENSIM=1`` (CI sets it in
``.ci/run``): there a missing ``opensim`` fails the test, so the comparisons cannot silently stop
running. Use ``osim = require_opensim()`` at module level, or the ``osim`` fixture.
"""

from __future__ import annotations

import importlib
import os

import pytest

REQUIRE_ENV = "UNLOADER_REQUIRE_OPENSIM"


def opensim_required() -> bool:
    """Whether a missing ``opensim`` package is a failure here (``UNLOADER_REQUIRE_OPENSIM=1``)."""
    return os.environ.get(REQUIRE_ENV, "") not in ("", "0")


def require_opensim():
    """The imported ``opensim`` module; skip (or fail, when required) without it.

    Its log file is switched off: OpenSim opens ``opensim.log`` lazily in the working directory of
    its first message, which may be a shipped data folder it changed into to read an ExternalLoads
    file; a test run must not write into the package's data."""
    try:
        module = importlib.import_module("opensim")
    except ImportError as exc:
        if opensim_required():
            pytest.fail(f"{REQUIRE_ENV}=1 but the opensim package cannot be imported: {exc}", pytrace=False)
        pytest.skip("the opensim package is not installed (pip install '.[opensim]')", allow_module_level=True)
    module.Logger.removeFileSink()
    return module


def worst_error_percent(ours, reference, columns=None) -> float:
    """The worst column's RMS difference from OpenSim's ``reference`` table, in % of its peak
    (peaks under 5 N·m judged against 5); ``ours`` interpolated onto its times."""
    import numpy as np

    worst = 0.0
    for name in columns or reference.columns:
        ref = reference.column(name)
        mine = np.interp(reference.time, ours.time, ours.column(name))
        peak = max(float(np.abs(ref).max()), 5.0)
        worst = max(worst, float(np.sqrt(np.mean((mine - ref) ** 2))) / peak * 100.0)
    return worst


def inverse_dynamics_tool(osim, model, kinematics, external_loads, out_dir, name: str, *, window, cutoff_hz: float):
    """OpenSim 4.6's InverseDynamicsTool set up on a loaded ``model`` (the caller keeps it alive: the
    tool holds a bare pointer to it), muscles excluded (the rigid-body model, as the datasets' setups
    run it), ``window`` (s), ``cutoff_hz`` (−1: unfiltered), writing ``out_dir/name`` when run."""
    tool = osim.InverseDynamicsTool()
    tool.setModel(model)
    tool.setCoordinatesFileName(str(kinematics))
    tool.setExternalLoadsFileName(str(external_loads))
    tool.setStartTime(window[0])
    tool.setEndTime(window[1])
    tool.setLowpassCutoffFrequency(cutoff_hz)
    excluded = osim.ArrayStr()
    excluded.append("Muscles")
    tool.setExcludedForces(excluded)
    tool.setResultsDir(str(out_dir))
    tool.setOutputGenForceFileName(name)
    return tool


def opensim_inverse_dynamics(osim, model_file, kinematics, external_loads, out_dir, name: str, *, window, cutoff_hz: float):
    """:func:`inverse_dynamics_tool` on ``model_file``, run, its ``.sto`` read back. Run from a working
    directory of the caller's: OpenSim may write its log beside it."""
    from pathlib import Path

    from pipeline.opensim.storage import read_storage

    model = osim.Model(str(model_file))
    tool = inverse_dynamics_tool(osim, model, kinematics, external_loads, out_dir, name, window=window, cutoff_hz=cutoff_hz)
    assert tool.run()
    return read_storage(Path(out_dir) / name)


def ours_and_opensims_inverse_dynamics(osim, folder, *, window, cutoff_hz: float = 6.0):
    """(``unloader id``'s table, OpenSim 4.6's) on ``folder``'s ``model.osim``, ``walk_ik.mot`` and
    ``walk_grf.xml``, both written into ``folder`` (run from there: OpenSim may write its log beside it)."""
    from pathlib import Path

    from pipeline.inverse_dynamics_tool import run_id
    from pipeline.opensim.storage import read_storage

    folder = Path(folder)
    files = folder / "model.osim", folder / "walk_ik.mot", folder / "walk_grf.xml"
    ours = read_storage(run_id(*files, folder / "ours.sto", cutoff_hz=cutoff_hz, start=window[0], end=window[1]))
    return ours, opensim_inverse_dynamics(osim, *files, folder, "opensim.sto", window=window, cutoff_hz=cutoff_hz)
