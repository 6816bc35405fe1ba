"""The knee's OpenSim JointReaction load re-expressed on the tibia, in the tibia frame.

OpenSim's JointReaction analysis writes, per joint, the reaction force and moment on one of
the joint's bodies (``apply_on_bodies``: ``child``, the default, or ``parent``) expressed in a
frame (``express_in_frame``: ``ground``, the default, or ``child``/``parent``, meaning that
body's frame): columns ``<joint>_on_<body>_in_<frame>_fx … _mz`` (and ``_px … _pz``, the point).
The contact stage needs the load on the tibia in the tibia frame (``fy`` along the tibia's
long axis). This module turns any of OpenSim's layouts into that one:

- a force expressed in a frame F is rotated into the tibia: ``f_tibia = R_tibiaᵀ R_F f_F``
  (``R_X``: body X's orientation in ground, from the model's forward kinematics at the
  JointReaction's frames; ground: ``R = I``);
- the load on the femur is the opposite of the load on the tibia (Newton's third law): its
  force is negated. Its moment is about the femur's joint frame, a different point from the
  tibia's when the knee translates (walker knees), so a moment on the femur is not converted;
  the contact stage needs only the force unless the JointReaction moment is asked for
  (``moment_source = 'joint_reaction'``).

Pure computation on arrays; :func:`knee_reaction_in_tibia` composes it with the model.
"""

from __future__ import annotations

import logging
from dataclasses import replace

import numpy as np

from pipeline.errors import UnloaderError

log = logging.getLogger(__name__)

AXES = ("x", "y", "z")
BROKEN_VALUE = 1e100  # |value| above it is no load: OpenSim writes ~1e304 (and nan) where an analysis failed


def finite_knee_rows(table, joint: str):
    """``table`` without the rows where a ``<joint>_on_…`` column is NaN, infinite or absurd
    (> :data:`BROKEN_VALUE`): the frames where the static optimisation behind the file failed.
    One warning says how many; with every row broken the knee's columns are dropped (the file is
    then set aside for this knee, as one without its columns).

    Example
    -------
    >>> from pipeline.trial import Table
    >>> t = Table(time=np.array([0.0, 0.1, 0.2]), columns=["knee_r_on_tibia_r_in_tibia_r_fy", "hip_r_on_femur_r_in_femur_r_fy"],
    ...           data=np.array([[-900.0, 1.0], [np.nan, 2.0], [-800.0, np.nan]]), in_degrees=False)
    >>> finite_knee_rows(t, "knee_r").time.tolist()  # the hip's NaN does not matter
    [0.0, 0.2]
    """
    mine = [j for j, c in enumerate(table.columns) if c.startswith(f"{joint}_on_")]
    if not mine:
        return table
    values = np.asarray(table.data[:, mine], dtype=float)
    good = np.all(np.isfinite(values) & (np.abs(values) < BROKEN_VALUE), axis=1)
    if good.all():
        return table
    if not good.any():  # the optimisation failed everywhere: the file says nothing of this knee
        log.warning("%s: no row of the %s columns is a finite number below %.0e: they are set aside",
                    getattr(table, "path", None) or "JointReaction", joint, BROKEN_VALUE)
        keep = [j for j in range(len(table.columns)) if j not in mine]
        return replace(table, columns=[table.columns[j] for j in keep], data=np.asarray(table.data)[:, keep],
                       raw_columns=[], rotational=[])
    log.warning("%s: %d of %d rows of the %s columns are not finite or beyond %.0e (frames where the static "
                "optimisation failed?): left out", getattr(table, "path", None) or "JointReaction",
                int((~good).sum()), len(good), joint, BROKEN_VALUE)
    rows = getattr(table, "row_lines", None)
    return replace(table, time=np.asarray(table.time)[good], data=np.asarray(table.data)[good],
                   row_lines=None if rows is None else np.asarray(rows)[good])


def reaction_layouts(columns, joint: str, bodies) -> list[tuple[str, str]]:
    """Every (on body, in frame) pair a JointReaction table holds for ``joint``, in file order.

    ``bodies``: the model's body names (and ``ground``); names may hold underscores, so the
    split of ``<joint>_on_<body>_in_<frame>_fx`` is the one whose both parts are names.

    Example
    -------
    >>> reaction_layouts(["time", "knee_r_on_tibia_r_in_ground_fx"], "knee_r", ["femur_r", "tibia_r"])
    [('tibia_r', 'ground')]
    """
    names = set(bodies) | {"ground"}
    prefix = f"{joint}_on_"
    found = []
    for column in columns:
        if not (column.startswith(prefix) and column.endswith("_fx")):
            continue
        middle = column[len(prefix):-len("_fx")]
        for cut in range(len(middle)):
            if middle.startswith("_in_", cut) and middle[:cut] in names and middle[cut + 4:] in names:
                pair = (middle[:cut], middle[cut + 4:])
                if pair not in found:
                    found.append(pair)
                break
    return found


def preferred_layout(layouts, tibia: str, femur: str) -> tuple[str, str] | None:
    """The layout to convert from: on the tibia before on the femur (its moment is about the
    tibia's joint frame), in the tibia before ground before the femur before any other body
    (OpenSim's ``express_in_frame`` takes any body: the pelvis, a foot); None without either body.
    Any frame of the model is re-expressed exactly; the tibia first only keeps the moment.

    Example
    -------
    >>> preferred_layout([("tibia_l", "pelvis"), ("femur_l", "ground")], "tibia_l", "femur_l")
    ('tibia_l', 'pelvis')
    """
    order = [(tibia, tibia), (tibia, "ground"), (tibia, femur), *[pair for pair in layouts if pair[0] == tibia],
             (femur, femur), (femur, "ground"), (femur, tibia), *[pair for pair in layouts if pair[0] == femur]]
    return next((pair for pair in order if pair in layouts), None)


def rotate_into_tibia(vectors, R_ground_tibia, R_ground_frame=None) -> np.ndarray:
    """Vectors (N, 3) expressed in a frame F (orientation ``R_ground_frame`` (N, 3, 3) in
    ground; None: F is ground) re-expressed in the tibia frame (``R_ground_tibia`` (N, 3, 3)).

    Example
    -------
    >>> quarter = np.array([[[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]])  # tibia turned 90° about Z
    >>> rotate_into_tibia(np.array([[0.0, 1.0, 0.0]]), quarter).round(12).tolist()
    [[1.0, 0.0, 0.0]]
    """
    v = np.asarray(vectors, dtype=float)
    if R_ground_frame is not None:
        v = np.einsum("nij,nj->ni", np.asarray(R_ground_frame, dtype=float), v)
    return np.einsum("nji,nj->ni", np.asarray(R_ground_tibia, dtype=float), v)


def reaction_on_tibia(force, moment, *, on_femur: bool, R_ground_tibia, R_ground_frame=None):
    """The reaction force (and moment, when it acts on the tibia) on the tibia in the tibia frame.

    ``force``/``moment`` (N, 3) N, N·m as the table gives them, expressed in the frame of
    orientation ``R_ground_frame`` (None: ground). ``on_femur``: the table's load acts on the
    femur; its force is negated and its moment (about another point) returned as None.
    """
    f = rotate_into_tibia(force, R_ground_tibia, R_ground_frame)
    if on_femur:
        return -f, None
    return f, rotate_into_tibia(moment, R_ground_tibia, R_ground_frame)


def knee_reaction_in_tibia(table, kmodel, dynamics, side: str):
    """``table`` with the braced knee's ``<joint>_on_<tibia>_in_<tibia>_f*`` (and ``_m*`` when
    the load acts on the tibia) columns added from whatever layout it holds, or ``table`` as it
    is when it already has them or holds none of this knee's columns.

    The bodies' orientations come from the model's forward kinematics at the table's frames,
    the coordinates (``dynamics.q`` at ``dynamics.time``) interpolated linearly onto them;
    frames outside the trial's time are left out (the contact stage uses only the analysed
    window). OpenSim computes the reaction from its own (filtered) coordinates; a 6 Hz filter
    moves the tibia's orientation by well under a degree, so the force's axial part changes by
    < 0.01 %.
    """
    from pipeline.model.kinematics import body_poses

    knee = kmodel.knee
    joint, tibia, femur = knee.joint_name or f"knee_{side}", knee.tibia_body, knee.femur_body
    wanted = [f"{joint}_on_{tibia}_in_{tibia}_f{a}" for a in AXES]
    if table is not None:
        table = finite_knee_rows(table, joint)
    if table is None or all(c in table.columns for c in wanted):
        return table
    bodies = list(kmodel.body_names)
    layout = preferred_layout(reaction_layouts(table.columns, joint, bodies), tibia, femur)
    if layout is None:
        return table
    on_body, frame = layout
    t = np.asarray(table.time, dtype=float)
    time = np.asarray(dynamics.time, dtype=float)
    inside = (t >= time[0] - 1e-9) & (t <= time[-1] + 1e-9)
    if inside.sum() < 2:
        raise UnloaderError(
            f"the JointReaction file's {joint} columns ({on_body} in {frame}) cover {t[0]:.3g}-{t[-1]:.3g} s, outside the "
            f"kinematics' {time[0]:.3g}-{time[-1]:.3g} s: they cannot be re-expressed in the tibia frame", file=table.path,
        )
    q = np.column_stack([np.interp(t[inside], time, dynamics.q[:, j]) for j in range(dynamics.q.shape[1])])
    _, rotations, names = body_poses(kmodel, q)  # dynamics.q's columns are the model's coordinates
    R_tibia = rotations[:, names.index(tibia)]
    R_frame = None if frame == "ground" else rotations[:, names.index(frame)]
    prefix = f"{joint}_on_{on_body}_in_{frame}_"
    force = np.column_stack([table.column(prefix + "f" + a)[inside] for a in AXES])
    has_moment = all(prefix + "m" + a in table.columns for a in AXES)
    moment = np.column_stack([table.column(prefix + "m" + a)[inside] for a in AXES]) if has_moment else np.zeros_like(force)
    f, m = reaction_on_tibia(force, moment, on_femur=on_body != tibia, R_ground_tibia=R_tibia, R_ground_frame=R_frame)
    added = {f"{joint}_on_{tibia}_in_{tibia}_f{a}": f[:, i] for i, a in enumerate(AXES)}
    if m is not None and has_moment:
        added.update({f"{joint}_on_{tibia}_in_{tibia}_m{a}": m[:, i] for i, a in enumerate(AXES)})
    log.info("%s: %s's reaction on %s in %s re-expressed on %s in the %s frame (model kinematics)",
             table.path or "JointReaction table", joint, on_body, frame, tibia, tibia)
    data = np.column_stack([table.data[inside]] + [added[c][:, None] for c in added])
    return replace(table, time=t[inside], data=data, columns=list(table.columns) + list(added),
                   raw_columns=list(table.raw_columns or table.columns) + list(added),
                   rotational=list(table.rotational or [False] * len(table.columns)) + [False] * len(added),
                   row_lines=None if table.row_lines is None else np.asarray(table.row_lines)[inside])

