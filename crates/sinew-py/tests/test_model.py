"""sinew.Model and sinew.Instance against the glTF file and against sinew.bake."""

import math
import pickle

import numpy as np
import pytest

import sinew
from conftest import glb_json


def test_model_skeleton_matches_the_file(fox, fox_path):
    doc = glb_json(fox_path)
    nodes = doc["nodes"]
    # Every node is a joint; names and parents as the file says.
    assert fox.joint_count == len(nodes)
    by_name = {n.get("name"): i for i, n in enumerate(nodes)}
    parent_of = {}
    for i, n in enumerate(nodes):
        for c in n.get("children", []):
            parent_of[c] = i
    names, parents = fox.joint_names, fox.parents
    assert len(names) == len(parents) == len(nodes)
    # Sinew may reorder joints (parents first): compare through the names.
    for j, name in enumerate(names):
        node = by_name[name]
        p = parents[j]
        if node in parent_of:
            assert p >= 0 and names[p] == nodes[parent_of[node]].get("name")
        else:
            assert p == -1


def test_model_clips_have_the_files_durations(fox, fox_path):
    doc = glb_json(fox_path)
    acc = doc["accessors"]
    expect = {}
    for a in doc["animations"]:
        ins = [acc[s["input"]] for s in a["samplers"]]
        expect[a["name"]] = (min(x["min"][0] for x in ins), max(x["max"][0] for x in ins))
    assert fox.clip_names == [a["name"] for a in doc["animations"]] == ["Survey", "Walk", "Run"]
    for c in fox.clips:
        lo, hi = expect[c["name"]]
        assert c["start"] == pytest.approx(lo, abs=1e-6)
        assert c["end"] == pytest.approx(hi, abs=1e-6)
        assert c["duration"] == pytest.approx(hi - lo, abs=1e-6)


def test_model_meshes(fox, fox_path):
    doc = glb_json(fox_path)
    prim = doc["meshes"][0]["primitives"][0]
    count = doc["accessors"][prim["attributes"]["POSITION"]]["count"]
    (m,) = fox.meshes
    assert m["vertices"] == count == fox.vertex_count == 1728
    assert m["skinned"] and m["has_normals"] == ("NORMAL" in prim["attributes"])
    assert m["indices"].dtype == np.uint32
    if "indices" in prim:
        assert len(m["indices"]) == doc["accessors"][prim["indices"]]["count"]
        assert m["indices"].max() < count
    else:  # Fox is a triangle soup: no index buffer
        assert len(m["indices"]) == 0
    assert (m["node"], m["mesh"], m["primitive"]) == (next(i for i, n in enumerate(doc["nodes"]) if "mesh" in n), 0, 0)


def test_model_pickles_and_bakes_the_same(fox):
    back = pickle.loads(pickle.dumps(fox))
    assert back.joint_names == fox.joint_names and back.clip_names == fox.clip_names
    a = sinew.bake(fox, "Walk", [0.1, 0.3])
    b = sinew.bake(back, "Walk", [0.1, 0.3])
    assert np.array_equal(a["positions"], b["positions"])
    assert np.array_equal(a["joints"], b["joints"])


def test_model_from_bytes(fox_path):
    m = sinew.Model.from_bytes(fox_path.read_bytes(), name="Fox.glb")
    assert m.name == "Fox.glb" and m.vertex_count == 1728 and m.path is None


def test_instance_pose_equals_bake_at_the_same_time(fox):
    inst = sinew.Instance(fox, "Walk")
    inst.advance(0.25)
    assert inst.clip == "Walk"
    assert inst.clip_time == pytest.approx(0.25, abs=1e-6)
    pose = inst.pose()
    assert pose.shape == (fox.joint_count, 4, 4) and pose.dtype == np.float32
    ref = sinew.bake(fox, "Walk", [0.25])
    np.testing.assert_allclose(pose, ref["joints"][0], atol=1e-5)
    # Row-major affine matrices: last row (0, 0, 0, 1).
    np.testing.assert_array_equal(pose[:, 3, :], np.tile([0, 0, 0, 1], (fox.joint_count, 1)))
    # The deformed mesh of the instance is the bake's.
    np.testing.assert_allclose(inst.positions(0), ref["positions"][0], atol=1e-4)
    out = np.zeros_like(pose)
    assert inst.pose(out=out) is out and np.array_equal(out, pose)


def test_instance_speed_and_loop(fox):
    inst = sinew.Instance(fox, "Walk", speed=2.0)
    assert inst.speed == 2.0
    inst.advance(0.1)
    assert inst.clip_time == pytest.approx(0.2, abs=1e-6)
    inst.speed = 0.5
    inst.advance(0.2)
    assert inst.clip_time == pytest.approx(0.3, abs=1e-6)
    walk = fox.clips[1]["end"]
    inst.loop_mode = "clamp"
    inst.speed = 1.0
    inst.advance(5.0)
    assert inst.clip_time == pytest.approx(walk, abs=1e-6)
    assert inst.loop_mode == "clamp"
    inst.pause()
    assert inst.paused


def test_instance_cross_fade(fox):
    inst = sinew.Instance(fox, "Walk")
    inst.advance(0.1)
    inst.cross_fade("Run", 0.5)
    events, root = inst.advance(0.25)
    assert events == []
    assert set(root) == {"translation", "yaw"}
    assert inst.clip == "Run"
    fading = inst.fading
    assert fading is not None and fading[0] == "Walk"
    assert fading[1] == pytest.approx(0.5, abs=1e-3)
    inst.advance(0.5)
    assert inst.fading is None and inst.clip == "Run"
    inst.play(0)
    assert inst.clip == "Survey" and inst.clip_time == 0.0


def test_instance_root_motion(fox):
    inst = sinew.Instance(fox, "Walk")
    inst.set_root_motion(fox.joint_names[fox.parents.index(-1)])
    total = np.zeros(3)
    for _ in range(10):
        _, root = inst.advance(1 / 30)
        t = np.array(root["translation"])
        assert np.all(np.isfinite(t)) and t[1] == 0.0 and math.isfinite(root["yaw"])
        total += t
    inst.set_root_motion(None)
    _, root = inst.advance(0.1)
    assert root["translation"] == [0.0, 0.0, 0.0]


def test_instance_bad_input(fox):
    with pytest.raises(ValueError, match='no clip "Dance"'):
        sinew.Instance(fox, "Dance")
    inst = sinew.Instance(fox, "Walk")
    with pytest.raises(ValueError, match="dt must be finite"):
        inst.advance(float("nan"))
    with pytest.raises(ValueError, match="no clip \"7\""):
        inst.play(7)
    with pytest.raises(TypeError):
        inst.play(None)
    with pytest.raises(ValueError, match="skin must be one of"):
        inst.set_skin("xyz")
    with pytest.raises(ValueError, match="no joint named"):
        inst.set_root_motion("nope")
    with pytest.raises(ValueError, match="must have shape"):
        inst.pose(out=np.zeros((2, 4, 4), np.float32))
    with pytest.raises(TypeError, match="float32"):
        inst.pose(out=np.zeros((fox.joint_count, 4, 4), np.float64))


def test_missing_and_invalid_files(tmp_path):
    with pytest.raises(FileNotFoundError, match="nope.glb"):
        sinew.Model.from_gltf(tmp_path / "nope.glb")
    bad = tmp_path / "bad.glb"
    bad.write_bytes(b"glTF\x02\x00\x00\x00garbage")
    with pytest.raises(ValueError, match="bad.glb"):
        sinew.Model.from_gltf(bad)
