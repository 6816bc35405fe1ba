"""Which leg each body of a model belongs to, from the model's tree rather than its names alone.

An ExternalForce names the body it acts on (``calcn_l``, but also ``footL`` or ``LeftFoot`` in
a lab's own model). A body's side is the braced knee's side when it hangs below the braced
tibia (found by structure, :mod:`pipeline.model.knee`), else the side of the nearest body up the
tree (itself included) whose name ends in ``_r``/``_l``, as OpenSim's models name them.

Example
-------
>>> from pipeline.model import load_model
>>> sides = body_sides(load_model("subject01", geometry=False))
>>> sides["calcn_l"], sides["toes_r"], sides["pelvis"]
('l', 'r', None)
"""

from __future__ import annotations

import pinocchio as pin

from pipeline.gait_events import side_of_body


def body_sides(kmodel) -> dict[str, str | None]:
    """Body name → ``"r"``, ``"l"`` or None (the pelvis, the torso: no leg) for every body of ``kmodel``."""
    model = kmodel.model
    bodies = [(frame.name, frame.parentJoint) for frame in model.frames if frame.type == pin.FrameType.BODY]
    joint_side: list[str | None] = [None] * model.njoints
    tibia_joint = next((j for name, j in bodies if name == kmodel.knee.tibia_body), None)
    for j in range(1, model.njoints):  # Pinocchio orders every parent before its children
        named = {side_of_body(name) for name, joint in bodies if joint == j} - {None}
        joint_side[j] = named.pop() if len(named) == 1 else joint_side[model.parents[j]]
        if tibia_joint is not None and _below(model, j, tibia_joint):
            joint_side[j] = kmodel.knee.side
    return {name: joint_side[joint] for name, joint in bodies}


def _below(model, joint: int, ancestor: int) -> bool:
    """True when ``joint`` is ``ancestor`` or hangs below it."""
    while joint > 0:
        if joint == ancestor:
            return True
        joint = model.parents[joint]
    return False
