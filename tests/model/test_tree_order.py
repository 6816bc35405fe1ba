"""Models as OpenSim reads them, whatever their element order (red team 8, F10 and F11).

The variants (tests/model/_tree_variants.py) are the Gait2392 subject01 model with its JointSet
out of parent-before-child order, a platform welded to ground listed first, offset frames owned by
bodies, and frames parented to another joint's frame by path: OpenSim 4.6 reads each as the original
model (checked here on its body poses). Each must give the original's body poses, knees, inverse
dynamics and run results exactly; the original tree refused or crashed on every one of them.
"""

from __future__ import annotations

import json
import random
import xml.etree.ElementTree as ET

import numpy as np
import pytest
from _tree_variants import MODEL, VARIANTS, copy_trial, write_variant

from pipeline.cli import main
from pipeline.model import body_poses, load_model
from pipeline.model.knee import body_poses as tree_body_poses
from pipeline.model.knee import default_values, find_knees
from pipeline.model.osim import read_osim
from pipeline.opensim.storage import read_storage


@pytest.fixture(scope="module")
def cache(tmp_path_factory):
    """A model cache of this module's own (the variants' imports must not meet another's)."""
    return tmp_path_factory.mktemp("cache")


@pytest.fixture(scope="module")
def variants(tmp_path_factory):
    folder = tmp_path_factory.mktemp("tree_variants")
    return {kind: write_variant(kind, folder) for kind in VARIANTS}


@pytest.fixture
def own_cache(cache, monkeypatch):
    monkeypatch.setenv("UNLOADER_CACHE_DIR", str(cache))


def test_the_variants_are_what_the_brief_says(variants):
    """The edits are made: a joint listed before its parent's, the platform's joint first, frames in
    bodies, frames parented to another joint's frame (else the tests below would test nothing)."""

    def joint_names(kind):
        model = ET.parse(variants[kind]).getroot().find("Model")
        return [j.get("name") for j in model.find("JointSet/objects")]

    original = joint_names("knee_before_hip")
    assert original.index("knee_l") < original.index("hip_l")
    assert joint_names("back_first")[0] == "back"
    assert joint_names("reversed")[0] == "back" and joint_names("reversed")[-1] == "ground_pelvis"
    assert joint_names("platform_first")[0] == "ground_platform"
    text = variants["body_frames"].read_text()
    assert "<socket_parent_frame>/bodyset/tibia_l/ankle_in_tibia<" in text
    assert "<socket_child_frame>../../bodyset/tibia_l/knee_in_tibia<" in text
    text = variants["chained"].read_text()
    assert "<socket_parent>/jointset/ankle_l/tibia_l_offset<" in text
    assert "<socket_parent>../../hip_l/femur_l_offset<" in text


def _opensim_positions(osim, path) -> dict[str, np.ndarray]:
    model = osim.Model(str(path))
    state = model.initSystem()
    model.realizePosition(state)
    out = {}
    for body in model.getBodySet():
        p = body.getTransformInGround(state).p()
        out[body.getName()] = np.array([p.get(k) for k in range(3)])
    return out


def test_opensim_reads_every_variant_as_the_original(variants, osim):
    """The reference: OpenSim 4.6 loads each variant (its socket paths resolve) with every body of
    the original where the original has it (default pose)."""
    reference = _opensim_positions(osim, MODEL)
    for kind, path in variants.items():
        positions = _opensim_positions(osim, path)
        assert set(positions) - set(reference) == ({"platform"} if kind in ("platform_first", "all") else set())
        for body, p in reference.items():
            np.testing.assert_array_equal(positions[body], p, err_msg=f"{kind}: {body}")


def _poses_of(path, values=None):
    model = read_osim(path)
    from pipeline.model.urdf import joints_section

    sidecar = {"joints": joints_section(model), "coordinates": [{"name": c.name, "default": c.default} for c in model.coordinates]}
    return tree_body_poses(sidecar["joints"], default_values(sidecar) if values is None else values)


def _assert_tree_order(joints) -> None:
    placed = {"ground"}
    for joint in joints:
        assert joint.parent in placed, f"{joint.name} before its parent's joint"
        placed.add(joint.child)


@pytest.mark.parametrize("kind", VARIANTS)
def test_read_osim_gives_the_original_joint_tree(variants, kind):
    """The reader resolves every frame to the original's body and pose, puts the joints in tree
    order (parents first) and keeps OpenSim's CoordinateSet order (the file's joint order)."""
    original, variant = read_osim(MODEL), read_osim(variants[kind])
    by_name = {j.name: j for j in variant.joints}
    for joint in original.joints:
        mine = by_name[joint.name]
        assert (mine.parent, mine.child) == (joint.parent, joint.child), joint.name
        for a, b in ((mine.parent_offset, joint.parent_offset), (mine.child_offset, joint.child_offset)):
            np.testing.assert_array_equal(a.R, b.R, err_msg=joint.name)
            np.testing.assert_array_equal(a.p, b.p, err_msg=joint.name)
    _assert_tree_order(variant.joints)
    in_file = [c.get("name") for c in ET.parse(variants[kind]).iter("Coordinate")]
    assert [c.name for c in variant.coordinates] == in_file
    rng = random.Random(3)
    values = {c.name: rng.uniform(-0.6, 0.6) for c in original.coordinates}
    reference, poses = _poses_of(MODEL, values), _poses_of(variants[kind], values)
    for body, (R, p) in reference.items():
        np.testing.assert_array_equal(poses[body][0], R, err_msg=body)
        np.testing.assert_array_equal(poses[body][1], p, err_msg=body)


def test_knees_of_a_sidecar_in_file_order_are_found(tmp_path, own_cache):
    """A sidecar whose joints are listed out of tree order (written by another tool, or before the
    reader sorted them) is walked in tree order: the same knees as the original's."""
    kmodel = load_model(str(MODEL), brace=False, geometry=False)
    sidecar = json.loads(json.dumps(kmodel.sidecar))
    shuffled = dict(sidecar, joints=sidecar["joints"][::-1])
    assert find_knees(shuffled) == find_knees(sidecar)
    assert set(find_knees(sidecar)) == {"r", "l"}


@pytest.mark.parametrize("kind", VARIANTS)
def test_loaded_model_has_the_original_body_poses_and_knees(variants, kind, own_cache):
    """The imported Pinocchio model: every body's pose at random coordinates, the knees found by
    structure, and the total mass (the platform, welded to ground, is not the subject's)."""
    original = load_model(str(MODEL), brace=False, geometry=False)
    variant = load_model(str(variants[kind]), brace=False, geometry=False)
    rng = np.random.default_rng(11)
    coords = {name: rng.uniform(-0.4, 0.4, 3) for name in original.coordinate_names}
    o0, r0, names0 = body_poses(original, coords)
    o1, r1, names1 = body_poses(variant, coords)
    index = [names1.index(n) for n in names0]
    np.testing.assert_allclose(o1[:, index], o0, rtol=0, atol=1e-12)
    np.testing.assert_allclose(r1[:, index], r0, rtol=0, atol=1e-12)
    assert set(variant.knees) == {"r", "l"}
    for side in ("r", "l"):
        mine, theirs = vars(variant.knees[side]), vars(original.knees[side])
        assert mine.keys() == theirs.keys()
        for key, value in theirs.items():
            np.testing.assert_array_equal(mine[key], value, err_msg=f"{side}: {key}")
    from pipeline.inverse_dynamics_tool import model_mass

    assert model_mass(variant) == pytest.approx(model_mass(original), abs=1e-9)


def _unloader_id(model, folder, name):
    out = folder / f"{name}.sto"
    assert main(["-q", "id", str(model), str(folder / "subject01_walk1_ik.mot"), str(folder / "subject01_walk1_grf.xml"),
                 "-o", str(out)]) == 0
    return read_storage(out)


@pytest.fixture(scope="module")
def trial(tmp_path_factory):
    return copy_trial(tmp_path_factory.mktemp("trial"))


@pytest.fixture(scope="module")
def original_id(trial, cache):
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("UNLOADER_CACHE_DIR", str(cache))
        return _unloader_id(MODEL, trial, "original")


@pytest.mark.parametrize("kind", VARIANTS)
def test_unloader_id_is_the_originals(variants, kind, trial, original_id, own_cache):
    """``unloader id`` on each variant: the original model's generalized forces, every column
    exactly (no traceback, no refusal)."""
    mine = _unloader_id(variants[kind], trial, kind)
    assert sorted(mine.columns) == sorted(original_id.columns)
    np.testing.assert_array_equal(mine.time, original_id.time)
    for name in original_id.columns:
        np.testing.assert_array_equal(mine.column(name), original_id.column(name), err_msg=name)


def _opensim_id(osim, model_file, folder, monkeypatch):
    """OpenSim 4.6's InverseDynamicsTool on the walk, 6 Hz, muscles excluded (as the dataset's setup)."""
    from _opensim import opensim_inverse_dynamics

    monkeypatch.chdir(folder)
    return opensim_inverse_dynamics(osim, model_file, folder / "subject01_walk1_ik.mot", folder / "subject01_walk1_grf.xml",
                                    folder / "opensim", f"{model_file.stem}.sto", window=(0.5, 1.5), cutoff_hz=6.0)


def test_unloader_id_columns_are_opensims_for_a_reordered_joint_set(variants, trial, osim, own_cache, monkeypatch):
    """OpenSim writes the generalized forces level by level of the tree, in the CoordinateSet's
    (the file's) order within a level: with ``back`` listed first the lumbar moments come before
    the hips'. ``unloader id`` writes OpenSim's columns in OpenSim's order, and its numbers."""
    from _opensim import worst_error_percent

    model = variants["back_first"]
    reference = _opensim_id(osim, model, trial, monkeypatch)
    out = trial / "ours_back_first.sto"
    assert main(["-q", "id", str(model), str(trial / "subject01_walk1_ik.mot"), str(trial / "subject01_walk1_grf.xml"),
                 "-o", str(out), "--start", "0.5", "--end", "1.5", "--cutoff", "6"]) == 0
    mine = read_storage(out)
    assert mine.columns == reference.columns
    assert mine.columns.index("lumbar_extension_moment") < mine.columns.index("hip_flexion_r_moment")
    assert worst_error_percent(mine, reference) < 0.5


def _run(model, folder, out):
    argv = ["-q", "run", "--model", str(model), "--kinematics", str(folder / "subject01_walk1_ik.mot"),
            "--loads", str(folder / "subject01_walk1_grf.xml"), "--side", "l",
            "-o", str(folder / out), "--no-html", "--no-plots"]
    assert main(argv) == 0
    return next((folder / out).rglob("*_knee_loads.sto")).parent


def test_run_on_every_edit_at_once_is_the_originals_run(variants, trial, own_cache):
    """``unloader run`` braced on the left knee (the edited leg), no mass given (the model's: the
    platform's 200 kg not counted): every output table is the original's, value for value (the
    inverse dynamics' columns in the model's tree order: with ``back`` listed first, the lumbar
    moments before the legs')."""
    original, variant = _run(MODEL, trial, "run_original"), _run(variants["all"], trial, "run_all")
    for suffix in ("knee_loads", "inverse_dynamics", "brace_control", "unloading_per_torque"):
        a, b = (read_storage(next(d.glob(f"*_{suffix}.sto"))) for d in (original, variant))
        assert (sorted(a.columns) if suffix == "inverse_dynamics" else a.columns) == \
            (sorted(b.columns) if suffix == "inverse_dynamics" else b.columns), suffix
        np.testing.assert_array_equal(a.time, b.time)
        for name in a.columns:
            np.testing.assert_array_equal(b.column(name), a.column(name), err_msg=f"{suffix}: {name}")


@pytest.mark.parametrize("command", ["id", "import-osim"])
def test_an_unexpected_error_building_the_model_is_one_line(command, trial, tmp_path, own_cache, monkeypatch, capsys):
    """A model this code does not foresee (here: the reader raising a KeyError) ends ``id`` and
    ``import-osim`` with the one-line error ``run`` gives, exit 2, no traceback."""
    import pipeline.model.urdf as urdf

    def broken(path):
        raise KeyError("toes_l")

    monkeypatch.setattr(urdf, "read_osim", broken)
    model = tmp_path / "fresh.osim"  # content of its own: the import cache (keyed by content) has no copy
    model.write_bytes(MODEL.read_bytes() + f"<!-- {command} {tmp_path.name} -->\n".encode())
    argv = (["id", str(model), str(trial / "subject01_walk1_ik.mot"), str(trial / "subject01_walk1_grf.xml"),
             "-o", str(tmp_path / "x.sto")] if command == "id" else ["import-osim", str(model), "-o", str(tmp_path / "out")])
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err
    lines = [line for line in err.splitlines() if line.startswith("unloader: error:")]
    assert lines == [f"unloader: error: {model}: cannot build the model: KeyError 'toes_l'"]


def test_opensim3_bodyset_out_of_tree_order_is_the_original(tmp_path):
    """OpenSim 3 files nest each joint in its child body, so the BodySet's order is the joint order:
    walk_armless (Version 30000) with its bodies after ground listed in reverse reads as the
    original (every body's pose at random coordinates; the coordinates in the file's order)."""
    source = MODEL.parents[1] / "walk_armless" / "subject_walk_armless_18musc.osim"
    tree = ET.parse(source)
    bodies = tree.getroot().find("Model/BodySet/objects")
    items = list(bodies)
    ground = [b for b in items if b.get("name") == "ground"]
    rest = [b for b in items if b.get("name") != "ground"][::-1]
    for item in items:
        bodies.remove(item)
    bodies.extend(ground + rest)
    reversed_model = tmp_path / "armless_bodies_reversed.osim"
    tree.write(reversed_model, encoding="utf-8", xml_declaration=True)
    _assert_tree_order(read_osim(reversed_model).joints)
    rng = random.Random(5)
    values = {c.name: rng.uniform(-0.6, 0.6) for c in read_osim(source).coordinates}
    reference, poses = _poses_of(source, values), _poses_of(reversed_model, values)
    assert len(reference) == 15
    for body, (R, p) in reference.items():
        np.testing.assert_array_equal(poses[body][0], R, err_msg=body)
        np.testing.assert_array_equal(poses[body][1], p, err_msg=body)
    in_file = [c.get("name") for c in ET.parse(reversed_model).iter("Coordinate")]
    assert [c.name for c in read_osim(reversed_model).coordinates] == in_file
