"""Batch bakes over many workers: a local process pool, or Ray tasks on a cluster.

Each task bakes one clip of one model (``sinew.bake``) and becomes one ``.npz`` file in
``out_dir`` with the arrays ``times``, ``positions``, ``normals`` (when the model has them)
and ``joints``. The ``.npz`` files are written deterministically (fixed zip timestamps,
sorted members, no compression), so the same task gives the same bytes on any backend.

A task is a dict::

    {"model": "Fox.glb", "clip": "Walk", "fps": 30, "skin": "lbs"}
    {"model": "CesiumMan.glb", "times": [0.0, 0.5, 1.0], "name": "man_three"}

(``clip``: name or index, default the first; ``times`` or ``fps``, default the clip's key
times; ``skin``: ``"lbs"`` or ``"dqs"``; ``name``: the output file's stem.)

Models are loaded once by the driver and shipped to the workers pickled (by their bytes), so
workers need no access to the files. A failed task is retried once; failures are reported
(``BakeReport.failed``) and never stop the other tasks.

Command line: ``python -m sinew.distributed TASKS.json [-o OUT_DIR] [--backend ray]``.
"""

from __future__ import annotations

import argparse
import io
import json
import os
import re
import sys
import time
import zipfile
from concurrent.futures import Future, ProcessPoolExecutor, wait, FIRST_COMPLETED
from dataclasses import dataclass, field
from typing import Any, Iterable, Optional, Sequence, Union

import numpy as np

__all__ = ["BakeReport", "bake_many", "bake_task", "npz_bytes", "main"]

Task = dict


@dataclass
class BakeReport:
    """What :func:`bake_many` did: the files written, and the tasks that failed (index, task,
    error message, attempts)."""

    written: list[str] = field(default_factory=list)
    failed: list[dict] = field(default_factory=list)
    seconds: float = 0.0

    @property
    def ok(self) -> bool:
        """True when every task was written."""
        return not self.failed

    def to_dict(self) -> dict:
        """As a JSON-ready dict."""
        return {"written": self.written, "failed": self.failed, "seconds": self.seconds}


def npz_bytes(arrays: dict[str, np.ndarray]) -> bytes:
    """An ``.npz`` (readable by ``numpy.load``) of ``arrays``, byte-for-byte deterministic."""
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", compression=zipfile.ZIP_STORED) as z:
        for key in sorted(arrays):
            info = zipfile.ZipInfo(key + ".npy", date_time=(1980, 1, 1, 0, 0, 0))
            info.external_attr = 0o644 << 16
            member = io.BytesIO()
            np.lib.format.write_array(member, np.ascontiguousarray(arrays[key]), allow_pickle=False)
            z.writestr(info, member.getvalue())
    return buf.getvalue()


def _check_task(i: int, task: Any) -> Task:
    if not isinstance(task, dict):
        raise TypeError(f"task {i}: expected a dict, got {type(task).__name__}")
    if "model" not in task:
        raise ValueError(f"task {i}: missing \"model\"")
    unknown = set(task) - {"model", "clip", "times", "fps", "skin", "name"}
    if unknown:
        raise ValueError(f"task {i}: unknown keys {sorted(unknown)}")
    return task


def _out_name(i: int, task: Task) -> str:
    if task.get("name"):
        stem = str(task["name"])
    else:
        model = os.path.splitext(os.path.basename(str(task["model"])))[0]
        clip = task.get("clip")
        stem = f"{i:04d}_{model}_{'default' if clip is None else clip}_{task.get('skin', 'lbs')}"
    return re.sub(r"[^A-Za-z0-9._-]+", "_", stem) + ".npz"


def bake_task(model: Any, task: Task) -> bytes:
    """Bakes one task on an already loaded ``sinew.Model`` and returns its ``.npz`` bytes."""
    import sinew

    r = sinew.bake(
        model,
        task.get("clip"),
        task.get("times"),
        fps=task.get("fps"),
        skin=task.get("skin", "lbs"),
    )
    arrays = {"times": r["times"], "positions": r["positions"], "joints": r["joints"]}
    if r["normals"] is not None:
        arrays["normals"] = r["normals"]
    return npz_bytes(arrays)


class _Progress:
    """A one-line progress bar on stderr (no dependency)."""

    def __init__(self, total: int, enabled: bool, stream: Any = None) -> None:
        self.total, self.done, self.failed = total, 0, 0
        self.enabled = enabled
        self.stream = stream or sys.stderr
        self.t0 = time.monotonic()
        self.draw()

    def draw(self, end: str = "") -> None:
        if not self.enabled:
            return
        width = 30
        filled = width * self.done // max(self.total, 1)
        bar = "#" * filled + "-" * (width - filled)
        self.stream.write(
            f"\rbake_many [{bar}] {self.done}/{self.total}"
            f" ({self.failed} failed) {time.monotonic() - self.t0:.1f}s{end}"
        )
        self.stream.flush()

    def step(self, failed: bool) -> None:
        self.done += 1
        self.failed += int(failed)
        self.draw()

    def close(self) -> None:
        self.draw("\n")


def _load_models(tasks: Sequence[Task]) -> dict[str, Union[Any, BaseException]]:
    """Each distinct model path loaded once (twice on failure: the retry), or its error."""
    import sinew

    models: dict[str, Union[Any, BaseException]] = {}
    for t in tasks:
        path = os.fspath(t["model"])
        if path in models:
            continue
        err: Optional[BaseException] = None
        for _ in range(2):
            try:
                models[path] = sinew.Model.from_gltf(path)
                break
            except Exception as e:  # noqa: BLE001 - reported per task
                err = e
        else:
            models[path] = err  # type: ignore[assignment]
    return models


def _error_text(e: BaseException) -> str:
    return f"{type(e).__name__}: {e}"


def bake_many(
    tasks: Iterable[Task],
    out_dir: Union[str, os.PathLike],
    backend: str = "local",
    *,
    workers: Optional[int] = None,
    retries: int = 1,
    progress: bool = True,
    address: Optional[str] = None,
) -> BakeReport:
    """Bakes every task into ``out_dir`` (created if needed) and reports what was written and
    what failed.

    ``backend="local"`` runs a process pool of ``workers`` processes (default: the CPU count);
    ``backend="ray"`` runs one Ray task per bake, on the cluster ``ray.init(address=address)``
    connects to (a local one when there is none), or on the one already initialised. A task
    that raises is retried ``retries`` times; a task whose model cannot be loaded fails
    without reaching a worker. The other tasks' outputs are written either way.
    """
    if backend not in ("local", "ray"):
        raise ValueError(f"backend must be \"local\" or \"ray\", got {backend!r}")
    tasks = [_check_task(i, t) for i, t in enumerate(tasks)]
    os.makedirs(out_dir, exist_ok=True)
    t0 = time.monotonic()
    report = BakeReport()
    bar = _Progress(len(tasks), progress)
    models = _load_models(tasks)

    if backend == "local":
        runner: _Runner = _LocalRunner(workers)
    else:
        runner = _RayRunner(address)

    attempts = [0] * len(tasks)
    pending: dict[Any, int] = {}
    results: dict[int, bytes] = {}
    errors: dict[int, str] = {}

    def submit(i: int) -> None:
        attempts[i] += 1
        pending[runner.submit(models[os.fspath(tasks[i]["model"])], tasks[i])] = i

    try:
        for i, t in enumerate(tasks):
            m = models[os.fspath(t["model"])]
            if isinstance(m, BaseException):
                attempts[i] = 2
                errors[i] = _error_text(m)
                bar.step(failed=True)
            else:
                submit(i)
        while pending:
            for handle, outcome in runner.wait(list(pending)):
                i = pending.pop(handle)
                if isinstance(outcome, BaseException):
                    if attempts[i] <= retries:
                        submit(i)
                        continue
                    errors[i] = _error_text(outcome)
                    bar.step(failed=True)
                else:
                    results[i] = outcome
                    path = os.path.join(os.fspath(out_dir), _out_name(i, tasks[i]))
                    with open(path, "wb") as f:
                        f.write(outcome)
                    bar.step(failed=False)
    finally:
        runner.close()
        bar.close()

    for i in range(len(tasks)):
        if i in results:
            report.written.append(os.path.join(os.fspath(out_dir), _out_name(i, tasks[i])))
        elif i in errors:
            report.failed.append(
                {"index": i, "task": tasks[i], "error": errors[i], "attempts": attempts[i]}
            )
    report.seconds = time.monotonic() - t0
    return report


class _Runner:
    def submit(self, model: Any, task: Task) -> Any:
        raise NotImplementedError

    def wait(self, handles: list) -> list[tuple[Any, Union[bytes, BaseException]]]:
        raise NotImplementedError

    def close(self) -> None:
        pass


class _LocalRunner(_Runner):
    """A process pool (spawned processes: the parent's Rust threads are not forked)."""

    def __init__(self, workers: Optional[int]) -> None:
        import multiprocessing

        self.pool = ProcessPoolExecutor(
            max_workers=workers or os.cpu_count() or 1,
            mp_context=multiprocessing.get_context("spawn"),
        )

    def submit(self, model: Any, task: Task) -> Future:
        return self.pool.submit(bake_task, model, task)

    def wait(self, handles: list) -> list:
        done, _ = wait(handles, return_when=FIRST_COMPLETED)
        out = []
        for f in done:
            e = f.exception()
            out.append((f, e if e is not None else f.result()))
        return out

    def close(self) -> None:
        self.pool.shutdown(wait=True, cancel_futures=True)


class _RayRunner(_Runner):
    """One Ray task per bake; each model is put in the object store once."""

    def __init__(self, address: Optional[str]) -> None:
        import ray

        self.ray = ray
        if not ray.is_initialized():
            ray.init(address=address)
        self.remote = ray.remote(max_retries=0)(bake_task)
        self.refs: dict[int, Any] = {}

    def submit(self, model: Any, task: Task) -> Any:
        ref = self.refs.get(id(model))
        if ref is None:
            ref = self.refs[id(model)] = self.ray.put(model)
        return self.remote.remote(ref, task)

    def wait(self, handles: list) -> list:
        done, _ = self.ray.wait(handles, num_returns=1)
        out = []
        for r in done:
            try:
                out.append((r, self.ray.get(r)))
            except Exception as e:  # noqa: BLE001 - a task error, reported by the driver
                cause = getattr(e, "cause", None)
                out.append((r, cause if isinstance(cause, BaseException) else e))
        return out


def main(argv: Optional[Sequence[str]] = None) -> int:
    """``python -m sinew.distributed TASKS.json``: bakes the tasks (a JSON list, or an object
    with ``tasks`` and optionally ``out_dir``), prints the report as JSON, exits 1 when a task
    failed."""
    p = argparse.ArgumentParser(prog="python -m sinew.distributed", description=main.__doc__)
    p.add_argument("tasks", help="JSON file: a list of tasks or {\"tasks\": [...], \"out_dir\": ...}")
    p.add_argument("-o", "--out-dir", help="output folder (default: the file's out_dir, else ./baked)")
    p.add_argument("--backend", choices=["local", "ray"], default="local")
    p.add_argument("--workers", type=int, help="local backend: worker processes")
    p.add_argument("--address", help="ray backend: cluster address (default: RAY_ADDRESS or a local cluster)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    a = p.parse_args(argv)
    with open(a.tasks, encoding="utf-8") as f:
        doc = json.load(f)
    tasks = doc["tasks"] if isinstance(doc, dict) else doc
    out_dir = a.out_dir or (doc.get("out_dir") if isinstance(doc, dict) else None) or "baked"
    report = bake_many(
        tasks, out_dir, a.backend, workers=a.workers, address=a.address, progress=not a.quiet
    )
    json.dump(report.to_dict(), sys.stdout, indent=1)
    sys.stdout.write("\n")
    return 0 if report.ok else 1


if __name__ == "__main__":
    sys.exit(main())
