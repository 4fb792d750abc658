"""Benchmark: sinew.bake of Fox (Survey, 1,000 frames) against the `sinew bake` CLI baking the
same frames, in the same run, medians of N alternating repetitions.

Usage (release builds of both; run under the bench lock):
    flock /work/bench.lock python crates/sinew-py/bench/bake_vs_cli.py --cli target/release/sinew

Reported, as medians of alternating runs in one process:
- cli: `sinew bake MODEL --clip Survey --times T1,...,T1000 --format glb` as a subprocess
  (process start, load, the bake loop, writing the .glb);
- py end to end: Model.from_gltf + sinew.bake + np.save of the positions;
- py bake only: sinew.bake on an already loaded model.
The Python overhead is (py / cli - 1); negative means the Python path was faster.
"""

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time

import numpy as np

import sinew


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("--cli", required=True)
    p.add_argument("--model", default=os.path.join(os.environ.get("SINEW_SHARED", "../shared"), "gltf/Fox/Fox.glb"))
    p.add_argument("--frames", type=int, default=1000)
    p.add_argument("--reps", type=int, default=7)
    p.add_argument("--skin", default="lbs")
    a = p.parse_args()

    model = sinew.Model.from_gltf(a.model)
    survey = model.clips[0]
    times = np.linspace(survey["start"], survey["end"], a.frames, dtype=np.float32)
    times_arg = ",".join(repr(float(t)) for t in times)
    tmp = tempfile.mkdtemp()
    glb = os.path.join(tmp, "out.glb")
    npy = os.path.join(tmp, "out.npy")
    cli_t, py_t, loop_t = [], [], []
    for _ in range(a.reps):
        t0 = time.perf_counter()
        subprocess.run(
            [a.cli, "bake", a.model, "--clip", survey["name"], "--times", times_arg,
             "--skin", a.skin, "--format", "glb", "-o", glb],
            check=True, capture_output=True,
        )
        cli_t.append(time.perf_counter() - t0)

        t0 = time.perf_counter()
        m = sinew.Model.from_gltf(a.model)
        r = sinew.bake(m, survey["name"], times, skin=a.skin)
        np.save(npy, r["positions"])
        py_t.append(time.perf_counter() - t0)

        t0 = time.perf_counter()
        sinew.bake(model, survey["name"], times, skin=a.skin)
        loop_t.append(time.perf_counter() - t0)

    c, pyt, lp = statistics.median(cli_t), statistics.median(py_t), statistics.median(loop_t)
    print(f"frames {a.frames}, reps {a.reps}, skin {a.skin}, model {os.path.basename(a.model)}")
    print(f"cli  bake (subprocess, load+bake+glb) median {c * 1e3:8.2f} ms")
    print(f"py   from_gltf+bake+np.save           median {pyt * 1e3:8.2f} ms  ratio py/cli {pyt / c:.3f}")
    print(f"py   bake only (loaded model)         median {lp * 1e3:8.2f} ms  ratio py/cli {lp / c:.3f}")
    sys.stdout.flush()


if __name__ == "__main__":
    main()
