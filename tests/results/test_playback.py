"""Meshcat playback (pipeline.playback): resampling, arrows, decimation, the HTML page in a real
browser, the localhost server and the results-file entry point.

The browser test exports a page for a small animated leg (a URDF with trimesh-made meshes)
and opens it in headless Chromium (``browser_check``: JavaScript errors, the scene's meshes,
the animation and every non-local resource requested come back in one probe report). The
screenshot is then checked for the model's and the arrow's colours.
"""

from __future__ import annotations

import json
import os
import re
import urllib.request
from pathlib import Path

import h5py
import numpy as np
import pinocchio as pin
import pytest
import trimesh

from browser_check import CHROMIUM, SKIP_REASON, pixels, run_page, uncaught

from pipeline import viewer
from pipeline.errors import UnloaderError
from pipeline.playback import meshes, page, scene, server
from pipeline.playback import results as playback_results
from pipeline.model.kinematics import body_poses
MODEL_RGBA = (1.0, 0.0, 1.0, 1.0)  # magenta: no pixel of meshcat's sky-blue background has r > g
FPS = 30


# --------------------------------------------------------------------------- a small model


def _leg_urdf(directory: Path) -> Path:
    """A pelvis fixed 1 m above ground, a thigh on a hip (Z) and a shank on a knee (Z), Y up."""
    directory.mkdir(parents=True, exist_ok=True)
    thigh = trimesh.creation.icosphere(subdivisions=4)  # 5120 faces: decimated for display
    thigh.apply_transform(np.diag([0.06, 0.22, 0.06, 1.0]))
    thigh.export(directory / "thigh.stl")
    shank = trimesh.creation.cylinder(radius=0.045, height=0.4, sections=64)
    shank.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, [1, 0, 0]))
    shank.export(directory / "shank.obj")
    color = " ".join(str(c) for c in MODEL_RGBA)
    link = """
  <link name="{name}">
    <visual><origin xyz="0 {y} 0"/><geometry>{geometry}</geometry>
      <material name="m_{name}"><color rgba="{color}"/></material></visual>
  </link>"""
    urdf = f"""<?xml version="1.0"?>
<robot name="leg">
  <link name="world"/>
  {link.format(name="pelvis", y=0, color=color, geometry='<box size="0.2 0.1 0.3"/>')}
  {link.format(name="thigh", y=-0.22, color=color, geometry=f'<mesh filename="{directory / "thigh.stl"}"/>')}
  {link.format(name="shank", y=-0.2, color=color, geometry=f'<mesh filename="{directory / "shank.obj"}"/>')}
  <joint name="ground_pelvis" type="fixed"><parent link="world"/><child link="pelvis"/>
    <origin xyz="0 0.95 0"/></joint>
  <joint name="hip_flexion_r" type="revolute"><parent link="pelvis"/><child link="thigh"/>
    <origin xyz="0 -0.05 0.1"/><axis xyz="0 0 1"/><limit lower="-2" upper="2" effort="1" velocity="1"/></joint>
  <joint name="knee_angle_r" type="revolute"><parent link="thigh"/><child link="shank"/>
    <origin xyz="0 -0.44 0"/><axis xyz="0 0 1"/><limit lower="-2.5" upper="0.2" effort="1" velocity="1"/></joint>
</robot>
"""
    path = directory / "leg.urdf"
    path.write_text(urdf)
    return path


@pytest.fixture(scope="module")
def leg(tmp_path_factory):
    urdf = _leg_urdf(tmp_path_factory.mktemp("leg"))
    model = pin.buildModelFromUrdf(str(urdf))
    visual = pin.buildGeomFromUrdf(model, str(urdf), pin.GeometryType.VISUAL, package_dirs=[str(urdf.parent)])
    return model, visual


def _gait(n: int = 41, duration: float = 1.0):
    """A swinging leg: time (s), q (rad) and one contact force that is zero for the first 30 %."""
    time = np.linspace(0.0, duration, n)
    phase = 2 * np.pi * time / duration
    q = np.column_stack([0.4 * np.sin(phase), -0.6 * (1 - np.cos(phase))])
    force = np.column_stack([np.zeros(n), 500 * np.clip(np.sin(phase - 0.3 * 2 * np.pi), 0, None) + 300 * (time >= 0.3), np.zeros(n)])
    force[time < 0.3] = 0.0
    points = np.tile([0.05, 0.02, 0.1], (n, 1))
    return time, q, {"medial": (points, force)}


# --------------------------------------------------------------------------- time resampling


def test_docstring_examples_run():
    import doctest

    tried = 0
    for module in (meshes, page, playback_results, scene, server):
        result = doctest.testmod(module, optionflags=doctest.ELLIPSIS)
        assert result.failed == 0, module.__name__
        tried += result.attempted
    assert tried > 10


def test_viewer_module_keeps_its_names():
    """``pipeline.viewer`` (the old single module) re-exports the playback API unchanged."""
    assert viewer.animate is scene.animate and viewer.write_html is page.write_html
    assert viewer.playback_from_results is playback_results.playback_from_results and viewer.serve is server.serve


def test_frame_count_is_duration_times_fps_plus_one():
    assert len(scene.frame_times(np.linspace(0.0, 2.0, 7), 30)) == 2 * 30 + 1
    assert len(scene.frame_times(np.linspace(1.0, 2.2, 5), 30)) == 37  # 1.2 s
    assert len(scene.frame_times(np.array([0.0, 1.01]), 10)) == 11  # never past the end
    assert scene.frame_times(np.array([3.0]), 30).tolist() == [3.0]
    assert np.allclose(np.diff(scene.frame_times(np.linspace(0, 1, 3), 25)), 1 / 25)


def test_resampling_is_linear_in_revolute_coordinates(leg):
    model, _ = leg
    time = np.array([0.0, 0.1, 0.35, 1.0])
    q = np.array([[0.0, 0.0], [0.2, -0.5], [-0.1, -1.0], [0.3, 0.0]])
    t = scene.frame_times(time, FPS)
    resampled = scene.resample_configurations(model, time, q, t)
    assert resampled.shape == (31, 2)
    for k in range(2):
        assert np.allclose(resampled[:, k], np.interp(t, time, q[:, k]), atol=1e-12)


def test_resampling_free_flyer_stays_on_the_manifold():
    model = pin.Model()
    model.addJoint(0, pin.JointModelFreeFlyer(), pin.SE3.Identity(), "root")
    q0, q1 = pin.neutral(model), pin.neutral(model)
    q1[:3] = [1.0, 2.0, 3.0]
    q1[3:] = pin.Quaternion(pin.AngleAxis(np.pi / 2, np.array([0.0, 1.0, 0.0]))).coeffs()
    middle = scene.resample_configurations(model, np.array([0.0, 1.0]), np.array([q0, q1]), np.array([0.5]))[0]
    assert np.isclose(np.linalg.norm(middle[3:]), 1.0)
    angle = pin.AngleAxis(pin.Quaternion(middle[3:]).matrix()).angle
    assert np.isclose(angle, np.pi / 4)


def test_bad_trajectory_is_rejected(leg):
    model, visual = leg
    with pytest.raises(ValueError, match="nq"):
        scene.animate(model, visual, np.array([0.0, 1.0]), np.zeros((2, 3)))
    with pytest.raises(ValueError, match="increasing"):
        scene.animate(model, visual, np.array([0.0, 0.0]), np.zeros((2, 2)))


# --------------------------------------------------------------------------- arrows


def test_arrow_length_is_magnitude_times_scale():
    forces = np.array([[0.0, 300.0, 400.0], [0.0, 0.5, 0.0], [np.nan, 1.0, 0.0], [-700.0, 0.0, 0.0]])
    assert np.allclose(scene.arrow_length(forces), [0.5, 0.0, 0.0, 0.7])  # 1 mm per N
    assert np.allclose(scene.arrow_length(forces, scale=2e-3), [1.0, 0.0, 0.0, 1.4])
    assert scene.FORCE_SCALE == 1e-3


@pytest.mark.parametrize("direction", [[1, 0, 0], [0, 1, 0], [0, -1, 0], [0.3, -0.4, 0.866], [-1e-9, -1, 0]])
def test_arrow_points_along_the_force(direction):
    direction = np.asarray(direction, dtype=float)
    rotation = scene.rotation_y_to(direction)
    assert np.allclose(rotation.T @ rotation, np.eye(3), atol=1e-12)
    assert np.isclose(np.linalg.det(rotation), 1.0)
    assert np.allclose(rotation @ [0, 1, 0], direction / np.linalg.norm(direction), atol=1e-9)


def test_arrow_parts_add_up_to_the_length():
    for length in (0.001, 0.02, 0.08, 0.5, 2.0):
        shaft, head = scene.arrow_parts(length)
        assert np.isclose(shaft + head * scene.HEAD_LENGTH, length)
        assert 0 < head <= 1
    points = np.array([[0.1, 0.2, 0.3], [0.0, 0.0, 0.0], [0.5, 0.0, 0.0]])
    forces = np.array([[0.0, 0.0, -250.0], [0.0, 0.3, 0.0], [0.0, np.nan, 0.0]])
    tracks = scene.arrow_tracks(points, forces, scene.FORCE_SCALE)
    assert tracks["visible"].tolist() == [True, False, False]
    assert np.allclose(tracks["position"][0], [0.1, 0.2, 0.3])
    x, y, z, w = tracks["quaternion"][0]
    assert np.allclose(pin.Quaternion(w, x, y, z).toRotationMatrix() @ [0, 1, 0], [0, 0, -1])
    assert np.isclose(tracks["shaft_scale"][0, 1], 0.25 - scene.HEAD_LENGTH)
    assert np.isclose(tracks["head_position"][0, 1], 0.25 - scene.HEAD_LENGTH)  # the head sits on the shaft
    assert np.allclose(tracks["quaternion"][1:], tracks["quaternion"][0])  # hidden: keeps the last direction
    assert np.all(tracks["shaft_scale"][1:, 1] <= 1e-6) and np.all(tracks["head_scale"][1:] <= 1e-6)


def test_kept_keys_interpolate_to_every_frame():
    """Dropping keys inside runs of equal values changes no frame under linear interpolation."""
    rng = np.random.default_rng(3)
    values = np.repeat(rng.normal(size=(12, 3)), rng.integers(1, 6, size=12), axis=0)
    keep = scene.kept_keys(values)
    assert len(keep) < len(values)
    frames = np.arange(len(values))
    rebuilt = np.column_stack([np.interp(frames, keep, values[keep, k]) for k in range(3)])
    assert np.array_equal(rebuilt, values)
    flags = np.array([0, 0, 1, 1, 1, 0, 1, 1], dtype=bool)
    keep = scene.kept_keys(flags, discrete=True)
    held = flags[keep][np.searchsorted(keep, np.arange(len(flags)), side="right") - 1]  # step interpolation
    assert np.array_equal(held, flags)


# --------------------------------------------------------------------------- meshes


def test_decimation_bounds_the_face_count(monkeypatch):
    sphere = trimesh.creation.icosphere(subdivisions=5)  # 20480 faces
    small = meshes.decimate_for_display(sphere, 800)
    assert 100 < len(small.faces) <= 800
    assert np.allclose(small.extents, sphere.extents, atol=0.1)
    assert meshes.decimate_for_display(small, 10_000) is small
    # Without fast-simplification: vertex clustering.
    monkeypatch.setattr(trimesh.Trimesh, "simplify_quadric_decimation", lambda self, **_: (_ for _ in ()).throw(ImportError("no")))
    clustered = meshes.decimate_for_display(sphere, 800)
    assert 50 < len(clustered.faces) <= 800
    assert np.allclose(clustered.extents, sphere.extents, atol=0.2)


def test_geometry_of_the_sample_model_and_urdf_meshes(leg):
    model = pin.buildSampleModelManipulator()
    visual = pin.buildSampleGeometryModelManipulator(model)  # spheres and capsules (coal)
    assert all(meshes.geometry_mesh(g) is not None for g in visual.geometryObjects)
    _, leg_visual = leg
    thigh = meshes.geometry_mesh(leg_visual.geometryObjects[1])
    assert len(thigh.faces) == 5120 and np.allclose(thigh.extents, [0.12, 0.44, 0.12], atol=1e-3)


# --------------------------------------------------------------------------- the page


def test_write_html_is_standalone_and_atomic(leg, tmp_path):
    model, visual = leg
    time, q, arrows = _gait()
    vis = scene.animate(model, visual, time, q, arrows=arrows, fps=FPS)
    path, size = page.write_html(vis, tmp_path / "out" / "leg.html", title="leg <test>")
    assert path.is_file() and size == path.stat().st_size
    assert os.listdir(path.parent) == ["leg.html"]  # no temporary left behind
    html = path.read_text()
    assert "<title>leg &lt;test&gt;</title>" in html and "MeshCat.Viewer" in html
    assert not re.search(r"""<(script|link|img)[^>]+(src|href)\s*=\s*["']?(https?:)?//""", html)  # loads nothing remote
    assert size < 1_500_000  # mailable: ~0.85 MB of viewer code plus the scene


def _scene_report(checks: list[tuple[float, str, bool, float]], show_time: float) -> str:
    """Probe JS: the scene's meshes, the animation, each arrow at the ``checks`` times
    ((time s, arrow name, expected visible, expected shaft length m)); then shows ``show_time``."""
    return """
    const root = viewer.scene_tree.find(["meshcat", "unloader"]).object;
    report.meshes = 0; report.checks = [];
    root.traverse(o => { if (o.isMesh) report.meshes += 1; });
    report.duration = viewer.animator.duration;
    report.actions = viewer.animator.actions.length;
    report.playing = viewer.animator.playing;
    for (const [t, name, visible, shaft] of CHECKS) {
      viewer.animator.seek(t);
      const arrow = viewer.scene_tree.find(["meshcat", "unloader", "arrows", name]).object;
      const s = viewer.scene_tree.find(["meshcat", "unloader", "arrows", name, "shaft"]).object;
      report.checks.push([t, arrow.visible, s.scale.y]);
    }
    viewer.animator.pause();
    viewer.animator.seek(SHOW_TIME);
    """.replace("CHECKS", json.dumps(checks)).replace("SHOW_TIME", repr(show_time))


@pytest.mark.skipif(CHROMIUM is None, reason=SKIP_REASON)
def test_page_plays_in_headless_chromium(leg, tmp_path):
    model, visual = leg
    time, q, arrows = _gait()
    vis = scene.animate(model, visual, time, q, arrows=arrows, fps=FPS)
    path, size = page.write_html(vis, tmp_path / "leg.html")

    force = arrows["medial"][1]
    checks = [(0.1, "medial", False, 0.0), (0.6, "medial", True, 0.0)]
    frame = round(0.6 * FPS)
    expected = float(scene.arrow_length(scene.resample_vectors(time, force, scene.frame_times(time, FPS))[frame]))
    checks[1] = (frame / FPS, "medial", True, scene.arrow_parts(expected)[0])
    screenshot = tmp_path / "leg.png"
    report, stderr = run_page(path, _scene_report(checks, show_time=frame / FPS), screenshot)
    assert report["errors"] == [], report["errors"]
    assert not uncaught(stderr)
    assert report["external"] == []  # offline: nothing fetched but the file and data: URLs
    assert report["meshes"] == 3 + 2 + 1  # pelvis, thigh, shank + the arrow's shaft and head + the floor
    assert report["actions"] == 2 + 3  # one clip per animated node: thigh, shank (the pelvis is fixed), arrow root, shaft, head
    assert np.isclose(report["duration"], 1.0, atol=1e-6)  # 31 frames at 30 fps
    (_, hidden, _), (_, shown, shaft) = report["checks"]
    assert hidden is False and shown is True
    assert np.isclose(shaft, checks[1][3], rtol=1e-6)

    image = pixels(screenshot)[30:, :540]  # the canvas, below and left of meshcat's controls
    r, g, b = (image[..., k].astype(int) for k in range(3))
    model_pixels = np.count_nonzero((r > 90) & (b > 90) & (g < 0.5 * np.minimum(r, b)))
    arrow_pixels = np.count_nonzero((r > 120) & (g > 0.2 * r) & (g < 0.6 * r) & (b < 0.25 * r))
    colours = len(np.unique(image.reshape(-1, 3), axis=0))
    assert model_pixels > 1000, f"the model is not on the screenshot ({model_pixels} magenta pixels)"
    assert arrow_pixels > 30, f"the force arrow is not on the screenshot ({arrow_pixels} orange pixels)"
    assert colours > 50 and image.std() > 10  # not blank


@pytest.mark.skipif(CHROMIUM is None, reason=SKIP_REASON)
def test_probe_reports_javascript_errors(tmp_path):
    """The error detection itself: a page with a bad scene command and a thrown error fails."""
    vis = scene.offline_visualizer()
    path, _ = page.write_html(vis, tmp_path / "empty.html")
    broken = (  # a command meshcat cannot decode (rejected promise), and an uncaught error
        '<script>fetch("data:application/octet-binary;base64,wcHBwQ==").then(r => r.arrayBuffer())'
        ".then(b => viewer.handle_command_bytearray(new Uint8Array(b)));"
        "setTimeout(() => no_such_function(), 10);</script></body>"
    )
    path.write_text(path.read_text().replace("</body>", broken, 1))
    errors = run_page(path, "", tmp_path / "broken.png")[0]["errors"]
    assert any("unhandled rejection" in e for e in errors), errors
    assert any("no_such_function" in e for e in errors), errors


# --------------------------------------------------------------------------- the live server


def _listening(port: int) -> list[str]:
    """Local addresses (hex, as in /proc/net/tcp*) listening on ``port``."""
    found = []
    for table in ("/proc/net/tcp", "/proc/net/tcp6"):
        if os.path.exists(table):
            for line in Path(table).read_text().splitlines()[1:]:
                local, state = line.split()[1], line.split()[3]
                if state == "0A" and int(local.rsplit(":", 1)[1], 16) == port:
                    found.append(local.rsplit(":", 1)[0])
    return found


def test_server_listens_on_localhost_only(capsys):
    model = pin.buildSampleModelManipulator()
    visual = pin.buildSampleGeometryModelManipulator(model)
    vis, process = server.serve(model, visual, np.array([0.0, 0.5]), np.zeros((2, model.nq)), block=False)
    try:
        url = vis.url()
        assert url.startswith("http://127.0.0.1:")
        assert url in capsys.readouterr().out
        port = int(url.split(":")[2].split("/")[0])
        with urllib.request.urlopen(url, timeout=10) as response:
            served = response.read()
            assert response.status == 200 and b"meshcat" in served.lower()
            assert b"unloader-views" in served  # the live page has the view panel too
        with urllib.request.urlopen(url + "main.min.js", timeout=10) as response:
            assert response.status == 200  # meshcat's own files are still served
        if os.path.exists("/proc/net/tcp"):
            assert _listening(port) == ["0100007F"], _listening(port)  # 127.0.0.1, nothing else
        zmq_port = int(vis.window.zmq_url.rsplit(":", 1)[1])
        assert vis.window.zmq_url.startswith("tcp://127.0.0.1:")
        if os.path.exists("/proc/net/tcp"):
            assert _listening(zmq_port) == ["0100007F"]
    finally:
        process.terminate()
        process.wait(timeout=10)


# --------------------------------------------------------------------------- results file


def _results(path: Path, *, time, coordinates, names, model="leg", contact=None, dynamics=None) -> Path:
    """A results file laid out as pipeline.results writes it (only the groups playback reads)."""
    strings = h5py.string_dtype()
    with h5py.File(path, "w") as h5:
        provenance = h5.create_group("provenance")
        provenance.attrs["trial"] = "walk_test"
        if model is not None:
            provenance.attrs["model"] = model
        ingest = h5.create_group("ingest")
        ingest.create_dataset("time", data=time)
        ingest.create_dataset("coordinates", data=coordinates)
        ingest.create_dataset("coordinate_names", data=np.array(names, dtype=object), dtype=strings)
        if dynamics is not None:
            group = h5.create_group("dynamics")
            group.create_dataset("time", data=dynamics[0])
            group.create_dataset("coordinate_names", data=np.array(dynamics[1], dtype=object), dtype=strings)
            group.create_dataset("q", data=dynamics[2])
        if contact is not None:
            group = h5.create_group("contact")
            for key, value in contact.items():
                group.create_dataset(key, data=value)
    return path


class _FakeBraceModel:
    """A KneeBraceModel stand-in (no knee frame: no arrows) on the test leg."""

    def __init__(self, model, visual):
        self.model, self.visual_model = model, visual
        self.dof_names = ["hip_flexion_r", "knee_angle_r"]
        self.calls = []

    def configuration(self, coordinates):
        self.calls.append(sorted(coordinates))
        q = np.column_stack([coordinates["hip_flexion_r"], coordinates["knee_angle_r"]])
        return q, np.zeros_like(q), np.zeros_like(q)


@pytest.fixture
def fake_model(leg, monkeypatch):
    import pipeline.model

    brace = _FakeBraceModel(*leg)
    brace.requested = []
    monkeypatch.setattr(pipeline.model, "load_model", lambda name, **kw: brace.requested.append((name, kw)) or brace)
    return brace


def test_playback_from_results_writes_a_page(fake_model, tmp_path):
    time, q, _ = _gait(n=21)
    names = ["knee_angle_r", "lumbar_extension", "hip_flexion_r"]  # lumbar: not in the model
    coordinates = np.column_stack([q[:, 1], np.zeros(21), q[:, 0]])
    results = _results(tmp_path / "walk.h5", time=time, coordinates=coordinates, names=names)
    path, size = playback_results.playback_from_results(results, html=tmp_path / "walk.html", fps=20)
    # no side: right; no GeometryModel from Pinocchio (the page reads the visuals from the URDF)
    assert fake_model.requested == [("leg", {"brace": True, "geometry": False, "side": "r"})]
    assert fake_model.calls == [["hip_flexion_r", "knee_angle_r"]]
    html = path.read_text()
    assert size == path.stat().st_size and "<title>unloader: walk_test</title>" in html


def test_playback_prefers_the_dynamics_coordinates(fake_model, tmp_path, monkeypatch):
    time, q, _ = _gait(n=5)
    dynamics = (np.linspace(0, 2, 9), ["hip_flexion_r", "knee_angle_r"], np.zeros((9, 2)))
    results = _results(tmp_path / "w.h5", time=time, coordinates=np.zeros((5, 1)), names=["x"], dynamics=dynamics, model=None)
    recorded = {}
    animate = scene.animate
    monkeypatch.setattr(scene, "animate", lambda *a, **kw: recorded.update(time=a[2]) or animate(*a, **kw))
    path, _ = playback_results.playback_from_results(results, html=tmp_path / "w.html", model="leg")
    assert path.is_file() and np.allclose(recorded["time"], scene.frame_times(dynamics[0], 30))  # the dynamics time span, at 30 fps
    assert fake_model.requested[0][0] == "leg"


def test_bad_results_files_raise_unloader_error(tmp_path):
    with pytest.raises(UnloaderError, match="cannot read"):
        playback_results.playback_from_results(tmp_path / "missing.h5", html=tmp_path / "x.html")
    (tmp_path / "junk.h5").write_text("not hdf5")
    with pytest.raises(UnloaderError, match="cannot read"):
        playback_results.playback_from_results(tmp_path / "junk.h5", html=tmp_path / "x.html")
    with h5py.File(tmp_path / "empty.h5", "w"):
        pass
    with pytest.raises(UnloaderError, match="no trial to play"):
        playback_results.playback_from_results(tmp_path / "empty.h5", html=tmp_path / "x.html")
    time = np.linspace(0, 1, 4)
    no_model = _results(tmp_path / "nomodel.h5", time=time, coordinates=np.zeros((4, 1)), names=["x"], model=None)
    with pytest.raises(UnloaderError, match="model"):
        playback_results.playback_from_results(no_model, html=tmp_path / "x.html")
    bad_shape = _results(tmp_path / "shape.h5", time=time, coordinates=np.zeros((3, 1)), names=["x"])
    with pytest.raises(UnloaderError, match="coordinates"):
        playback_results.playback_from_results(bad_shape, html=tmp_path / "x.html")
    backwards = _results(tmp_path / "back.h5", time=time[::-1], coordinates=np.zeros((4, 1)), names=["x"])
    with pytest.raises(UnloaderError, match="increasing"):
        playback_results.playback_from_results(backwards, html=tmp_path / "x.html")


@pytest.fixture(scope="module")
def subject01():
    from pipeline.model import load_model

    return load_model("subject01", brace=True, geometry=True)


def test_knee_contact_arrows_sit_on_the_tibial_plateau(subject01):
    knee = subject01.knee
    q, _, _ = subject01.configuration(np.zeros((3, len(subject01.coordinate_names))))
    arrows = playback_results.knee_contact_arrows(subject01, q, np.array([800.0, 0.0, np.nan]), np.array([200.0, -5.0, 100.0]))
    (medial_points, medial), (lateral_points, lateral) = arrows["medial"], arrows["lateral"]
    assert np.allclose(np.linalg.norm(medial_points - lateral_points, axis=1), knee.intercondylar_distance)
    data = subject01.model.createData()
    pin.forwardKinematics(subject01.model, data, q[0])
    tibia = pin.updateFramePlacement(subject01.model, data, subject01.body_frame(knee.tibia_body))
    assert np.allclose(medial_points[0], tibia.act(np.asarray(knee.medial_point)))
    assert np.allclose(medial[0], -800.0 * tibia.rotation @ np.asarray(knee.axes)[1])  # distal, 800 N
    assert np.allclose(np.linalg.norm(lateral, axis=1), [200.0, 0.0, 100.0])  # lift-off: no arrow
    assert np.allclose(medial[1:], 0.0)  # zero and NaN: no arrow


def _foot_load(frames: tuple[str, str], force, point, time) -> dict:
    return {"name": "left", "time": time, "force": force, "point": point,
            "force_expressed_in": frames[0], "point_expressed_in": frames[1]}


def test_a_ground_reaction_expressed_in_a_body_is_drawn_in_ground():
    """Closed form: a foot turned 90° about up (Y) at (1, 0, 2) m; the file's force (0, 700, 100) N and
    point (0.1, -0.02, 0) m in the foot are (100, 700, 0) N at (1, -0.02, 1.9) m in ground."""
    time = np.linspace(0.0, 1.0, 5)
    turn = np.array([[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]])  # R_y(+90°): foot x -> ground -z
    poses = {"calcn_l": (np.repeat(turn[None], 5, axis=0), np.tile([1.0, 0.0, 2.0], (5, 1)))}
    force, point = np.tile([0.0, 700.0, 100.0], (5, 1)), np.tile([0.1, -0.02, 0.0], (5, 1))
    load = _foot_load(("calcn_l", "calcn_l"), force, point, time)
    (at, along), = playback_results.grf_arrows([load], time, poses.__getitem__).values()
    assert np.allclose(along, [100.0, 700.0, 0.0]) and np.allclose(at, [1.0, -0.02, 1.9])
    only_point = _foot_load(("ground", "calcn_l"), force, point, time)
    (at, along), = playback_results.grf_arrows([only_point], time, poses.__getitem__).values()
    assert np.allclose(along, force) and np.allclose(at, [1.0, -0.02, 1.9])
    assert playback_results.grf_arrows([load], time) == {}  # no poses: not drawn rather than drawn wrong
    assert playback_results.grf_arrows([_foot_load(("talus_l", "talus_l"), force, point, time)], time,
                                       poses.__getitem__) == {}


def test_a_foot_expressed_ground_reaction_is_drawn_under_that_foot(subject01):
    """On the shipped model, a point fixed in calcn_l (an instrumented shoe's) is drawn at that point of
    the foot whatever the pose: 0.102 m from calcn_l's origin, which moves with the hip."""
    n = 7
    names = list(subject01.coordinate_names)
    coordinates = np.zeros((n, len(names)))
    coordinates[:, names.index("hip_flexion_l")] = np.linspace(-0.4, 0.4, n)
    q, _, _ = subject01.configuration(coordinates)
    time = np.linspace(0.0, 1.0, n)
    load = _foot_load(("ground", "calcn_l"), np.tile([0.0, 700.0, 0.0], (n, 1)), np.tile([0.1, -0.02, 0.0], (n, 1)), time)
    (at, _), = playback_results.grf_arrows([load], time, playback_results.body_pose_lookup(subject01, q)).values()
    origins, _, _ = body_poses(subject01, coordinates, ["calcn_l"])
    assert np.allclose(np.linalg.norm(at - origins[:, 0], axis=1), np.hypot(0.1, 0.02))
    assert np.ptp(at[:, 0]) > 0.2  # it moves with the leg: not a fixed ground point


def test_playback_of_the_shipped_model_with_contact_arrows(subject01, tmp_path, monkeypatch):
    import pipeline.model

    monkeypatch.setattr(pipeline.model, "load_model", lambda name, **kw: subject01)
    n = 13
    time = np.linspace(0.0, 1.2, n)
    names = list(subject01.coordinate_names)
    coordinates = np.zeros((n, len(names)))
    coordinates[:, names.index("knee_angle_r")] = np.linspace(0.0, -1.0, n)
    contact = {"time": time, "MCF": np.linspace(0, 1200, n), "LCF": np.full(n, 300.0)}
    results = _results(tmp_path / "s1.h5", time=time, coordinates=coordinates, names=names, model="subject01", contact=contact)
    path, size = playback_results.playback_from_results(results, html=tmp_path / "s1.html")
    assert 0.9e6 < size < 3e6  # decimated meshes: mailable
    html = path.read_text()
    assert html.count("fetch(") > len(subject01.visual_model.geometryObjects) + 4  # meshes, arrows, animation


# --------------------------------------------------------------------------- imported models show a whole body


@pytest.mark.parametrize("osim", ["gait2392/subject01_gait2392.osim", "rajagopal_walk/subject_walk_scaled.osim"])
def test_imported_models_get_every_body_mesh_from_the_shipped_geometry(osim):
    """Every mesh the .osim names that models/geometry holds is displayed, on its body, scaled as the .osim scales it."""
    from pipeline.model import load_model
    from pipeline.model.osim import read_osim
    from pipeline.model.urdf import shipped_geometry_dir
    from pipeline.paths import data_dir

    path = data_dir("datasets") / osim
    shipped = {p.stem for p in shipped_geometry_dir().glob("*.stl")}
    wanted = {(b.name, Path(m.file).stem) for b in read_osim(path).bodies for m in b.meshes if Path(m.file).stem in shipped}
    km = load_model(path, brace=False, geometry=True)
    shown = {(km.model.frames[g.parentFrame].name, Path(g.meshPath).stem): g for g in km.visual_model.geometryObjects}
    assert {"femur_r", "femur_l", "tibia_r", "tibia_l", "pelvis"} <= {body for body, _ in wanted}  # both legs
    missing = {w for w in wanted if not any(body.startswith(w[0]) and stem == w[1] for body, stem in shown)}
    assert not missing, missing
    scales = {tuple(np.round(g.meshScale, 6)) for g in shown.values()}
    assert len(scales) > 1  # scaled per body, as the scaled model's <scale_factors> say


def test_meshcat_is_imported_without_ipython():
    """The page's modules leave IPython unloaded (meshcat imports it for its notebook helpers only),
    and those helpers still get IPython's own HTML once it is wanted."""
    import subprocess
    import sys

    code = ("import sys; import pipeline.playback.scene; print('IPython' in sys.modules); "
            "import meshcat.visualizer as v; html = v.HTML('<b>x</b>'); import IPython.display; "
            "print(type(html) is IPython.display.HTML, 'IPython' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                         env={**os.environ, "PYTHONPATH": str(Path(__file__).resolve().parents[2])}).stdout.split()
    assert out == ["False", "True", "True"]
