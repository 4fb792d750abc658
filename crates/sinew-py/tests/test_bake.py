"""sinew.bake against `sinew bake --format json` (the CLI binary), arrays without copies,
out= arrays, bad input."""

import json
import threading
import time

import numpy as np
import pytest

import sinew
from conftest import run_cli

CASES = [
    # (model path under gltf/, clip, CLI sampling args, bake kwargs, skin)
    ("Fox/Fox.glb", "Walk", ["--fps", "24"], {"fps": 24}, "lbs"),
    ("Fox/Fox.glb", "Run", ["--times", "0,0.1,0.37,0.9,5"], {"times": [0, 0.1, 0.37, 0.9, 5]}, "dqs"),
    ("CesiumMan/CesiumMan.glb", None, ["--fps", "10"], {"fps": 10}, "lbs"),
    ("CesiumMan/CesiumMan.glb", None, ["--fps", "10"], {"fps": 10}, "dqs"),
    ("AnimatedMorphSphere/AnimatedMorphSphere.gltf", None, ["--fps", "5"], {"fps": 5}, "lbs"),
    ("MorphStressTest/MorphStressTest.gltf", "TheWave", [], {}, "lbs"),
]


@pytest.mark.parametrize("path,clip,cli_args,kwargs,skin", CASES)
def test_bake_equals_cli(gltf_dir, cli, tmp_path, path, clip, cli_args, kwargs, skin):
    out = tmp_path / "bake.json"
    args = ["bake", str(gltf_dir / path), "--skin", skin, "--format", "json", "-o", str(out), *cli_args]
    if clip is not None:
        args += ["--clip", clip]
    run_cli(cli, *args)
    doc = json.loads(out.read_text())
    model = sinew.Model.from_gltf(gltf_dir / path)
    r = sinew.bake(model, clip, skin=skin, **kwargs)
    frames = doc["frames"]
    assert r["clip"] == (doc["clip"] or None) and r["skin"] == doc["skin"] == skin
    assert len(frames) == len(r["times"]) > 0
    np.testing.assert_array_equal(r["times"], np.array([f["time"] for f in frames], np.float32))
    # The CLI's primitives of a frame, concatenated, are the V axis.
    ref_p = np.array([np.concatenate([p["positions"] for p in f["primitives"]]) for f in frames], np.float64)
    ref_p = ref_p.reshape(len(frames), -1, 3)
    assert r["positions"].shape == ref_p.shape
    assert [(p["node"], p["mesh"], p["primitive"]) for p in r["primitives"]] == [
        (p["node"], p["mesh"], p["primitive"]) for p in frames[0]["primitives"]
    ]
    diag = np.linalg.norm(ref_p.reshape(-1, 3).max(0) - ref_p.reshape(-1, 3).min(0))
    assert diag > 0
    assert np.abs(r["positions"] - ref_p).max() <= 1e-6 * diag
    if r["normals"] is not None:
        ref_n = np.array([np.concatenate([p["normals"] for p in f["primitives"]]) for f in frames])
        assert np.abs(r["normals"] - ref_n.reshape(r["normals"].shape)).max() <= 1e-6
    assert r["joints"].shape == (len(frames), model.joint_count, 4, 4)


def test_bake_arrays_own_rusts_buffer(gltf_dir):
    man = sinew.Model.from_gltf(gltf_dir / "CesiumMan" / "CesiumMan.glb")
    r = sinew.bake(man, fps=10)
    for key in ("positions", "normals", "joints", "times"):
        a = r[key]
        assert a.dtype == np.float32 and a.flags.c_contiguous
        # numpy does not own the memory: a Rust object (rust-numpy's container of the Vec)
        # is its base, not another numpy array (no copy was made, no view of a copy either).
        assert not a.flags.owndata
        assert not isinstance(a.base, np.ndarray)
        assert type(a.base).__name__ == "PySliceContainer"
    # The memory is writeable and stays valid after the dict is gone.
    p = r["positions"]
    del r
    p[0, 0, 0] = 42.0  # writeable
    assert p[0, 0, 0] == 42.0


def test_bake_out_arrays_are_filled_in_place(fox):
    ref = sinew.bake(fox, "Run", fps=10, skin="dqs")
    t = len(ref["times"])
    out = {
        "positions": np.full((t, 1728, 3), np.nan, np.float32),
        "joints": np.full((t, fox.joint_count, 4, 4), np.nan, np.float32),
    }
    r = sinew.bake(fox, "Run", fps=10, skin="dqs", out=out)
    assert r["positions"] is out["positions"] and r["joints"] is out["joints"]
    np.testing.assert_array_equal(out["positions"], ref["positions"])
    np.testing.assert_array_equal(out["joints"], ref["joints"])
    np.testing.assert_array_equal(r["normals"], ref["normals"])
    with pytest.raises(ValueError, match=r"out\[\"positions\"\] must have shape"):
        sinew.bake(fox, "Run", fps=10, out={"positions": np.zeros((1, 1728, 3), np.float32)})
    with pytest.raises(TypeError, match="float32"):
        sinew.bake(fox, "Run", fps=10, out={"positions": np.zeros((t, 1728, 3), np.float64)})
    with pytest.raises(ValueError, match="C-contiguous"):
        big = np.zeros((t, 1728, 6), np.float32)
        sinew.bake(fox, "Run", fps=10, out={"positions": big[:, :, ::2]})
    ro = np.zeros((t, 1728, 3), np.float32)
    ro.flags.writeable = False
    with pytest.raises(ValueError, match="writeable"):
        sinew.bake(fox, "Run", fps=10, out={"positions": ro})


def test_bake_times_inputs(fox):
    a = sinew.bake(fox, "Walk", [0.0, 0.2])
    b = sinew.bake(fox, "Walk", np.array([0.0, 0.2], np.float32))
    c = sinew.bake(fox, "Walk", np.array([0.0, 0.2], np.float64))
    d = sinew.bake(fox, 1, (0.0, 0.2))
    for x in (b, c, d):
        np.testing.assert_array_equal(a["positions"], x["positions"])
    # Times are clamped to the clip's range.
    e = sinew.bake(fox, "Walk", [-1.0, 100.0])
    assert e["times"][0] == 0.0 and e["times"][1] == pytest.approx(fox.clips[1]["end"])


def test_bake_bad_input_raises_sinews_message(fox):
    with pytest.raises(ValueError, match=r'model `Fox.glb`: no clip "Dance" \(clips: \["Survey", "Walk", "Run"\]\)'):
        sinew.bake(fox, "Dance", [0.0])
    with pytest.raises(ValueError, match="time 1 is NaN, not a finite number"):
        sinew.bake(fox, "Walk", [0.0, float("nan")])
    with pytest.raises(ValueError, match="time 0 is inf"):
        sinew.bake(fox, "Walk", np.array([np.inf], np.float32))
    with pytest.raises(TypeError, match="times must be float32 or float64, got dtype int64"):
        sinew.bake(fox, "Walk", np.array([0, 1], np.int64))
    with pytest.raises(TypeError, match="float32 or float64, got dtype float16"):
        sinew.bake(fox, "Walk", np.zeros(2, np.float16))
    with pytest.raises(ValueError, match=r"times must be a 1-D array, got shape \[2, 2\]"):
        sinew.bake(fox, "Walk", np.zeros((2, 2), np.float32))
    with pytest.raises(TypeError, match="times must be a 1-D float array"):
        sinew.bake(fox, "Walk", "0.5")
    with pytest.raises(ValueError, match="fps must be positive"):
        sinew.bake(fox, "Walk", fps=0)
    with pytest.raises(ValueError, match="skin must be one of"):
        sinew.bake(fox, "Walk", [0.0], skin="cubic")
    with pytest.raises(TypeError):
        sinew.bake("Fox.glb", "Walk", [0.0])
    with pytest.raises(TypeError, match="clip must be"):
        sinew.bake(fox, 1.5, [0.0])


def test_bake_releases_the_gil(fox):
    ticks = [0]
    stop = threading.Event()

    def count():
        while not stop.is_set():
            ticks[0] += 1
            time.sleep(0.0005)

    th = threading.Thread(target=count)
    th.start()
    try:
        time.sleep(0.01)
        # A bake of a few hundred frames; while Rust works, the other thread keeps running.
        before = ticks[0]
        r = sinew.bake(fox, "Survey", fps=120, skin="dqs")
        during = ticks[0] - before
    finally:
        stop.set()
        th.join()
    assert len(r["times"]) > 300
    assert during >= 5
