"""sinew.distributed.bake_many: the same bytes from a process pool and from Ray tasks, a bad
task reported without losing the others, and the `python -m sinew.distributed` entry."""

import json
import os
import subprocess
import sys

import numpy as np
import pytest

import sinew
from sinew.distributed import bake_many, npz_bytes


def tasks(gltf_dir):
    fox = str(gltf_dir / "Fox" / "Fox.glb")
    man = str(gltf_dir / "CesiumMan" / "CesiumMan.glb")
    fig = str(gltf_dir / "RiggedFigure" / "RiggedFigure.glb")
    sphere = str(gltf_dir / "AnimatedMorphSphere" / "AnimatedMorphSphere.gltf")
    out = []
    for clip in ("Survey", "Walk", "Run"):
        for skin, fps in (("lbs", 8), ("dqs", 8), ("lbs", 3)):
            out.append({"model": fox, "clip": clip, "fps": fps, "skin": skin})
    for m in (man, fig):
        for skin in ("lbs", "dqs"):
            for fps in (5, 9):
                out.append({"model": m, "fps": fps, "skin": skin})
    out.append({"model": fox, "clip": 1, "times": [0.0, 0.25, 0.5], "name": "fox walk three"})
    out.append({"model": sphere, "fps": 2})
    out.append({"model": sphere, "times": [1.0, 3.5]})
    out.append({"model": str(gltf_dir / "missing" / "Nope.glb"), "fps": 4})  # the bad task
    out.append({"model": fox, "clip": "Dance", "fps": 4})  # fails in the worker, retried
    return out


def check_report(report, all_tasks, out_dir):
    bad = {i for i, t in enumerate(all_tasks) if "missing" in t["model"] or t.get("clip") == "Dance"}
    assert {f["index"] for f in report.failed} == bad
    for f in report.failed:
        assert f["attempts"] == 2
    missing = next(f for f in report.failed if "missing" in f["task"]["model"])
    assert missing["error"].startswith("FileNotFoundError") and "Nope.glb" in missing["error"]
    dance = next(f for f in report.failed if f["task"].get("clip") == "Dance")
    assert "no clip" in dance["error"] and "Dance" in dance["error"]
    assert len(report.written) == len(all_tasks) - 2 >= 20
    assert sorted(os.listdir(out_dir)) == sorted(os.path.basename(p) for p in report.written)


def test_bake_many_local_and_ray_give_the_same_bytes(gltf_dir, tmp_path):
    ray = pytest.importorskip("ray")
    all_tasks = tasks(gltf_dir)
    local_dir, ray_dir = tmp_path / "local", tmp_path / "ray"
    r1 = bake_many(all_tasks, local_dir, backend="local", workers=2, progress=False)
    check_report(r1, all_tasks, local_dir)
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    try:
        r2 = bake_many(all_tasks, ray_dir, backend="ray", progress=False)
    finally:
        ray.shutdown()
    check_report(r2, all_tasks, ray_dir)
    names = sorted(os.listdir(local_dir))
    assert names == sorted(os.listdir(ray_dir))
    for n in names:
        assert (local_dir / n).read_bytes() == (ray_dir / n).read_bytes(), n
    # The files hold exactly what sinew.bake returns.
    i = 3
    t = all_tasks[i]
    path = next(p for p in r1.written if os.path.basename(p).startswith(f"{i:04d}_"))
    with np.load(path) as z:
        ref = sinew.bake(sinew.Model.from_gltf(t["model"]), t["clip"], fps=t["fps"], skin=t["skin"])
        assert sorted(z.files) == sorted(k for k in ("joints", "normals", "positions", "times") if ref[k] is not None)
        for k in z.files:
            np.testing.assert_array_equal(z[k], ref[k])
    assert os.path.exists(local_dir / "fox_walk_three.npz")


def test_npz_bytes_is_deterministic_and_loadable(tmp_path):
    a = {"b": np.arange(6, dtype=np.float32).reshape(2, 3), "a": np.ones(2)}
    x, y = npz_bytes(a), npz_bytes(dict(reversed(list(a.items()))))
    assert x == y
    p = tmp_path / "x.npz"
    p.write_bytes(x)
    with np.load(p) as z:
        np.testing.assert_array_equal(z["b"], a["b"])


def test_module_entry_point(gltf_dir, tmp_path):
    fox = str(gltf_dir / "Fox" / "Fox.glb")
    spec = {
        "out_dir": str(tmp_path / "out"),
        "tasks": [
            {"model": fox, "clip": "Walk", "fps": 4},
            {"model": str(tmp_path / "absent.glb")},
        ],
    }
    f = tmp_path / "tasks.json"
    f.write_text(json.dumps(spec))
    p = subprocess.run(
        [sys.executable, "-m", "sinew.distributed", str(f), "--workers", "1", "--quiet"],
        capture_output=True, text=True,
    )
    assert p.returncode == 1, p.stderr
    rep = json.loads(p.stdout)
    assert len(rep["written"]) == 1 and os.path.exists(rep["written"][0])
    assert len(rep["failed"]) == 1 and "absent.glb" in rep["failed"][0]["error"]
    with pytest.raises(ValueError, match="backend must be"):
        bake_many([], tmp_path / "x", backend="dask")
