"""Playback of a results file: the trial read from HDF5, its arrows, a page or the live viewer.

:func:`read_trial` reads what the playback shows from a results file (layout in README
"Results file layout"): time (s) and coordinates (rad, m) from ``dynamics`` (``time``,
``coordinate_names``, ``q``) when present, else ``ingest`` (``coordinates``); the model
name; the ground reactions ``ingest/external_loads/<k>`` (force N, point m, as the ExternalLoads file
expresses them: a body-expressed one is taken to ground with that body's pose at each frame);
the knee contact forces ``contact`` MCF/LCF (N, unbraced) and those of the unloading
stage's chosen correction (``unloading/chosen``, else ``unloading/medial_minimum``); and,
with a ``control`` group, the closed-loop adduction angle (rad) and the commanded brace
torque (N·m) of the controller's last simulated cycle, mapped onto the trial by gait phase.

:func:`playback_scene` turns that into a meshcat scene (:mod:`pipeline.playback.scene`):
every body's mesh, the frontal DOF of the knee following the controller (the braced
knee), and the arrows

- ``grf_<name>``: each ground reaction at its centre of pressure (1 mm per N, green);
- ``medial_before`` / ``lateral_before``: the unbraced compartment forces at the medial and
  lateral contact points (translucent, 0.1 mm per N), ``medial`` / ``lateral`` the corrected
  ones (solid);
- ``brace_torque``: the commanded brace torque as a torque vector along the knee's
  antero-posterior axis ζ at the hinge (1 cm per N·m, purple).

:func:`playback_from_results` writes it as a standalone page or serves it live
(``unloader view``).
"""

from __future__ import annotations

import logging
from pathlib import Path

import h5py
import numpy as np
import pinocchio as pin

from pipeline.errors import UnloaderError
from pipeline.playback import scene
from pipeline.playback.scene import ArrowStyle

log = logging.getLogger("unloader.playback")

GRF_COLOR, MEDIAL_COLOR, LATERAL_COLOR, TORQUE_COLOR = 0x2F9E44, 0xE8590C, 0x1C7ED6, 0xAE3EC9
BEFORE_OPACITY = 0.35  # the unbraced knee forces, drawn under the corrected ones
_COORDINATES = {"dynamics": "q", "ingest": "coordinates"}  # the coordinates' dataset in each group


def arrow_styles(names) -> dict[str, ArrowStyle]:
    """The style of each playback arrow, by its name (see the module docstring)."""
    styles = {}
    for name in names:
        if name.startswith("grf_"):
            styles[name] = ArrowStyle(GRF_COLOR, 1.0, scene.FORCE_SCALE)
        elif name in ("medial", "lateral", "medial_before", "lateral_before"):
            before = name.endswith("_before")
            styles[name] = ArrowStyle(MEDIAL_COLOR if name.startswith("medial") else LATERAL_COLOR,
                                      BEFORE_OPACITY if before else 1.0, scene.KNEE_FORCE_SCALE, 1.6 if before else 1.0)
        elif name == "brace_torque":
            styles[name] = ArrowStyle(TORQUE_COLOR, 1.0, scene.TORQUE_SCALE, 1.2)
    return styles


LEGEND = (("ground reaction (1 mm/N)", GRF_COLOR), ("medial contact, corrected / before (0.1 mm/N)", MEDIAL_COLOR),
          ("lateral contact", LATERAL_COLOR), ("brace torque, commanded (1 cm/N·m)", TORQUE_COLOR))


# --------------------------------------------------------------------------- arrows from the model


def knee_contact_arrows(brace_model, q: np.ndarray, medial: np.ndarray, lateral: np.ndarray, *, tibia=None) -> dict:
    """Medial and lateral contact-force arrows (world frame) for :func:`scene.animate`.

    ``medial``, ``lateral`` (N,) N: compartment contact forces (MCF, LCF; compressive > 0).
    Each is drawn at its contact point on the tibia (``brace_model.knee``), as the force the
    femur applies to the tibial plateau: along −η, the tibia's axial axis pointing distally.
    ``q`` (N, nq); ``tibia`` the tibia's world placements at q when already computed.
    Returns {"medial": (points, forces), "lateral": (points, forces)}.
    """
    knee = brace_model.knee
    if tibia is None:
        tibia = frame_placements(brace_model.model, q, [brace_model.body_frame(knee.tibia_body)])[0]
    rotations, origins = tibia
    distal = -(rotations @ np.asarray(knee.axes)[1])
    arrows = {}
    for name, point, force in (("medial", knee.medial_point, medial), ("lateral", knee.lateral_point, lateral)):
        force = np.asarray(force, dtype=float)
        magnitude = np.where(np.isfinite(force), np.maximum(force, 0.0), 0.0)
        arrows[name] = (rotations @ np.asarray(point, dtype=float) + origins, magnitude[:, None] * distal)
    return arrows


def brace_torque_arrow(brace_model, q: np.ndarray, torque: np.ndarray, *, tibia=None) -> tuple[np.ndarray, np.ndarray]:
    """(points, torque vectors) (N, 3) of the brace torque ``torque`` (N,) N·m about ζ, the knee's
    antero-posterior (adduction) axis, drawn at the brace hinge (else the knee reference point)."""
    knee, model = brace_model.knee, brace_model.model
    hinge = model.getFrameId("brace_hinge") if model.existFrame("brace_hinge") else None
    frames = [brace_model.body_frame(knee.tibia_body)] + ([hinge] if hinge is not None else [])
    placements = frame_placements(model, q, frames)
    rotations, origins = tibia if tibia is not None else placements[0]
    axis = rotations @ np.asarray(knee.axes)[0]
    if hinge is not None:
        points = placements[1][1]
    else:
        points = rotations @ np.asarray(knee.reference_point, dtype=float) + origins
    torque = np.where(np.isfinite(torque), torque, 0.0)
    return points, torque[:, None] * axis


def frame_placements(model: pin.Model, q: np.ndarray, frames: list[int]) -> list[tuple[np.ndarray, np.ndarray]]:
    """For each frame id: (rotations (N, 3, 3), origins (N, 3)) in world at configurations ``q``."""
    data = model.createData()
    q = np.atleast_2d(q)
    out = [(np.empty((len(q), 3, 3)), np.empty((len(q), 3))) for _ in frames]
    for k, qk in enumerate(q):
        pin.forwardKinematics(model, data, qk)
        for (rotations, origins), frame in zip(out, frames):
            placement = pin.updateFramePlacement(model, data, frame)
            rotations[k], origins[k] = placement.rotation, placement.translation
    return out


def grf_arrows(loads: list[dict], time: np.ndarray, pose_of=None) -> dict:
    """{"grf_<name>": (centre of pressure (N, 3) m, force (N, 3) N)} on ``time``, ground frame.

    A force or point the ExternalLoads file expresses in a body is taken to ground with
    ``pose_of(body)`` = (R (N, 3, 3), origin (N, 3)) at ``time``, as the dynamics stage takes it
    (OpenSim's ExternalForce); without ``pose_of`` (or for a body it does not know) such a load is
    left out. Outside its record the force is zero (no arrow).
    """
    arrows = {}
    for load in loads:
        t = load["time"]
        inside = (time >= t[0]) & (time <= t[-1])
        force = np.where(inside[:, None], scene.resample_vectors(t, np.nan_to_num(load["force"]), time), 0.0)
        point = scene.resample_vectors(t, np.nan_to_num(load["point"]), time)
        try:
            force, point = _in_ground(load, force, point, pose_of)
        except KeyError:
            log.info("external load %s is expressed in a body the playback cannot place; not drawn", load["name"])
            continue
        arrows[f"grf_{scene.node_name(load['name'])}"] = (point, force)
    return arrows


def _in_ground(load: dict, force: np.ndarray, point: np.ndarray, pose_of) -> tuple[np.ndarray, np.ndarray]:
    """``force`` and ``point`` of ``load`` in ground, by the dynamics stage's own transform
    (:func:`pipeline.dynamics.expressed_in_ground`; KeyError: a body frame and no pose for it)."""
    if (load["force_expressed_in"], load["point_expressed_in"]) == ("ground", "ground"):
        return force, point
    if pose_of is None:
        raise KeyError(load["name"])
    from types import SimpleNamespace

    from pipeline.dynamics import expressed_in_ground  # only for a body-expressed load

    frames = SimpleNamespace(force_expressed_in=load["force_expressed_in"], point_expressed_in=load["point_expressed_in"])
    force, point, _ = expressed_in_ground(frames, force, point, np.zeros_like(force), pose_of)
    return force, point


def body_pose_lookup(brace_model, q: np.ndarray):
    """``pose_of(body)`` = (R (N, 3, 3), origin (N, 3)) of an OpenSim body of ``brace_model`` at the
    configurations ``q``, computed once per body; KeyError for a name that is not a body."""
    cache: dict[str, tuple[np.ndarray, np.ndarray]] = {}

    def pose_of(body: str):
        if body not in cache:
            if body not in getattr(brace_model, "body_names", ()):
                raise KeyError(body)
            cache[body] = frame_placements(brace_model.model, q, [brace_model.body_frame(body)])[0]
        return cache[body]

    return pose_of


# --------------------------------------------------------------------------- the results file


def read_trial(path: Path, model: str | Path | None = None) -> dict:
    """Name, time, coordinates, model, ground reactions, knee forces and brace control of a
    results file (see the module docstring). A missing or malformed file raises UnloaderError."""
    try:
        h5 = h5py.File(path, "r")
    except OSError as error:
        raise UnloaderError(f"cannot read results file: {error}", file=path) from None
    with h5:
        group = next((h5[g] for g in ("dynamics", "ingest") if _has(h5, g, "time", "coordinate_names", _COORDINATES[g])), None)
        if group is None:
            raise UnloaderError("no trial to play: neither dynamics nor ingest holds time, coordinate_names and coordinates", file=path)
        stage = group.name.strip("/")
        time = np.asarray(group["time"][()], dtype=float).ravel()
        names = [n.decode() if isinstance(n, bytes) else str(n) for n in group["coordinate_names"][()]]
        coordinates = np.asarray(group[_COORDINATES[stage]][()], dtype=float)
        if len(time) < 1 or np.any(np.diff(time) <= 0):
            raise UnloaderError(f"{stage}/time is empty or not strictly increasing", file=path)
        if coordinates.shape != (len(time), len(names)):
            raise UnloaderError(f"{stage}/{_COORDINATES[stage]} is {coordinates.shape}, expected ({len(time)}, {len(names)})", file=path)
        provenance = h5["provenance"] if "provenance" in h5 else None
        name = model
        if name is None and provenance is not None:
            name = provenance.attrs.get("model")
            if name is None and "inputs" in provenance and "model" in provenance["inputs"]:
                name = provenance["inputs"]["model"].attrs.get("path")
        if name is None:
            raise UnloaderError("the results file does not name its model (provenance attribute 'model'); pass one", file=path)
        trial_name = provenance.attrs.get("trial", path.stem) if provenance is not None else path.stem
        side = str(provenance.attrs.get("side", "r")) if provenance is not None else "r"
        if side not in ("r", "l"):
            raise UnloaderError(f"provenance attribute 'side' is {side!r}, not 'r' or 'l'", file=path)
        return {
            "name": str(trial_name),
            "time": time,
            "coordinate_names": names,
            "coordinates": coordinates,
            "model": name if isinstance(name, Path) else str(name),
            "side": side,  # the braced knee: the brace and knee meshes are drawn on it
            "contact": read_contact(h5, time, path),
            "contact_before": read_contact(h5, time, path, corrected=False),
            "controlled_adduction": controlled_by_phase(h5, time, "theta"),
            "torque_command": controlled_by_phase(h5, time, "torque_command"),
            "external_loads": read_external_loads(h5),
        }


def _has(h5, group: str, *datasets: str) -> bool:
    return group in h5 and all(isinstance(h5[group].get(name), h5py.Dataset) for name in datasets)


def read_external_loads(h5) -> list[dict]:
    """``ingest/external_loads/<k>`` as dicts (name, time s, force N, point m, frames); [] if none."""
    loads = []
    group = h5.get("ingest/external_loads")
    for key in sorted(group or {}, key=lambda k: int(k) if k.isdigit() else k):
        load = group[key]
        if not (isinstance(load, h5py.Group) and all(isinstance(load.get(k), h5py.Dataset) for k in ("time", "force", "point"))):
            continue
        time = np.asarray(load["time"][()], dtype=float).ravel()
        force, point = (np.asarray(load[k][()], dtype=float) for k in ("force", "point"))
        if len(time) < 2 or force.shape != (len(time), 3) or point.shape != (len(time), 3) or np.any(np.diff(time) <= 0):
            continue
        loads.append({
            "name": str(load.attrs.get("name", key)), "time": time, "force": force, "point": point,
            "force_expressed_in": str(load.attrs.get("force_expressed_in", "ground")),
            "point_expressed_in": str(load.attrs.get("point_expressed_in", "ground")),
        })
    return loads


def read_contact(h5, time: np.ndarray, path: Path, corrected: bool = True) -> tuple[np.ndarray, np.ndarray] | None:
    """(MCF, LCF) N on the playback ``time``, or None when the file has no contact stage.

    ``corrected``: the unloading stage's chosen correction when there is one (else the
    unbraced forces); False: the unbraced forces of ``contact``.
    """
    if not _has(h5, "contact", "MCF", "LCF"):
        return None
    contact = h5["contact"]
    forces = (corrected_forces(h5) if corrected else None) or contact
    mcf, lcf = (np.asarray(forces[k][()], dtype=float).ravel() for k in ("MCF", "LCF"))
    contact_time = np.asarray(contact["time"][()], dtype=float).ravel() if "time" in contact else time
    if not (len(mcf) == len(lcf) == len(contact_time)) or len(contact_time) < 1:
        log.warning("%s: contact MCF/LCF do not match contact/time; not drawn", path)
        return None
    if len(contact_time) == len(time) and np.allclose(contact_time, time):
        return mcf, lcf
    if len(contact_time) == 1:
        return np.full(len(time), mcf[0]), np.full(len(time), lcf[0])
    outside = (time < contact_time[0]) | (time > contact_time[-1])
    return tuple(np.where(outside, 0.0, np.interp(time, contact_time, f)) for f in (mcf, lcf))


def corrected_forces(h5):
    """The unloading stage's chosen case (else its medial minimum) group, holding MCF and LCF."""
    for case in ("unloading/chosen", "unloading/medial_minimum"):
        if case in h5 and isinstance(h5[case], h5py.Group) and "MCF" in h5[case] and "LCF" in h5[case]:
            return h5[case]
    return None


def controlled_by_phase(h5, time: np.ndarray, key: str = "theta") -> np.ndarray | None:
    """``control/<key>`` of the controller's last cycle on ``time``, by gait phase (None if absent).

    The controller simulates whole gait cycles from the heel strike at
    ``ingest/events/cycle_start``; a playback frame at time t takes the value at the same
    phase ((t − cycle_start) mod period) of the last simulated cycle.
    """
    if not (_has(h5, "control", "time", key) and "ingest/events" in h5):
        return None
    control = h5["control"]
    period = float(control.attrs.get("period_s", np.nan))
    start = float(h5["ingest/events"].attrs.get("cycle_start", np.nan))
    if not (np.isfinite(period) and np.isfinite(start) and period > 0):
        return None
    t_control = np.asarray(control["time"][()], dtype=float)
    values = np.asarray(control[key][()], dtype=float)
    last_start = t_control[-1] - period
    phase = np.mod(time - start, period)
    return np.interp(last_start + phase, t_control, values)


# --------------------------------------------------------------------------- the scene of a trial


def trial_configurations(brace_model, trial: dict) -> np.ndarray:
    """(N, nq) model configurations of the trial; the frontal DOF follows the controller."""
    known = set(getattr(brace_model, "dof_names", trial["coordinate_names"]))
    dropped = [name for name in trial["coordinate_names"] if name not in known]
    if dropped:
        log.warning("coordinates not in model %s, not shown: %s", trial["model"], ", ".join(dropped))
    coordinates = {n: c for n, c in zip(trial["coordinate_names"], trial["coordinates"].T) if n in known}
    frontal = getattr(brace_model, "frontal_dof", None)
    if trial["controlled_adduction"] is not None and frontal is not None:
        coordinates[frontal] = trial["controlled_adduction"]  # the braced knee: the controller's angle
    q = brace_model.configuration(coordinates)
    return np.asarray(q[0] if isinstance(q, tuple) else q, dtype=float)


def trial_arrows(brace_model, trial: dict, q: np.ndarray, t: np.ndarray | None = None) -> dict:
    """Every arrow of the playback (module docstring) at times ``t`` (default: the trial's),
    ``q`` (len(t), nq) the configurations at those times."""
    time = trial["time"]
    t = time if t is None else t

    def at(values):  # a series on the trial's time, at t
        return np.interp(t, time, values) if len(time) > 1 else np.full(len(t), values[0])

    arrows = grf_arrows(trial["external_loads"], t, body_pose_lookup(brace_model, q))
    knee = getattr(brace_model, "knee", None)
    if knee is not None:
        tibia = frame_placements(brace_model.model, q, [brace_model.body_frame(knee.tibia_body)])[0]
        if trial["contact_before"] is not None:
            before = knee_contact_arrows(brace_model, q, *map(at, trial["contact_before"]), tibia=tibia)
            arrows.update({f"{k}_before": v for k, v in before.items()})
        if trial["contact"] is not None:
            arrows.update(knee_contact_arrows(brace_model, q, *map(at, trial["contact"]), tibia=tibia))
        if trial["torque_command"] is not None:
            arrows["brace_torque"] = brace_torque_arrow(brace_model, q, at(trial["torque_command"]), tibia=tibia)
    return arrows


def knee_view(brace_model) -> dict[str, str]:
    """The page's views: {"Whole body": the root body's node, "Knee": the tibia's} (no knee: the first only)."""
    model = brace_model.model
    moving = [g.parentJoint for g in brace_model.visual_model.geometryObjects if g.parentJoint > 0]
    views = {"Whole body": scene.body_node(model, min(moving))} if moving else {}  # the root body with a mesh
    knee = getattr(brace_model, "knee", None)
    if knee is not None and hasattr(brace_model, "body_frame"):
        views["Knee"] = scene.body_node(model, model.frames[brace_model.body_frame(knee.tibia_body)].parentJoint)
    return views


def playback_scene(h5_path: str | Path, *, model=None, brace_model=None, fps: float = 30, vis=None, **options):
    """The trial of a results file animated in ``vis`` (None: offline); (vis, trial, views).

    ``brace_model`` reuses a loaded model (else ``model``, else the file's, is loaded).
    """
    trial = read_trial(Path(h5_path), model)
    if brace_model is None:
        from pipeline.playback.display_geometry import display_model  # loaded only when needed, meshes not parsed

        brace_model = display_model(trial["model"], side=trial["side"])
    q = trial_configurations(brace_model, trial)
    # Everything at the display rate first: a long trial costs its frames at fps, not its samples.
    t = scene.frame_times(trial["time"], fps)
    q = scene.resample_configurations(brace_model.model, trial["time"], q, t)
    arrows = trial_arrows(brace_model, trial, q, t)
    options.setdefault("force_scale", scene.KNEE_FORCE_SCALE)
    options.setdefault("framing", "start")  # the page's camera follows the subject from there
    vis = scene.animate(brace_model.model, brace_model.visual_model, t, q, arrows=arrows,
                        styles=arrow_styles(arrows), fps=fps, vis=vis, **options)
    return vis, trial, knee_view(brace_model)


def playback_from_results(
    h5_path: str | Path,
    *,
    html: str | Path | None = None,
    fps: float = 30,
    model: str | Path | None = None,
    brace_model=None,
    **options,
):
    """Play a results file's trial: write a page to ``html``, or serve it live when None.

    See the module docstring for what is read and drawn. Returns (path, size) for a page,
    else (visualizer, server process) as :func:`pipeline.playback.server.serve`. A missing
    or malformed file raises UnloaderError.

    Example
    -------
    >>> # playback_from_results("results/subject01_walk1.h5", html="walk1.html")
    """
    from pipeline.playback.page import write_html

    if html is None:
        from pipeline.playback.server import serve_scene

        if brace_model is None:  # loaded first: the live page's view panel names the knee's body
            from pipeline.playback.display_geometry import display_model

            trial = read_trial(Path(h5_path), model)
            brace_model = display_model(trial["model"], side=trial["side"])
        return serve_scene(lambda vis: playback_scene(h5_path, model=model, brace_model=brace_model, fps=fps, vis=vis, **options),
                           views=knee_view(brace_model), legend=LEGEND)
    vis, trial, views = playback_scene(h5_path, model=model, brace_model=brace_model, fps=fps, **options)
    return write_html(vis, html, title=f"unloader: {trial['name']}", views=views, legend=LEGEND)
