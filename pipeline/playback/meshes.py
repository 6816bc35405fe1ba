"""Display meshes: a pinocchio geometry as a triangle mesh, decimated for a browser.

:func:`geometry_mesh` turns a ``pin.GeometryObject`` into a ``trimesh.Trimesh`` in its own
frame (metres, ``meshScale`` applied): its mesh file when it has one, else its coal shape.
:func:`decimate_for_display` keeps at most ``max_faces`` triangles (quadric decimation with
fast-simplification; vertex clustering as the fallback). :func:`display_mesh` does both and
remembers the result per (file, scale, face budget): in the process, so a batch of pages
decimates each mesh once, and on disk (:func:`display_cache_dir`, keyed by the file's bytes,
the scale, the budget and the versions of this code, trimesh and fast-simplification), so a
run does not read and decimate the model's meshes again (~0.5 s of a page). Display only:
nothing physical is computed from these meshes.
"""

from __future__ import annotations

import functools
import hashlib
import logging
import os
import tempfile
from pathlib import Path

import numpy as np
import pinocchio as pin
import trimesh

log = logging.getLogger("unloader.playback")

MAX_FACES = 2500  # triangles kept per mesh for display


def decimate_for_display(mesh: trimesh.Trimesh, max_faces: int = MAX_FACES) -> trimesh.Trimesh:
    """A copy of ``mesh`` with at most ``max_faces`` triangles, for display only.

    Quadric decimation (``fast-simplification`` through trimesh) when installed; otherwise,
    or if that leaves too many faces, vertex clustering on a coarsening grid. A mesh already
    small enough is returned unchanged.

    Example
    -------
    >>> sphere = trimesh.creation.icosphere(subdivisions=4)  # 5120 faces
    >>> len(decimate_for_display(sphere, 500).faces) <= 500
    True
    """
    if len(mesh.faces) <= max_faces:
        return mesh
    simplified = mesh
    try:
        simplified = mesh.simplify_quadric_decimation(face_count=max_faces)
    except Exception as error:  # ImportError without fast-simplification; or a degenerate mesh
        log.debug("quadric decimation unavailable (%s); clustering vertices", error)
    if len(simplified.faces) > max_faces:
        simplified = _cluster_vertices(mesh, max_faces)
    return simplified


def _cluster_vertices(mesh: trimesh.Trimesh, max_faces: int) -> trimesh.Trimesh:
    """Merge vertices on ever coarser grids until at most ``max_faces`` triangles remain."""
    vertices, faces = np.asarray(mesh.vertices), np.asarray(mesh.faces)
    extent = float(np.max(np.ptp(vertices, axis=0))) or 1.0
    cells = max(2, int(np.sqrt(max_faces)))
    while True:
        keys = np.floor((vertices - vertices.min(axis=0)) / (extent / cells)).astype(np.int64)
        _, inverse = np.unique(keys, axis=0, return_inverse=True)
        inverse = inverse.ravel()
        merged = np.zeros((inverse.max() + 1, 3))
        np.add.at(merged, inverse, vertices)
        merged /= np.bincount(inverse)[:, None]
        new_faces = inverse[faces]
        new_faces = new_faces[(new_faces[:, 0] != new_faces[:, 1]) & (new_faces[:, 1] != new_faces[:, 2]) & (new_faces[:, 0] != new_faces[:, 2])]
        _, first = np.unique(np.sort(new_faces, axis=1), axis=0, return_index=True)
        new_faces = new_faces[np.sort(first)]  # each triangle once, in the original order
        if len(new_faces) <= max_faces or cells <= 2:
            return trimesh.Trimesh(merged, new_faces, process=True)
        cells = max(2, int(cells * 0.8))


def geometry_mesh(geometry_object: pin.GeometryObject) -> trimesh.Trimesh | None:
    """The triangle mesh (m, in the geometry's own frame, ``meshScale`` applied) of a
    pinocchio geometry: its mesh file when it has one, else its coal shape; None if neither.

    Example
    -------
    >>> model = pin.buildSampleModelManipulator()
    >>> sphere = pin.buildSampleGeometryModelManipulator(model).geometryObjects[0]
    >>> round(float(geometry_mesh(sphere).extents[0]), 2)  # radius 0.05 m
    0.1
    """
    mesh = _mesh_from_file(geometry_object.meshPath) or _mesh_from_shape(geometry_object.geometry)
    if mesh is None:
        return None
    scale = np.asarray(geometry_object.meshScale, dtype=float)
    if not np.allclose(scale, 1.0):
        mesh.apply_transform(np.diag([*scale, 1.0]))
    return mesh


def _mesh_from_file(path: str) -> trimesh.Trimesh | None:
    if not path or not Path(path).is_file():
        return None
    try:
        mesh = _load_stl(path) if path.lower().endswith(".stl") else trimesh.load(path, force="mesh")
    except Exception as error:  # unsupported format or unreadable file: draw what we can
        log.warning("cannot display mesh %s: %s", path, error)
        return None
    return mesh if isinstance(mesh, trimesh.Trimesh) and len(mesh.faces) else None


def _load_stl(path: str) -> trimesh.Trimesh:
    """An STL file (binary or ASCII) as ``trimesh.load(path, force="mesh")`` reads it — the same
    vertices and faces (``tests/results/test_display_geometry.py``) — without building the
    scene, colours and caches ``load`` makes and discards (2.3x faster)."""
    from trimesh.exchange.stl import load_stl

    with open(path, "rb") as file:
        return trimesh.Trimesh(**load_stl(file))


def _mesh_from_shape(shape) -> trimesh.Trimesh | None:
    """A coal shape as a trimesh (coal's cylinder, capsule and cone axes are Z, as trimesh's)."""
    try:
        import coal
    except ImportError:  # pinocchio built without coal: only mesh files can be shown
        return None
    creation = trimesh.creation
    if isinstance(shape, coal.Box):
        return creation.box(extents=2 * np.asarray(shape.halfSide))
    if isinstance(shape, coal.Sphere):
        return creation.icosphere(subdivisions=2, radius=shape.radius)
    if isinstance(shape, coal.Ellipsoid):
        mesh = creation.icosphere(subdivisions=2)
        mesh.apply_transform(np.diag([*np.asarray(shape.radii), 1.0]))
        return mesh
    if isinstance(shape, coal.Cylinder):
        return creation.cylinder(radius=shape.radius, height=2 * shape.halfLength, sections=24)
    if isinstance(shape, coal.Capsule):
        return creation.capsule(radius=shape.radius, height=2 * shape.halfLength, count=[24, 12])
    if isinstance(shape, coal.Cone):
        return creation.cone(radius=shape.radius, height=2 * shape.halfLength, sections=24).apply_translation([0, 0, -shape.halfLength])
    if isinstance(shape, coal.BVHModelBase) and shape.num_tris > 0:
        vertices = np.asarray(shape.vertices())
        faces = np.array([[shape.tri_indices(k)[i] for i in range(3)] for k in range(shape.num_tris)])
        return trimesh.Trimesh(vertices, faces, process=False)
    return None


def display_mesh(geometry_object: pin.GeometryObject, max_faces: int = MAX_FACES) -> trimesh.Trimesh | None:
    """:func:`geometry_mesh` decimated to ``max_faces`` triangles; cached for mesh files.

    Example
    -------
    >>> model = pin.buildSampleModelManipulator()
    >>> sphere = pin.buildSampleGeometryModelManipulator(model).geometryObjects[0]
    >>> len(display_mesh(sphere, 100).faces) <= 100
    True
    """
    path = geometry_object.meshPath
    if path and Path(path).is_file():
        stat = Path(path).stat()
        scale = tuple(float(s) for s in np.asarray(geometry_object.meshScale, dtype=float))
        cached = _cached_file_mesh(str(path), stat.st_mtime_ns, stat.st_size, scale, max_faces)
        if cached is not None:
            return cached.copy()
    mesh = geometry_mesh(geometry_object)
    return None if mesh is None else decimate_for_display(mesh, max_faces)


@functools.lru_cache(maxsize=512)
def _cached_file_mesh(path: str, mtime_ns: int, size: int, scale: tuple, max_faces: int) -> trimesh.Trimesh | None:
    key = _disk_key(path, scale, max_faces)
    stored = _read_stored(key)
    if stored is not None:
        return stored
    mesh = _mesh_from_file(path)
    if mesh is None:
        return None
    if not np.allclose(scale, 1.0):
        mesh.apply_transform(np.diag([*scale, 1.0]))
    mesh = decimate_for_display(mesh, max_faces)
    _store(key, mesh)
    return mesh


def display_cache_dir() -> Path:
    """Where decimated display meshes are kept between runs: ``$UNLOADER_CACHE_DIR/display-meshes``,
    else ``$XDG_CACHE_HOME/unloader/display-meshes``, else ``~/.cache/unloader/display-meshes``."""
    if os.environ.get("UNLOADER_CACHE_DIR"):
        return Path(os.environ["UNLOADER_CACHE_DIR"]) / "display-meshes"
    return Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "unloader" / "display-meshes"


@functools.lru_cache(maxsize=1)
def _code_digest() -> str:
    """This module's source and the versions of the libraries that decimate: a change makes new entries."""
    from importlib.metadata import PackageNotFoundError, version

    h = hashlib.sha256(Path(__file__).read_bytes())
    for package in ("trimesh", "fast-simplification", "numpy"):
        try:
            h.update(f"{package}={version(package)}".encode())
        except PackageNotFoundError:
            h.update(f"{package}=none".encode())
    return h.hexdigest()[:12]


def _disk_key(path: str, scale: tuple, max_faces: int) -> str:
    h = hashlib.sha256(Path(path).read_bytes())
    h.update(repr((tuple(round(s, 12) for s in scale), int(max_faces))).encode())
    return f"{h.hexdigest()[:24]}-{_code_digest()}"


def _read_stored(key: str) -> trimesh.Trimesh | None:
    """The stored mesh of ``key`` (None when absent or unreadable: it is then made again)."""
    path = display_cache_dir() / f"{key}.npz"
    try:
        with np.load(path, allow_pickle=False) as stored:
            vertices, faces = stored["vertices"], stored["faces"]
    except FileNotFoundError:
        return None
    except Exception as error:  # noqa: BLE001 - a damaged entry is only a cache miss
        log.debug("display mesh cache entry %s unreadable (%s); made again", path, error)
        return None
    if vertices.ndim != 2 or vertices.shape[1:] != (3,) or faces.ndim != 2 or faces.shape[1:] != (3,) or (
            len(faces) and (faces.min() < 0 or faces.max() >= len(vertices))):
        return None
    return trimesh.Trimesh(vertices, faces, process=False)


def _store(key: str, mesh: trimesh.Trimesh) -> None:
    """Keep ``mesh`` under ``key``: written to a temporary file and renamed (readers never see half
    a file); a cache that cannot be written is skipped."""
    folder = display_cache_dir()
    try:
        folder.mkdir(parents=True, exist_ok=True)
        handle, temporary = tempfile.mkstemp(prefix=f".{key}-", suffix=".npz", dir=folder)
        with os.fdopen(handle, "wb") as file:
            np.savez(file, vertices=np.asarray(mesh.vertices), faces=np.asarray(mesh.faces))
        os.replace(temporary, folder / f"{key}.npz")
    except OSError as error:
        log.debug("display mesh cache not written (%s)", error)
        if "temporary" in locals():
            Path(temporary).unlink(missing_ok=True)
