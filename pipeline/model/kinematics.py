"""Forward kinematics of OpenSim bodies over a trial.

``body_origins`` places every OpenSim body's origin in ground (= Pinocchio world, Y up, m)
for each frame of a trial; ``write_body_origins_csv`` writes them as the long table
``time,body,x,y,z`` (what ``unloader kinematics MODEL IK.mot -o bodies.csv`` produces).

Example
-------
>>> from pipeline.model.loader import load_model
>>> km = load_model("subject01", geometry=False)
>>> origins, names = body_origins(km, np.zeros((1, len(km.coordinate_names))))
>>> origins.shape, names[0]
((1, 12, 3), 'pelvis')
"""

from __future__ import annotations

import csv
import io
from pathlib import Path

import numpy as np
import pinocchio as pin

from pipeline.errors import UnloaderError
from pipeline.files import atomic_write_text


def body_poses(kmodel, coords, bodies: list[str] | None = None, data=None) -> tuple[np.ndarray, np.ndarray, list[str]]:
    """Origins (N, B, 3) m and rotations (N, B, 3, 3) of the OpenSim ``bodies`` in ground (default: every
    body, in BodySet order), and their names.

    ``coords`` as for ``KneeBraceModel.configuration`` (rad, m). ``data``: a ``pin.Data`` of the model to
    reuse (e.g. :func:`pipeline.control.plant.scratch_data`; a full-body model's takes ~7 ms to create);
    default a new one. The same numbers either way.
    """
    q, _, _ = kmodel.configuration(coords)
    names = list(kmodel.body_names) if bodies is None else list(bodies)
    frames = [kmodel.body_frame(n) for n in names]
    data = kmodel.data() if data is None else data
    origins = np.zeros((q.shape[0], len(names), 3))
    rotations = np.zeros((q.shape[0], len(names), 3, 3))
    for k in range(q.shape[0]):
        pin.framesForwardKinematics(kmodel.model, data, q[k])
        for b, fid in enumerate(frames):
            origins[k, b] = data.oMf[fid].translation
            rotations[k, b] = data.oMf[fid].rotation
    return origins, rotations, names


def body_origins(kmodel, coords) -> tuple[np.ndarray, list[str]]:
    """Every OpenSim body's origin in ground, (N, n_bodies, 3) in metres, and the body names."""
    origins, _, names = body_poses(kmodel, coords)
    return origins, names


def rotational_names(kmodel) -> list[str]:
    """Names of the model's rotational coordinates (what ``read_storage(rotational=...)`` needs)."""
    return [n for n, r in zip(kmodel.coordinate_names, kmodel.rotational) if r]


def table_coordinates(kmodel, table) -> dict[str, np.ndarray]:
    """The model's coordinates found in a storage Table, name → (N,) rad / m.

    Columns the model does not know are ignored; coordinates the table lacks are left out
    (``configuration`` then uses their defaults). The table must have been read with the
    model's rotational names so that only angles were converted from degrees.
    """
    known = set(kmodel.dof_names)
    found = {name: table.data[:, j] for j, name in enumerate(table.columns) if name in known}
    if not found:
        raise UnloaderError(f"no column of {table.path or 'the table'} is a coordinate of model {kmodel.name!r}",
                            file=table.path)
    return found


def body_origins_from_mot(kmodel, path: str | Path):
    """Read an IK ``.mot`` and place every body: (time (N,), origins (N, B, 3) m, names).

    Example
    -------
    >>> from pipeline.model.loader import load_model
    >>> from pipeline.paths import shipped_file
    >>> km = load_model("subject01", geometry=False)
    >>> t, o, names = body_origins_from_mot(km, shipped_file("datasets", "subject01/subject01_walk1_ik.mot"))
    >>> o.shape
    (73, 12, 3)
    """
    from pipeline.ingest import check_model_coordinates
    from pipeline.opensim.storage import read_storage

    table = read_storage(path, rotational=rotational_names(kmodel))
    check_model_coordinates(table, kmodel.coordinate_names)  # a misspelt column is an error, not a 0
    origins, names = body_origins(kmodel, table_coordinates(kmodel, table))
    return table.time, origins, names


def write_body_origins_csv(path: str | Path, time, names, origins) -> Path:
    """Write ``time,body,x,y,z`` rows (s, m), one per frame and body, frame-major.

    Example
    -------
    >>> import tempfile, os
    >>> p = write_body_origins_csv(os.path.join(tempfile.mkdtemp(), "b.csv"), [0.0], ["pelvis"], np.zeros((1, 1, 3)))
    >>> p.read_text().splitlines()[0]
    'time,body,x,y,z'
    """
    time = np.asarray(time, dtype=float)
    origins = np.asarray(origins, dtype=float)
    if origins.shape != (len(time), len(names), 3):
        raise UnloaderError(f"origins must be (N, B, 3) = ({len(time)}, {len(names)}, 3), got {origins.shape}")
    buffer = io.StringIO(newline="")
    writer = csv.writer(buffer)
    writer.writerow(["time", "body", "x", "y", "z"])
    for k, t in enumerate(time):
        for b, name in enumerate(names):
            writer.writerow([repr(float(t)), name, *(repr(float(v)) for v in origins[k, b])])
    return atomic_write_text(path, buffer.getvalue())


def opensim_coordinate_order(kmodel) -> list[str]:
    """The coordinates in the order OpenSim's tools write them (e.g. ID generalized forces).

    OpenSim's outputs follow Simbody's multibody tree, built level by level from ground:
    coordinates are sorted by the depth of their joint's child body (pelvis 0, hips and
    lumbar 1, knees 2, ...), keeping the CoordinateSet order within a level.

    Example
    -------
    >>> from pipeline.model.loader import load_model
    >>> opensim_coordinate_order(load_model("subject01", geometry=False))[9:12]
    ['hip_flexion_l', 'hip_adduction_l', 'hip_rotation_l']
    """
    memo = getattr(kmodel, "_memo", None)
    key = ("opensim_coordinate_order", tuple(kmodel.coordinate_names))
    if memo is not None and key in memo:  # once per load (the model's tree and sidecar do not change)
        return list(memo[key])
    order = _opensim_coordinate_order(kmodel)
    if memo is not None:
        memo[key] = tuple(order)
    return order


def _opensim_coordinate_order(kmodel) -> list[str]:
    """:func:`opensim_coordinate_order` computed."""
    model = kmodel.model
    body_links = {entry["link"] for entry in kmodel.sidecar.get("bodies", {}).values()}
    frames = list(model.frames)  # one copy: indexing model.frames copies a Frame each time
    parent = [f.parentFrame for f in frames]
    is_body = [f.name in body_links and f.type == pin.FrameType.BODY for f in frames]

    def depth(coordinate: str) -> int:
        """OpenSim bodies between ground and the coordinate's joint (welded bodies count)."""
        frame = parent[model.getFrameId(coordinate, pin.FrameType.JOINT)]
        levels = 0
        while frame > 0:
            levels += is_body[frame]
            frame = parent[frame]
        return levels

    names = list(kmodel.coordinate_names)
    position = {name: k for k, name in enumerate(names)}
    return sorted(names, key=lambda name: (depth(name), position[name]))
