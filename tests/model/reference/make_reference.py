"""Make the OpenSim 4.6 reference data the model tests compare with.

Run from the repository root with the PyPI package ``opensim==4.6`` installed::

    python tests/model/reference/make_reference.py

    python tests/model/reference/make_reference.py gait2392 rajagopal_walk   # some models

Models: subject01 (Gait2354), lenhart2015, gait2392, rajagopal_walk and walk_armless (walker
knees; rajagopal_walk at every 10th frame). For each model and IK trial it writes ``<model>_body_origins.npz`` holding

- ``time`` (N,), ``coordinate_names`` (n,), ``coordinates`` (N, n): every OpenSim
  coordinate in the model's CoordinateSet order, in rad / m (the .mot's degrees converted
  with each coordinate's motion type; coordinates missing from the .mot keep their
  default value), exactly what OpenSim was given;
- ``motion_types`` (n,): ``Coordinate.getMotionType()`` (1 rotational, 2 translational,
  3 coupled); OpenSim converts only motion type 1 between degrees and radians;
- ``body_names`` (B,), ``origins`` (N, B, 3): each body's origin in ground, m
  (``Body.getPositionInGround``); ``rotations`` (N, B, 3, 3): ``getRotationInGround``.

``<model>_inverse_dynamics.npz`` with ``coordinates``, ``speeds``, ``accels`` (5 random
states, rad / m and their rates) and ``tau``: OpenSim's ``InverseDynamicsSolver`` generalized
forces (N·m / N) of a copy of the model without forces (no muscles, no external loads),
gravity as in the .osim; and ``simmspline.npz`` with the subject01 knee_r translation functions (the
MultiplierFunction(SimmSpline) of knee_angle_r) evaluated by OpenSim at a grid that
extends beyond the knots: ``x``, and for ``translation1``/``translation2`` the value and
the 1st and 2nd derivatives (``Function.calcValue`` / ``calcDerivative``).

lenhart2015 uses OpenSim-JAM force components that stock OpenSim cannot load; the bodies
and joints are standard, so the script loads a copy of the XML whose ForceSet is emptied
and whose JAM contact meshes are removed (kinematics do not depend on forces).
Coordinates are set with ``setValue(state, value, enforceConstraints=False)`` (neither
model has kinematic constraints) and the state is realised to Position.
"""

from __future__ import annotations

import sys
import tempfile
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import opensim as osim

osim.Logger.removeFileSink()  # no opensim.log beside the files OpenSim reads (it changes into their folders)

ROOT = Path(__file__).resolve().parents[3]
HERE = Path(__file__).resolve().parent

TRIALS = {
    "subject01": (ROOT / "datasets/subject01/subject01_simbody.osim",
                  ROOT / "datasets/subject01/subject01_walk1_ik.mot"),
    "lenhart2015": (ROOT / "datasets/lenhart2015/lenhart2015.osim",
                    ROOT / "datasets/lenhart2015/overground_17_ik.mot"),
    "gait2392": (ROOT / "datasets/gait2392/subject01_gait2392.osim",
                 ROOT / "datasets/gait2392/subject01_walk1_ik.mot"),
    "rajagopal_walk": (ROOT / "datasets/rajagopal_walk/subject_walk_scaled.osim",
                       ROOT / "datasets/rajagopal_walk/coordinates.sto"),
    "walk_armless": (ROOT / "datasets/walk_armless/subject_walk_armless_18musc.osim",
                     ROOT / "datasets/walk_armless/subject_walk_armless_coordinates.mot"),
}
STRIDE = {"rajagopal_walk": 10}  # every 10th of its 1,350 frames keeps the file small


def strip_jam(osim_path: Path, out_path: Path) -> None:
    """Write a copy of the model without forces and JAM-only components."""
    tree = ET.parse(osim_path)
    model = tree.getroot().find("Model")
    for forceset in model.iter("ForceSet"):
        objects = forceset.find("objects")
        if objects is not None:
            for child in list(objects):
                objects.remove(child)
    for parent in list(model.iter()):
        for child in list(parent):
            if child.tag.startswith("Smith2018") or child.tag.startswith("Blankevoort"):
                parent.remove(child)
    tree.write(out_path)


def read_mot(path: Path):
    lines = Path(path).read_text().splitlines()
    end = next(i for i, line in enumerate(lines) if line.strip().lower() == "endheader")
    in_degrees = any(line.strip().lower() == "indegrees=yes" for line in lines[:end])
    # OpenSim 4.x tables name columns by path: /jointset/<joint>/<coordinate>/value
    names = [n.split("/")[-2] if n.startswith("/") else n for n in lines[end + 1].split()]
    data = np.loadtxt(lines[end + 2:])
    return names, data, in_degrees


def body_origins(model_path: Path, mot_path: Path, stride: int = 1):
    model = osim.Model(str(model_path))
    state = model.initSystem()
    cs = model.getCoordinateSet()
    coord_names = [cs.get(i).getName() for i in range(cs.getSize())]
    names, data, in_degrees = read_mot(mot_path)
    data = data[::stride]
    time = data[:, 0]
    coords = np.zeros((len(time), len(coord_names)))
    for j, cname in enumerate(coord_names):
        c = cs.get(j)
        if cname in names:
            col = data[:, names.index(cname)]
            rotational = c.getMotionType() == 1  # Coordinate::Rotational
            coords[:, j] = np.deg2rad(col) if (in_degrees and rotational) else col
        else:
            coords[:, j] = c.getDefaultValue()
    bodies = model.getBodySet()
    body_names = [bodies.get(i).getName() for i in range(bodies.getSize())]
    origins = np.zeros((len(time), len(body_names), 3))
    rotations = np.zeros((len(time), len(body_names), 3, 3))
    for k in range(len(time)):
        for j in range(len(coord_names)):
            cs.get(j).setValue(state, float(coords[k, j]), False)
        model.realizePosition(state)
        for b in range(len(body_names)):
            body = bodies.get(b)
            p = body.getPositionInGround(state)
            origins[k, b] = [p.get(i) for i in range(3)]
            R = body.getRotationInGround(state)
            rotations[k, b] = [[R.get(r, c) for c in range(3)] for r in range(3)]
    motion_types = np.array([cs.get(j).getMotionType() for j in range(len(coord_names))])
    return dict(time=time, coordinate_names=np.array(coord_names), coordinates=coords, motion_types=motion_types,
                body_names=np.array(body_names), origins=origins, rotations=rotations)


def simmspline_reference(model_path: Path):
    model = osim.Model(str(model_path))
    model.initSystem()
    joint = osim.CustomJoint.safeDownCast(model.getJointSet().get("knee_r"))
    st = joint.getSpatialTransform()
    x = np.concatenate([np.linspace(-2.4, 2.4, 241), [-2.0944, -1.74533, 0.197344, 2.0944]])
    out = {"x": x}
    for name, axis in (("translation1", st.get_translation1()), ("translation2", st.get_translation2())):
        f = axis.get_function()
        d1, d2 = osim.StdVectorInt(), osim.StdVectorInt()
        d1.append(0)
        d2.append(0)
        d2.append(0)
        vals = np.zeros((len(x), 3))
        for i, xi in enumerate(x):
            v = osim.Vector(1, float(xi))
            vals[i] = [f.calcValue(v), f.calcDerivative(d1, v), f.calcDerivative(d2, v)]
        out[name] = vals
    return out


def inverse_dynamics_reference(model_path: Path, n: int = 5, seed: int = 0):
    """OpenSim InverseDynamicsSolver on random states of a force-free copy of the model."""
    model = osim.Model(str(model_path))
    state = model.initSystem()
    cs = model.getCoordinateSet()
    names = [cs.get(i).getName() for i in range(cs.getSize())]
    rng = np.random.default_rng(seed)
    nc = len(names)
    coords = rng.uniform(-0.4, 0.4, (n, nc))
    speeds = rng.uniform(-2.0, 2.0, (n, nc))
    accels = rng.uniform(-10.0, 10.0, (n, nc))
    for j in range(nc):
        if cs.get(j).getMotionType() != 1:  # translations: small values around the default
            coords[:, j] = cs.get(j).getDefaultValue() + 0.01 * coords[:, j]
            speeds[:, j] *= 0.05
            accels[:, j] *= 0.05
    solver = osim.InverseDynamicsSolver(model)
    tau = np.zeros((n, nc))
    for k in range(n):
        for j in range(nc):
            cs.get(j).setValue(state, float(coords[k, j]), False)
            cs.get(j).setSpeedValue(state, float(speeds[k, j]))
        model.realizeVelocity(state)
        udot = osim.Vector(state.getNU(), 0.0)
        # u order follows the multibody tree: map each coordinate to its mobility index.
        for j in range(nc):
            udot.set(_u_index(model, state, cs.get(j)), float(accels[k, j]))
        generalized = solver.solve(state, udot)
        for j in range(nc):
            tau[k, j] = generalized.get(_u_index(model, state, cs.get(j)))
    return dict(coordinate_names=np.array(names), coordinates=coords, speeds=speeds, accels=accels, tau=tau)


def _u_index(model, state, coordinate) -> int:
    """Index of a coordinate's speed in the state's u vector (probe with a unit speed)."""
    key = coordinate.getName()
    if key not in _U_CACHE:
        saved = osim.Vector(state.getU())
        state.setU(osim.Vector(state.getNU(), 0.0))
        coordinate.setSpeedValue(state, 1.0)
        u = state.getU()
        _U_CACHE[key] = next(i for i in range(state.getNU()) if u.get(i) == 1.0)
        state.setU(saved)
    return _U_CACHE[key]


_U_CACHE: dict[str, int] = {}


def main(names: list[str]) -> None:
    if not names or "subject01" in names:
        np.savez_compressed(HERE / "simmspline.npz", **simmspline_reference(TRIALS["subject01"][0]))
    for name, (model_path, mot_path) in TRIALS.items():
        if names and name not in names:
            continue
        with tempfile.TemporaryDirectory() as tmp:
            path = model_path
            if name == "lenhart2015":
                path = Path(tmp) / "lenhart2015_nojam.osim"
                strip_jam(model_path, path)
            ref = body_origins(path, mot_path, STRIDE.get(name, 1))
            nojam = Path(tmp) / f"{name}_noforces.osim"
            strip_jam(model_path, nojam)
            _U_CACHE.clear()
            idref = inverse_dynamics_reference(nojam)
        np.savez_compressed(HERE / f"{name}_body_origins.npz", **ref)
        np.savez_compressed(HERE / f"{name}_inverse_dynamics.npz", **idref)
        print(name, ref["origins"].shape, file=sys.stderr)


if __name__ == "__main__":
    main(sys.argv[1:])  # model names (default: all)
