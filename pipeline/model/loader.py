"""Load a knee-brace model: Pinocchio model + geometry + the sidecar's OpenSim semantics.

``load_model(name_or_path)`` accepts a shipped model name (``subject01``, ``lenhart2015``),
a URDF path (its ``NAME.sidecar.json`` beside it) or an ``.osim`` path (imported on the fly
into ``$TMPDIR/unloader-models/<content hash>/``). It returns a :class:`KneeBraceModel`:

====================  ==========================================================================
``name``              model name
``model``             ``pin.Model``; world = OpenSim ground (Y up); ``model.gravity`` set from
                      the .osim (``(0, −9.80665, 0)`` m/s² for both shipped models)
``data()``            a new ``pin.Data``
``visual_model``,     ``pin.GeometryModel`` (or None with ``geometry=False``); the collision model
``collision_model``   holds the MR femur/tibia articular surfaces where the model has them
``coordinate_names``  independent OpenSim coordinates, OpenSim CoordinateSet order (rad / m);
                      each is the Pinocchio joint of the same name
``added_dofs``        DOFs not in the .osim (subject01: ``knee_adduction_r``), 0 unless given
``dof_names``         ``coordinate_names + added_dofs``
``rotational``        (n_coords,) bool: OpenSim's motion type Rotational (the columns OpenSim
                      writes in degrees; spline-only "coupled" coordinates are not)
``gravity``           (3,) m/s² in ground
``configuration(coords, speeds=None, accels=None) -> (q, v, a)``  (N, nq), (N, nv), (N, nv)
``coordinate_forces(tau, q) -> (N, n_coords)``  generalized forces of the OpenSim coordinates
``body_frame(osim_body) -> frame id``;  ``body_names``
``knee``              :class:`KneeFrame`: tibia/femur bodies, reference point, axes ζ η ξ,
                      medial/lateral contact points, flexion coordinate, frontal-plane DOF
``knees``             side ('r', 'l') → :class:`KneeFrame` of every knee the model has; ``knee``
                      is ``knees[side]`` for ``load_model(..., side=...)`` (default: right)
``knee_frame_id``     Pinocchio frame at the knee reference point (axes ζ, η, ξ) on the tibia
``frontal_dof``       the knee's frontal-plane joint (``knee_adduction_r`` / ``knee_add_r``)
``default_configuration()``  q of OpenSim's default pose (use instead of ``pin.neutral``)
====================  ==========================================================================

Coupled (dependent) joints, e.g. subject01's ``knee_r_translation_x = 1.14724·SimmSpline(knee_angle_r)``:
``configuration`` fills q_i = f_i(θ), v_i = f_i′(θ) θ̇, a_i = f_i″(θ) θ̇² + f_i′(θ) θ̈, and
``coordinate_forces`` projects their generalized forces by the principle of virtual work:
τ_θ = τ_θ,own + Σ_i τ_i f_i′(θ). Then Pinocchio's RNEA gives OpenSim's ID generalized forces.

Knee frame (a frame on the tibia; :mod:`pipeline.model.knee` finds it for any model): the
knee joint is found from the model's structure (first moving joint below the hip on the way
to the foot) for either side; reference point and axes are the joint's frame in the tibia
(the tibia frame itself for Gait2354 and JAM, permuted axes for the walker knee):
ζ antero-posterior (anterior; the adduction axis), η axial (long axis, proximal),
ξ medio-lateral (to the subject's right: lateral for the right knee, medial for the left).
The medial and lateral contact points lie ±20 mm along ξ from the reference point, the lateral
one on the side's lateral side (intercondylar distance 40 mm, Lerner et al. 2015).
Frames added to the model: ``knee_reference``, ``knee_contact_medial``,
``knee_contact_lateral`` and, with a brace, ``brace_upper_cuff``, ``brace_lower_cuff``,
``brace_hinge`` (see :mod:`pipeline.model.brace`); the brace also sets the frontal DOF's
position limits to its hard stops (±4°; kinematic limits only, no effect on RNEA).

The ground–pelvis joint is six 1-DOF joints named as its coordinates, so the generalized
forces of ``pelvis_tx`` … ``pelvis_rotation`` are OpenSim's ``pelvis_tx_force`` …
``pelvis_rotation_moment`` (residual forces in ground axes, moments about the pelvis
CustomJoint's body-fixed rotation axes), not a free-flyer's spatial wrench.

Example
-------
>>> km = load_model("subject01", geometry=False)
>>> q, v, a = km.configuration(np.zeros((2, len(km.coordinate_names))))
>>> q.shape == (2, km.model.nq), km.gravity.tolist()
(True, [0.0, -9.80665, 0.0])
"""

from __future__ import annotations

import copy
import hashlib
import json
import os
import stat
import shutil
import tempfile
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pinocchio as pin

from pipeline import dynamics_kernels as kernels
from pipeline.errors import UnloaderError
from pipeline.model.brace import BraceConfig, brace_parts, brace_visuals
from pipeline.model.coupling import evaluate, function_from_dict
from pipeline.paths import data_dir

SHIPPED = ("subject01", "lenhart2015")
IMPORT_FORMAT = "unloader-import 2: sidecar joints, MR knee meshes on both knees\n"


@dataclass(frozen=True)
class KneeFrame:
    """The knee reference frame and contact points, all in the tibia body frame (m).

    ``axes`` rows are ζ (antero-posterior, adduction axis), η (axial), ξ (medio-lateral,
    +ξ to the subject's right). ``lateral_sign`` = +1 when +ξ is lateral (right knee), −1 for
    a left knee. ``joint_name`` is the OpenSim knee joint (OpenSim's JointReaction columns are
    ``<joint_name>_on_<tibia>_in_<tibia>_*``), ``side`` 'r' or 'l'. Found from the model's
    structure and its knee joint's frame: :mod:`pipeline.model.knee`.
    """

    femur_body: str
    tibia_body: str
    flexion_coordinate: str
    frontal_dof: str | None
    reference_point: np.ndarray
    axes: np.ndarray
    medial_point: np.ndarray
    lateral_point: np.ndarray
    lateral_sign: float = 1.0
    joint_name: str = ""
    side: str = "r"
    axial: np.ndarray = field(default_factory=lambda: np.array([0.0, 1.0, 0.0]))  # the axial force's direction

    @property
    def intercondylar_distance(self) -> float:
        return float(np.linalg.norm(self.lateral_point - self.medial_point))


@dataclass
class _Coupled:
    idx: int  # q index = v index (every joint is 1-DOF revolute/prismatic)
    coordinate: int  # column in coordinate_names
    function: object


@dataclass
class KneeBraceModel:
    """A Pinocchio model of an OpenSim subject with its knee frame and optional brace."""

    name: str
    model: pin.Model
    visual_model: pin.GeometryModel | None
    collision_model: pin.GeometryModel | None
    coordinate_names: list[str]
    rotational: np.ndarray
    defaults: np.ndarray
    ranges: np.ndarray
    added_dofs: list[str]
    gravity: np.ndarray
    knee: KneeFrame | None
    sidecar: dict
    urdf_path: Path
    brace: BraceConfig | None = None
    knees: dict = field(default_factory=dict)  # side -> KneeFrame of every knee the model has
    _dof_index: np.ndarray = field(default=None, repr=False)
    _coupled: list[_Coupled] = field(default_factory=list, repr=False)
    _frame_ids: dict = field(default_factory=dict, repr=False)  # body_frame's answers (frames are only ever appended)
    #: answers that depend only on what every copy of a cached load shares (its structure, sidecar and
    #: inertias as loaded): kept once for all copies (copy.copy shares the dict), e.g. OpenSim's coordinate order
    _memo: dict = field(default_factory=dict, repr=False, compare=False)

    # -- basic access -------------------------------------------------------------------
    def data(self) -> pin.Data:
        """A fresh ``pin.Data`` for :attr:`model`."""
        return self.model.createData()

    @property
    def dof_names(self) -> list[str]:
        return list(self.coordinate_names) + list(self.added_dofs)

    @property
    def body_names(self) -> list[str]:
        """OpenSim body names, in the .osim's BodySet order."""
        return list(self.sidecar["bodies"])

    def body_frame(self, osim_body: str) -> int:
        """Pinocchio frame id of an OpenSim body's frame (origin and axes as in OpenSim).

        Example
        -------
        >>> km = load_model("subject01", geometry=False)
        >>> km.model.frames[km.body_frame("tibia_r")].name
        'tibia_r'
        """
        known = self._frame_ids.get(osim_body)
        if known is not None:
            return known
        if osim_body not in self.sidecar["bodies"]:
            raise UnloaderError(f"model {self.name!r} has no body {osim_body!r} (bodies: {', '.join(self.body_names)})")
        frame = int(self.model.getFrameId(self.sidecar["bodies"][osim_body]["link"], pin.FrameType.BODY))
        self._frame_ids[osim_body] = frame
        return frame

    def joint_index(self, dof: str) -> int:
        """Index into q (= into v) of a coordinate, added DOF or coupled joint."""
        if not self.model.existJointName(dof):
            raise UnloaderError(f"model {self.name!r} has no joint {dof!r}")
        return int(self.model.idx_qs[self.model.getJointId(dof)])

    @property
    def carrier_dofs(self) -> list[str]:
        """Coordinates held by a massless leaf joint (they act only through coupled joints,
        e.g. lenhart2015's left leg). RNEA is exact; ABA/CRBA need ``model.armature`` > 0
        on these (the mass matrix is singular there), which adds armature·θ̈ to RNEA."""
        return [c["name"] for c in self.sidecar["coordinates"] if c.get("carrier") == "leaf"]

    @property
    def frontal_dof(self) -> str | None:
        """Name of the knee's frontal-plane (adduction) joint, the brace's actuated hinge."""
        return None if self.knee is None else self.knee.frontal_dof

    @property
    def knee_frame_id(self) -> int:
        if self.knee is None:
            raise UnloaderError(f"model {self.name!r} defines no knee frame")
        return self.model.getFrameId("knee_reference")

    # -- coordinates <-> Pinocchio -------------------------------------------------------
    def _columns(self, values, what: str, default_fill: np.ndarray, full: bool = True) -> np.ndarray:
        """(N, n_dofs) array from an array (coordinate or dof order) or a name → (N,) mapping;
        with ``full=False`` an (N, n_coords) array is returned as it is (the added DOFs then
        take ``default_fill``)."""
        n_c, n_d = len(self.coordinate_names), len(self.dof_names)
        if isinstance(values, Mapping):
            unknown = sorted(set(values) - set(self.dof_names))
            if unknown:
                raise UnloaderError(f"{what}: unknown coordinates {unknown} for model {self.name!r}")
            lengths = {np.size(v) for v in values.values()} or {1}
            if len(lengths) != 1:
                raise UnloaderError(f"{what}: columns of different lengths {sorted(lengths)}")
            n = lengths.pop()
            out = np.tile(default_fill, (n, 1))
            for k, name in enumerate(self.dof_names):
                if name in values:
                    out[:, k] = np.ravel(values[name])
            return out
        arr = np.atleast_2d(np.asarray(values, dtype=float))
        if arr.shape[1] == n_c and not full:
            return arr
        if arr.shape[1] == n_c:
            arr = np.hstack([arr, np.tile(default_fill[n_c:], (arr.shape[0], 1))])
        if arr.shape[1] != n_d:
            raise UnloaderError(f"{what}: expected {n_c} columns ({', '.join(self.coordinate_names)}) "
                                f"or {n_d} with the added DOFs, got {arr.shape[1]}")
        return arr

    def configuration(self, coords, speeds=None, accels=None):
        """Pinocchio (q, v, a) for N frames of OpenSim coordinates (rad, m; rad/s ...).

        ``coords``: (N, n_coords) in :attr:`coordinate_names` order, (N, n_dofs) with the
        added DOFs, or a mapping name → (N,) (missing coordinates take their OpenSim
        default value, missing added DOFs 0). ``speeds``/``accels`` likewise; None → 0.
        Coupled joints get f(θ), f′(θ)θ̇ and f″(θ)θ̇² + f′(θ)θ̈.
        Returns (N, nq), (N, nv), (N, nv).
        """
        return self.configuration_and_slopes(coords, speeds, accels)[:3]

    def configuration_and_slopes(self, coords, speeds=None, accels=None):
        """:meth:`configuration` and the coupled joints' f′(θ) (N, n_coupled): pass them to
        :meth:`coordinate_forces` so that each derivative is evaluated once."""
        defaults = np.concatenate([self.defaults, np.zeros(len(self.added_dofs))])
        zeros = np.zeros(len(self.dof_names))
        theta = self._columns(coords, "coordinates", defaults, full=False)
        n = theta.shape[0]
        q = self._in_q_order(theta)
        v, a = (np.zeros_like(q) if values is None else self._in_q_order(self._columns(values, what, zeros, full=False))
                for values, what in ((speeds, "speeds"), (accels, "accelerations")))
        if v.shape[0] != n or a.shape[0] != n:
            raise UnloaderError("coordinates, speeds and accelerations must have the same number of frames")
        slopes = np.empty((n, len(self._coupled)))
        for k, c in enumerate(self._coupled):
            col = self._dof_index[c.coordinate]
            x, xd, xdd = q[:, col], v[:, col], a[:, col]
            value, d1, d2 = evaluate(c.function, x)
            q[:, c.idx] = value
            v[:, c.idx] = d1 * xd
            a[:, c.idx] = d2 * xd**2 + d1 * xdd
            slopes[:, k] = d1
        return q, v, a, slopes

    def _in_q_order(self, values: np.ndarray) -> np.ndarray:
        """(N, nq): column dof_index[i] = values[:, i] (values (N, n_coords) or (N, n_dofs)), every other
        column 0 (the added DOFs not given: their default is 0; the coupled joints: filled after).
        One gather of the columns (a scatter into them is twice as slow)."""
        width = values.shape[1]
        sources = self.__dict__.setdefault("_q_sources", {})
        source = sources.get((width, id(self._dof_index)))
        if source is None:
            source = np.full(self.model.nq, width)  # column `width` of the extended array: zeros
            source[self._dof_index[:width]] = np.arange(width)
            sources[(width, id(self._dof_index))] = source
        gathered = kernels.take_columns(values, source)  # a long trial: compiled
        if gathered is not None:
            return gathered
        extended = np.empty((values.shape[0], width + 1))
        extended[:, :width] = values
        extended[:, width] = 0.0
        return np.take(extended, source, axis=1)  # row-major like the input (x[:, index] would be column-major)

    def coordinate_forces(self, tau, q, *, include_added: bool = False, slopes=None) -> np.ndarray:
        """Generalized forces of the OpenSim coordinates from Pinocchio's (N, nv) ``tau``.

        τ_θ = τ_own + Σ_i τ_i f_i′(θ) over the joints coupled to θ (virtual work), N·m or N.
        ``q`` (N, nq) is the configuration the forces were computed at (θ is read from it);
        ``slopes`` the f′(θ) that :meth:`configuration_and_slopes` returned for it (else
        evaluated here). With ``include_added`` the added DOFs' forces are appended (e.g. the
        knee frontal-plane moment on ``knee_adduction_r``). Returns (N, n_coords[+n_added]).
        """
        tau = np.atleast_2d(np.asarray(tau, dtype=float))
        q = np.atleast_2d(np.asarray(q, dtype=float))
        if tau.shape[1] != self.model.nv or q.shape != (tau.shape[0], self.model.nq):
            raise UnloaderError(f"tau must be (N, {self.model.nv}) and q (N, {self.model.nq}); "
                                f"got {tau.shape} and {q.shape}")
        out = kernels.take_columns(tau, self._dof_index)  # a new, row-major array (compiled on a long trial)
        if out is None:
            out = np.take(tau, self._dof_index, axis=1)
        theta = np.take(q, self._dof_index, axis=1) if slopes is None else None
        for k, c in enumerate(self._coupled):
            slope = slopes[:, k] if slopes is not None else c.function.derivative(theta[:, c.coordinate], 1)
            out[:, c.coordinate] += tau[:, c.idx] * slope
        return out if include_added else out[:, : len(self.coordinate_names)]

    def default_configuration(self) -> np.ndarray:
        """(nq,) q of the OpenSim default pose (coupled joints at f(default), added DOFs 0).

        Use this, not ``pin.neutral``: neutral puts the coupled joints at 0, not at f(θ).
        """
        return self.configuration(self.defaults[None, :])[0][0]

    def extended_configuration(self) -> np.ndarray:
        """(nq,) q of the default pose with the braced knee extended (its flexion coordinate 0): where the
        brace's inertia about the knee is taken, whatever flexion a model's default values hold."""
        values = np.array(self.defaults, dtype=float)
        knee = getattr(self, "knee", None)
        if knee is not None and knee.flexion_coordinate in self.coordinate_names:
            values[list(self.coordinate_names).index(knee.flexion_coordinate)] = 0.0
        return self.configuration(values[None, :])[0][0]


# -- loading -------------------------------------------------------------------------------
def _resolve(name_or_path) -> Path:
    """URDF path for a shipped name, a URDF path, or an .osim (imported to a temp dir)."""
    if isinstance(name_or_path, str) and name_or_path in SHIPPED:
        urdf = data_dir("models") / name_or_path / f"{name_or_path}.urdf"
        if not urdf.is_file():
            raise UnloaderError(f"shipped model {name_or_path!r} is missing its URDF", file=urdf)
        return urdf
    path = Path(name_or_path)
    if path.exists() and not path.is_file():
        from pipeline.errors import check_input_file

        check_input_file(path, "a model file")  # a FIFO, device or folder: said as such
    if not path.is_file():
        known = ", ".join(SHIPPED)
        raise UnloaderError(f"no such model file or shipped model (shipped: {known})", file=path)
    if path.suffix.lower() == ".osim":
        return _imported_osim(path)
    if path.suffix.lower() != ".urdf":
        raise UnloaderError("model must be a shipped name, a .urdf or an .osim file", file=path)
    return path


def model_cache_dir() -> Path:
    """Where imported .osim models are kept: ``$UNLOADER_CACHE_DIR``, else
    ``$XDG_CACHE_HOME/unloader/models``, else ``~/.cache/unloader/models``."""
    if os.environ.get("UNLOADER_CACHE_DIR"):
        return Path(os.environ["UNLOADER_CACHE_DIR"])
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base) / "unloader" / "models"


def _importer_digest() -> str:
    """Hash of the importer's own source: a new importer never reuses an old import."""
    here = Path(__file__).resolve().parent
    h = hashlib.sha256(IMPORT_FORMAT.encode())
    for name in ("osim.py", "urdf.py", "coupling.py", "knee.py", "meshes.py"):
        h.update((here / name).read_bytes())
    return h.hexdigest()[:8]


def _imported_osim(path: Path) -> Path:
    """URDF of an .osim, imported once per file content and importer version (cached).

    The import is written to a fresh directory and renamed into place, so a reader never
    sees half an import and concurrent batch workers importing the same file do not clash.
    When the cache directory cannot be written, the system temp directory is used.
    """
    from pipeline.model.urdf import import_osim

    digest = hashlib.sha256(path.read_bytes()).hexdigest()[:16] + "-" + _importer_digest()
    for root in (model_cache_dir(), Path(tempfile.gettempdir()) / "unloader-models"):
        target = root / digest
        record = target / "import.json"
        if record.is_file():
            urdf = target / json.loads(record.read_text())["urdf"]
            if urdf.is_file() and sidecar_path(urdf).is_file():
                return urdf
        try:
            root.mkdir(parents=True, exist_ok=True)
            staging = Path(tempfile.mkdtemp(prefix=f".{digest}-", dir=root))
        except OSError:
            continue
        # imported under the final directory name: the URDF's package:// mesh paths name it
        urdf = import_osim(path, staging / digest)
        (staging / digest / "import.json").write_text(json.dumps({"urdf": urdf.name, "source": str(path)}))
        try:
            (staging / digest).rename(target)
        except OSError:  # another process finished first: use its copy
            pass
        shutil.rmtree(staging, ignore_errors=True)
        return target / urdf.name
    raise UnloaderError("cannot write the imported model anywhere (cache and temp directories)", file=path)


def sidecar_path(urdf: Path) -> Path:
    return urdf.with_name(urdf.stem + ".sidecar.json")


def _read_sidecar(urdf: Path) -> dict:
    path = sidecar_path(urdf)
    if not path.is_file():
        raise UnloaderError(f"sidecar {path.name} not found beside the URDF", file=path)
    try:
        return json.loads(path.read_text())
    except json.JSONDecodeError as err:
        raise UnloaderError(f"sidecar is not valid JSON: {err.msg}", file=path, line=err.lineno) from None


def _knee_specs(sidecar: dict, config) -> dict[str, dict]:
    """side → knee section: by structure from the sidecar's joints (:func:`pipeline.model.knee.find_knees`);
    a sidecar without joints (written before they were stored) keeps its own ``knee`` section."""
    from pipeline.model.knee import find_knees

    if "joints" in sidecar:
        return find_knees(sidecar, config)
    legacy = sidecar.get("knee")
    return {legacy.get("side", "r"): legacy} if legacy else {}


def _knee_frame(spec: dict | None) -> KneeFrame | None:
    if spec is None:
        return None
    points = spec["contact_points_in_tibia"]
    return KneeFrame(
        femur_body=spec["femur_body"], tibia_body=spec["tibia_body"],
        flexion_coordinate=spec["flexion_coordinate"], frontal_dof=spec.get("frontal_dof"),
        reference_point=np.asarray(spec["reference_point_in_tibia"], float),
        axes=np.asarray(spec["axes_in_tibia"], float),
        medial_point=np.asarray(points["medial"], float), lateral_point=np.asarray(points["lateral"], float),
        lateral_sign=float(spec.get("lateral_sign", 1.0)), joint_name=spec.get("joint_name", ""),
        side=spec.get("side", "r"), axial=np.asarray(spec.get("axial_in_tibia", [0.0, 1.0, 0.0]), float),
    )


def _add_frame(model: pin.Model, name: str, parent_frame: int, placement: pin.SE3) -> int:
    parent = model.frames[parent_frame]
    frame = pin.Frame(name, parent.parentJoint, parent_frame, parent.placement * placement, pin.FrameType.OP_FRAME)
    return model.addFrame(frame, False)


def _add_knee_and_brace(km: KneeBraceModel, brace: BraceConfig | None) -> None:
    """Knee reference frame, contact-point frames and (optionally) the brace frames/inertias."""
    knee, model = km.knee, km.model
    tibia = km.body_frame(knee.tibia_body)
    femur = km.body_frame(knee.femur_body)
    in_tibia = pin.SE3(knee.axes.T, knee.reference_point)  # columns ζ, η, ξ
    ref = _add_frame(model, "knee_reference", tibia, in_tibia)
    for label, point in (("medial", knee.medial_point), ("lateral", knee.lateral_point)):
        _add_frame(model, f"knee_contact_{label}", tibia, pin.SE3(knee.axes.T, point))
    if brace is None:
        return
    if knee.frontal_dof is not None:  # the actuated hinge's hard stops (kinematic limits only)
        i = km.joint_index(knee.frontal_dof)
        model.lowerPositionLimit[i], model.upperPositionLimit[i] = -brace.hard_stop, brace.hard_stop
    data = model.createData()
    pin.framesForwardKinematics(model, data, km.default_configuration())
    # Upper-cuff frames ride on the femur: placed from the knee frame at the default pose.
    femur_in_knee = data.oMf[femur].inverse() * data.oMf[ref]
    for part, (segment, mass, com, inertia) in brace_parts(brace, knee.lateral_sign).items():
        base, offset = (femur, femur_in_knee) if segment == "femur" else (tibia, in_tibia)
        placement = offset * pin.SE3(np.eye(3), np.asarray(com, float))
        fid = _add_frame(model, part, base, placement)
        if brace.include_mass and mass > 0:
            frame = model.frames[fid]
            model.appendBodyToJoint(frame.parentJoint, pin.Inertia(mass, np.zeros(3), inertia), frame.placement)


def _check_meshes(urdf: Path, package_dirs: list[Path]) -> None:
    """Every mesh the URDF names must exist: UnloaderError naming the first missing one."""
    import xml.etree.ElementTree as ET

    for mesh in ET.parse(urdf).getroot().iter("mesh"):
        filename = mesh.get("filename", "")
        path = _mesh_path(filename, urdf, package_dirs)
        if path is None or not path.is_file():
            raise UnloaderError(f"mesh file {filename!r} not found (URDF {urdf.name})", file=path or filename)


def _mesh_path(filename: str, urdf: Path, package_dirs: list[Path]) -> Path | None:
    if filename.startswith("package://"):
        rel = filename[len("package://"):]
        for base in package_dirs:
            if (base / rel).is_file():
                return base / rel
        return package_dirs[0] / rel
    path = Path(filename)
    return path if path.is_absolute() else urdf.parent / path


_MODEL_CACHE: dict = {}  # per process: (model files' path/size/mtime, options) -> KneeBraceModel
MODEL_CACHE_SIZE = 8


def _model_cache_key(name_or_path, brace, geometry, side, knee):
    """The cache key of a load: every file it reads first (the shipped URDF or the given URDF
    with its sidecar, or the .osim), each as (path, size, modification time), and the options;
    None when the file does not exist (the loader then says why) or caching is off
    (``UNLOADER_MODEL_CACHE=0``)."""
    if os.environ.get("UNLOADER_MODEL_CACHE", "1") == "0":
        return None
    if isinstance(name_or_path, str) and name_or_path in SHIPPED:
        source = data_dir("models") / name_or_path / f"{name_or_path}.urdf"
    else:
        source = Path(name_or_path)
    files = [source]
    if source.suffix.lower() == ".urdf":
        files.append(sidecar_path(source))
    stats = []
    for k, f in enumerate(files):  # one stat per file (an absent or unreadable one is left out, as exists() would)
        try:
            status = os.stat(f)
        except (OSError, ValueError):
            if k == 0:
                return None  # the model file itself: the loader says why
            continue
        if k == 0 and not stat.S_ISREG(status.st_mode):
            return None
        try:
            stats.append((os.path.realpath(f), status.st_size, status.st_mtime_ns))
        except OSError:
            return None
    return tuple(stats), repr(brace), bool(geometry), side, repr(knee)


def clear_model_cache() -> None:
    """Forget every model :func:`load_model` keeps for this process."""
    _MODEL_CACHE.clear()


def load_model(name_or_path, *, brace: bool | BraceConfig = True, geometry: bool = True, side: str | None = None,
               knee=None) -> KneeBraceModel:
    """Load a shipped model, a URDF (+ sidecar) or an .osim as a :class:`KneeBraceModel`.

    Loads are kept per process (up to :data:`MODEL_CACHE_SIZE`), keyed by the model file's
    path, size and modification time (a URDF's sidecar too) and the options: a batch worker
    running many trials of one model builds it (and its meshes) once. Each call returns its
    own copy of the Pinocchio model; the geometry and the knee data are shared, read-only.
    ``UNLOADER_MODEL_CACHE=0`` turns the cache off (tests/model/test_model_cache.py: the same
    results either way).

    ``brace``: True → brace frames with :class:`BraceConfig` defaults (no mass: the dynamics
    stay OpenSim's), a BraceConfig → those settings, False → no brace frames.
    ``geometry``: build the visual and collision GeometryModels (meshes must exist).
    ``side``: the braced knee, 'r' or 'l' (None: the right knee if the model has one, else the
    left); ``km.knee`` and the knee/brace frames are that knee's, ``km.knees`` holds every knee.
    ``knee``: a :class:`pipeline.model.knee.ModelConfig` naming the knee joint/bodies per side
    (the ``[model]`` configuration section); None finds them from the model's structure.
    A braced side the model has no knee for is an UnloaderError naming what was looked for.

    Example
    -------
    >>> km = load_model("lenhart2015", geometry=False)
    >>> km.knee.frontal_dof, "knee_add_r" in km.coordinate_names
    ('knee_add_r', True)
    """
    key = _model_cache_key(name_or_path, brace, geometry, side, knee)
    cached = _MODEL_CACHE.get(key) if key is not None else None
    if cached is None:
        cached = _load_model(name_or_path, brace=brace, geometry=geometry, side=side, knee=knee)
        if key is not None:
            if len(_MODEL_CACHE) >= MODEL_CACHE_SIZE:
                _MODEL_CACHE.pop(next(iter(_MODEL_CACHE)))
            _MODEL_CACHE[key] = cached
    km = copy.copy(cached)
    km.model = pin.Model(cached.model)  # callers may change limits or gravity of their own copy
    return km


def _load_model(name_or_path, *, brace, geometry, side, knee) -> KneeBraceModel:
    """:func:`load_model` without the cache."""
    if side not in (None, "r", "l"):
        raise UnloaderError(f"braced side must be 'r' or 'l', not {side!r}")
    urdf = _resolve(name_or_path)
    sidecar = _read_sidecar(urdf)
    knees = {s: _knee_frame(spec) for s, spec in _knee_specs(sidecar, knee).items()}
    if side is None:
        side = "r" if "r" in knees or not knees else "l"
    elif side not in knees:
        from pipeline.model.knee import no_knee_message

        raise UnloaderError(no_knee_message(sidecar, side, sidecar.get("name", str(name_or_path))))
    model = pin.buildModelFromUrdf(str(urdf))
    gravity = np.asarray(sidecar["gravity"], dtype=float)
    model.gravity = pin.Motion(gravity, np.zeros(3))  # explicitly the .osim's gravity, in ground
    coords = sidecar["coordinates"]
    added = [d["name"] for d in sidecar.get("added_dofs", [])]
    names = [c["name"] for c in coords]
    dof_index = np.array([int(model.idx_qs[model.getJointId(n)]) for n in names + added], dtype=int)
    coupled = [_Coupled(int(model.idx_qs[model.getJointId(c["joint"])]), names.index(c["coordinate"]),
                        function_from_dict(c["function"])) for c in sidecar["coupled"]]
    km = KneeBraceModel(
        name=sidecar["name"], model=model, visual_model=None, collision_model=None,
        coordinate_names=names, rotational=np.array([c["rotational"] for c in coords], dtype=bool),
        defaults=np.array([c["default"] for c in coords], dtype=float),
        ranges=np.array([c["range"] for c in coords], dtype=float), added_dofs=added, gravity=gravity,
        knee=knees.get(side), sidecar=sidecar, urdf_path=urdf, knees=knees,
        _dof_index=dof_index, _coupled=coupled,
    )
    config = brace if isinstance(brace, BraceConfig) else (BraceConfig() if brace else None)
    km.brace = config
    if km.knee is not None:
        _add_knee_and_brace(km, config)
    if geometry:
        package_dirs = [urdf.parent.parent, urdf.parent]
        _check_meshes(urdf, package_dirs)
        dirs = [str(p) for p in package_dirs]
        km.visual_model = pin.buildGeomFromUrdf(model, str(urdf), pin.GeometryType.VISUAL, package_dirs=dirs)
        km.collision_model = pin.buildGeomFromUrdf(model, str(urdf), pin.GeometryType.COLLISION, package_dirs=dirs)
        if config is not None:
            for visual in brace_visuals(km):
                km.visual_model.addGeometryObject(visual)
    return km
