"""Regenerate the OpenSim 4.6 coordinate-processing references used by tests/dynamics.

    pip install opensim==4.6
    python tests/dynamics/reference/make_reference.py          # everything
    python tests/dynamics/reference/make_reference.py walker   # only the walker-knee files

Walker-knee models (OpenSim's example3DWalking ``rajagopal_walk`` and the armless 18-muscle
subject ``walk_armless``): ``<family>_id46_6hz.sto``, OpenSim 4.6's InverseDynamicsTool on
the whole trial (see :func:`walker_knee_inverse_dynamics`), and ``<family>_fd_kinematics.npz``,
OpenSim's body velocities and accelerations along a smooth motion, for the test that OpenSim's
acceleration is (or is not) the time derivative of its own velocity
(:func:`walker_knee_finite_differences`).

Writes ``coordinates_subject01_walk1.npz`` beside this script. For the 6 Hz and the
unfiltered case it follows InverseDynamicsTool::run step by step with OpenSim's own
classes: ``Storage(ik)``; with a cutoff, ``pad(size/2)`` then ``lowpassIIR(cutoff)``
(resamples when uneven, 3rd-order Butterworth forward and backward); degrees to radians
with the model's SimbodyEngine; ``GCVSplineSet(5, storage)``; values and first and second
derivatives at the storage's time stamps from ``findIndex(0.4)`` to ``findIndex(1.6)``.
Keys (``<case>`` is ``6hz`` or ``nofilter``):

- ``<case>_time`` (N,), ``<case>_q``, ``<case>_qd``, ``<case>_qdd`` (N, C) in rad, m, /s, /s²
- ``<case>_grid_time``, ``<case>_grid_values`` the whole processed storage (padded,
  resampled, filtered; rad/m), i.e. the samples the quintic spline interpolates
- ``columns`` the coordinate names (the .mot order)
- ``input_time``, ``input_values`` the IK file as read (rad, m): the filter's input

The ID generalized forces (id_6hz.sto, id_nofilter.sto) beside this script are copies of
/work/shared/reference/opensim-4.6/gait2354/ (made by that folder's make_reference.py).

It also writes ``lenhart2015_id46_6hz.sto`` and ``lenhart2015_id46_nofilter.sto``: OpenSim
4.6's InverseDynamicsTool on ``datasets/lenhart2015/lenhart2015.osim`` with every force
(muscles, ligaments, articular contact: JAM plug-in classes OpenSim 4.6 cannot load) and
contact geometry removed, i.e. the rigid-body model our Pinocchio import holds, driven like
JAM's ``inverse_dynamics_settings.xml``: ``walking_values.sto``, ``overground_17_ext_loads.xml``,
1.26-2.32 s.
"""

from pathlib import Path

import numpy as np
import opensim as osim

osim.Logger.removeFileSink()  # no opensim.log beside the files OpenSim reads (it changes into their folders)

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[2]
IK = ROOT / "datasets" / "subject01" / "subject01_walk1_ik.mot"
MODEL = ROOT / "datasets" / "subject01" / "subject01_simbody.osim"
WINDOW = (0.4, 1.6)


def storage_arrays(storage):
    """(time (N,), values (N, C), labels without time) of an OpenSim Storage."""
    n = storage.getSize()
    labels = [storage.getColumnLabels().get(i) for i in range(1, storage.getColumnLabels().getSize())]
    time = np.array([storage.getStateVector(i).getTime() for i in range(n)])
    values = np.array(
        [[storage.getStateVector(i).getData().get(j) for j in range(len(labels))] for i in range(n)]
    )
    return time, values, labels


def process(cutoff):
    model = osim.Model(str(MODEL))
    model.initSystem()
    storage = osim.Storage(str(IK))
    if cutoff >= 0:
        storage.pad(storage.getSize() // 2)
        storage.lowpassIIR(cutoff)
    if storage.isInDegrees():
        model.getSimbodyEngine().convertDegreesToRadians(storage)
    splines = osim.GCVSplineSet(5, storage)
    first, last = storage.getFirstTime(), storage.getLastTime()
    start = storage.findIndex(max(first, WINDOW[0]))
    final = storage.findIndex(min(last, WINDOW[1]))
    grid_time, grid_values, labels = storage_arrays(storage)
    time = grid_time[start : final + 1]
    out = {}
    for order, key in ((0, "q"), (1, "qd"), (2, "qdd")):
        out[key] = np.array(
            [[splines.evaluate(j, order, t) for j in range(len(labels))] for t in time]
        )
    return labels, time, out, grid_time, grid_values


LENHART = ROOT / "datasets" / "lenhart2015"


def lenhart_rigid_model(path):
    """lenhart2015.osim without forces, components and contact geometry (loadable by OpenSim 4.6)."""
    import xml.etree.ElementTree as ET

    tree = ET.parse(LENHART / "lenhart2015.osim")
    model = tree.getroot().find("Model")
    for tag in ("ForceSet/objects", "components", "ContactGeometrySet/objects"):
        holder = model.find(tag)
        if holder is not None:
            for child in list(holder):
                holder.remove(child)
    tree.write(path)


def lenhart_inverse_dynamics(tmp):
    import os
    import shutil

    rigid = os.path.join(tmp, "lenhart2015_rigid.osim")
    lenhart_rigid_model(rigid)
    cwd = os.getcwd()
    os.chdir(LENHART)  # the ExternalLoads file names its data file relative to itself
    try:
        for case, cutoff in (("6hz", 6.0), ("nofilter", -1.0)):
            tool = osim.InverseDynamicsTool()
            model = osim.Model(rigid)
            tool.setModel(model)
            tool.setCoordinatesFileName(str(LENHART / "walking_values.sto"))
            tool.setExternalLoadsFileName(str(LENHART / "overground_17_ext_loads.xml"))
            tool.setStartTime(1.26)
            tool.setEndTime(2.32)
            tool.setLowpassCutoffFrequency(cutoff)
            tool.setResultsDir(tmp)
            tool.setOutputGenForceFileName(f"id_{case}.sto")
            assert tool.run(), case
            shutil.copy(os.path.join(tmp, f"id_{case}.sto"), HERE / f"lenhart2015_id46_{case}.sto")
    finally:
        os.chdir(cwd)


WALKER_KNEE = {  # family: (model, coordinates, external loads), OpenSim's own example data
    "rajagopal_walk": ("rajagopal_walk/subject_walk_scaled.osim", "rajagopal_walk/coordinates.sto",
                       "rajagopal_walk/grf_walk.xml"),
    "walk_armless": ("walk_armless/subject_walk_armless_18musc.osim",
                     "walk_armless/subject_walk_armless_coordinates.mot",
                     "walk_armless/subject_walk_armless_external_loads.xml"),
}


def plain_column_names(src: Path, dst: Path) -> Path:
    """A copy of a coordinates table whose ``/jointset/<joint>/<coordinate>/value`` column
    labels are cut to ``<coordinate>``: OpenSim 4.6's InverseDynamicsTool matches columns by
    coordinate name and silently leaves path-labelled ones at their defaults."""
    lines = src.read_text().splitlines()
    end = next(i for i, line in enumerate(lines) if line.strip().lower() == "endheader")
    names = [n.split("/")[-2] if n.startswith("/") else n for n in lines[end + 1].split("\t")]
    header = [line for line in lines[:end] if not line.lower().startswith(("ncolumns", "nrows"))]
    dst.write_text("\n".join(header + [f"nRows={len(lines) - end - 2}", f"nColumns={len(names)}", "endheader",
                                        "\t".join(names)] + lines[end + 2:]) + "\n")
    return dst


def walker_knee_inverse_dynamics(tmp, out_dir=HERE):
    """``<family>_id46_6hz.sto``: OpenSim 4.6's InverseDynamicsTool (muscles excluded, 6 Hz,
    the whole trial) on the walker-knee examples."""
    import os
    import shutil

    datasets = ROOT / "datasets"
    for family, (model_file, coordinates, loads) in WALKER_KNEE.items():
        table = plain_column_names(datasets / coordinates, Path(tmp) / f"{family}_coordinates.mot")
        storage = osim.Storage(str(table))
        tool = osim.InverseDynamicsTool()
        model = osim.Model(str(datasets / model_file))
        tool.setModel(model)
        tool.setCoordinatesFileName(str(table))
        tool.setExternalLoadsFileName(str(datasets / loads))
        tool.setStartTime(storage.getFirstTime())
        tool.setEndTime(storage.getLastTime())
        tool.setLowpassCutoffFrequency(6.0)
        excluded = osim.ArrayStr()
        excluded.append("Muscles")
        tool.setExcludedForces(excluded)
        tool.setResultsDir(tmp)
        tool.setOutputGenForceFileName(f"{family}.sto")
        cwd = os.getcwd()
        os.chdir((datasets / loads).parent)  # the ExternalLoads file names its data file relative to itself
        try:
            assert tool.run(), family
        finally:
            os.chdir(cwd)
        shutil.copy(os.path.join(tmp, f"{family}.sto"), Path(out_dir) / f"{family}_id46_6hz.sto")
        print("wrote", Path(out_dir) / f"{family}_id46_6hz.sto")


FD_STEP = 1e-5  # s: central differences of OpenSim's velocities (truncation ~ h² · |d³ω/dt³| ≈ 1e-9)
FD_BODIES = ("tibia_r", "tibia_l", "femur_r", "pelvis")
FD_TIMES = np.linspace(0.1, 1.9, 10)


def fd_trajectory(names, defaults, seed=0):
    """A smooth motion of every coordinate: q = q₀ + A sin(ωt + φ), knees through 0.2–1.4 rad."""
    rng = np.random.default_rng(seed)
    n = len(names)
    amp, omega, phase = 0.1 * rng.uniform(0.5, 1.0, n), rng.uniform(2.0, 5.0, n), rng.uniform(0.0, 6.0, n)
    q0 = np.array(defaults, dtype=float)
    for k, name in enumerate(names):
        if name.startswith("knee_angle"):
            q0[k], amp[k] = 0.8, 0.6

    def at(t):
        s, c = np.sin(omega * t + phase), np.cos(omega * t + phase)
        return q0 + amp * s, amp * omega * c, -amp * omega**2 * s

    return at


def walker_knee_finite_differences(out_dir=HERE):
    """``<family>_fd_kinematics.npz``: is OpenSim's acceleration the derivative of its velocity?

    Along :func:`fd_trajectory`, at each of FD_TIMES: the coordinates, speeds and
    accelerations (``q``, ``u``, ``udot`` (T, n), rad / m and rates, CoordinateSet order,
    ``coordinate_names``); OpenSim's angular velocity and linear velocity of the body origins
    in ground at t − h and t + h (``omega_minus``/``omega_plus``, ``v_minus``/``v_plus``
    (T, B, 3)), and OpenSim's accelerations at t from the same state and udot
    (``SimbodyMatterSubsystem.calcBodyAccelerationFromUDot``: ``alpha``, ``a`` (T, B, 3)),
    for ``body_names`` = FD_BODIES; ``step`` = h.
    """
    datasets = ROOT / "datasets"
    for family, (model_file, _, _) in WALKER_KNEE.items():
        model = osim.Model(str(datasets / model_file))
        state = model.initSystem()
        matter = model.getMatterSubsystem()
        cs = model.getCoordinateSet()
        coords = [cs.get(i) for i in range(cs.getSize())]
        names = [c.getName() for c in coords]
        traj = fd_trajectory(names, [c.getDefaultValue() for c in coords])
        u_index = []
        for c in coords:  # u order follows the multibody tree: probe each coordinate's slot
            state.setU(osim.Vector(state.getNU(), 0.0))
            c.setSpeedValue(state, 1.0)
            u_index.append(int(np.argmax(state.getU().to_numpy())))
        bodies = [model.getBodySet().get(b) for b in FD_BODIES]

        def velocities(t):
            q, u, _ = traj(t)
            for k, c in enumerate(coords):
                c.setValue(state, float(q[k]), False)
                c.setSpeedValue(state, float(u[k]))
            model.realizeVelocity(state)
            return (np.array([b.getAngularVelocityInGround(state).to_numpy() for b in bodies]),
                    np.array([b.getLinearVelocityInGround(state).to_numpy() for b in bodies]))

        out = {key: [] for key in ("q", "u", "udot", "omega_minus", "omega_plus", "v_minus", "v_plus", "alpha", "a")}
        for t in FD_TIMES:
            for sign, tag in ((-1, "minus"), (1, "plus")):
                omega, v = velocities(t + sign * FD_STEP)
                out[f"omega_{tag}"].append(omega)
                out[f"v_{tag}"].append(v)
            q, u, udot = traj(t)
            velocities(t)
            known = osim.Vector(state.getNU(), 0.0)
            for k in range(len(coords)):
                known.set(u_index[k], float(udot[k]))
            accelerations = osim.VectorOfSpatialVec()
            matter.calcBodyAccelerationFromUDot(state, known, accelerations)
            spatial = [accelerations.get(int(b.getMobilizedBodyIndex())) for b in bodies]
            out["alpha"].append([[a.get(0).get(i) for i in range(3)] for a in spatial])
            out["a"].append([[a.get(1).get(i) for i in range(3)] for a in spatial])
            out["q"].append(q)
            out["u"].append(u)
            out["udot"].append(udot)
        arrays = {key: np.array(value) for key, value in out.items()}
        np.savez_compressed(Path(out_dir) / f"{family}_fd_kinematics.npz", coordinate_names=np.array(names),
                            body_names=np.array(FD_BODIES), times=FD_TIMES, step=FD_STEP, **arrays)
        print("wrote", Path(out_dir) / f"{family}_fd_kinematics.npz")


def main():
    osim.Logger.setLevelString("error")
    osim.Logger.removeFileSink()
    import sys
    import tempfile

    if "walker" in sys.argv[1:]:  # only the walker-knee references
        with tempfile.TemporaryDirectory() as tmp:
            walker_knee_inverse_dynamics(tmp)
        walker_knee_finite_differences()
        return
    arrays = {}
    for case, cutoff in (("6hz", 6.0), ("nofilter", -1.0)):
        labels, time, out, grid_time, grid_values = process(cutoff)
        arrays["columns"] = np.array(labels)
        arrays[f"{case}_time"] = time
        arrays[f"{case}_grid_time"] = grid_time
        arrays[f"{case}_grid_values"] = grid_values
        for key, value in out.items():
            arrays[f"{case}_{key}"] = value
    model = osim.Model(str(MODEL))
    model.initSystem()
    storage = osim.Storage(str(IK))
    model.getSimbodyEngine().convertDegreesToRadians(storage)
    arrays["input_time"], arrays["input_values"], _ = storage_arrays(storage)
    np.savez_compressed(HERE / "coordinates_subject01_walk1.npz", **arrays)
    print("wrote", HERE / "coordinates_subject01_walk1.npz")
    with tempfile.TemporaryDirectory() as tmp:
        lenhart_inverse_dynamics(tmp)
        walker_knee_inverse_dynamics(tmp)
    print("wrote", HERE / "lenhart2015_id46_6hz.sto", HERE / "lenhart2015_id46_nofilter.sto")
    walker_knee_finite_differences()


if __name__ == "__main__":
    main()
