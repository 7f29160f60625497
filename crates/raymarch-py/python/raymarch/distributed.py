"""An animation's frames as Dask tasks.

``render_frames(scene_or_path, frames, out_pattern, client)`` renders each
frame as one task on a ``dask.distributed.Client``. Each worker writes its
frame atomically: into a staging folder beside the output, then renamed
into place, so an output path holds a whole frame or nothing. A task
whose output already exists does not render, so a frame finished by a
worker that died before reporting is not rendered again; failed tasks are
retried (``retries``) and reported.

Where the files are: outputs are written by the workers, so
``out_pattern`` must name storage that every worker and the client share
(a network file system, or one machine's disk with a ``LocalCluster``).
The scene travels with each task (its text, a few kilobytes); its mesh
files are read from the scene's directory, which must be shared too, or,
with ``files="ship"``, travel with the task and are unpacked on the worker.

Needs the ``distributed`` extra: ``pip install ./crates/raymarch-py[distributed]``.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import socket
import tempfile
import time
import uuid
from dataclasses import dataclass, field
from typing import Any, Dict, Iterable, List, Mapping, Optional, Tuple, Union

from . import Scene, _raymarch, load

__all__ = ["render_frames", "FramesReport"]


@dataclass
class FramesReport:
    """What ``render_frames`` did, frame by frame."""

    #: frame -> output path, rendered by this call.
    rendered: Dict[int, str] = field(default_factory=dict)
    #: frame -> output path, there before the call (not rendered again).
    skipped: Dict[int, str] = field(default_factory=dict)
    #: frame -> the error, after its retries.
    failed: Dict[int, str] = field(default_factory=dict)
    #: frame -> (worker, seconds) of the rendering task.
    workers: Dict[int, Tuple[str, float]] = field(default_factory=dict)
    #: wall-clock seconds of the whole call.
    seconds: float = 0.0

    @property
    def ok(self) -> bool:
        """True when no frame failed."""
        return not self.failed


def _frame_list(frames: Union[str, int, Iterable[int]]) -> List[int]:
    if isinstance(frames, str):
        a, b = _raymarch.parse_frames(frames)
        return list(range(a, b + 1))
    if isinstance(frames, int):
        return [frames]
    out = [int(f) for f in frames]
    if not out:
        raise ValueError("frames: no frame to render")
    if len(set(out)) != len(out):
        raise ValueError("frames: a frame is listed twice")
    return out


def _mesh_paths(node: Any, out: List[str]) -> None:
    if isinstance(node, dict):
        for k, v in node.items():
            if k == "mesh" and isinstance(v, dict) and isinstance(v.get("path"), str):
                out.append(v["path"])
            else:
                _mesh_paths(v, out)
    elif isinstance(node, list):
        for v in node:
            _mesh_paths(v, out)


def _pack(scene: Scene) -> Dict[str, Any]:
    """The scene with its mesh files, to travel with a task."""
    paths: List[str] = []
    _mesh_paths(scene.to_dict()["root"], paths)
    files = {}
    for p in sorted(set(paths)):
        full = os.path.join(scene.base_dir, p)
        with open(full, "rb") as f:
            files[p] = f.read()
    return {"text": scene.json(), "files": files, "allow": scene._allow}


def _unpack(packed: Dict[str, Any]) -> Scene:
    """The scene on a worker: its files unpacked once per content."""
    digest = hashlib.sha256(packed["text"].encode())
    for name in sorted(packed["files"]):
        digest.update(name.encode())
        digest.update(packed["files"][name])
    base = os.path.join(tempfile.gettempdir(), f"raymarch-scene-{digest.hexdigest()[:16]}")
    if not os.path.isdir(base):
        staging = f"{base}.{uuid.uuid4().hex}"
        for name, data in packed["files"].items():
            path = os.path.join(staging, name)
            os.makedirs(os.path.dirname(path), exist_ok=True)
            with open(path, "wb") as f:
                f.write(data)
        os.makedirs(staging, exist_ok=True)
        try:
            os.rename(staging, base)
        except OSError:  # another task unpacked it first
            shutil.rmtree(staging, ignore_errors=True)
    return Scene._wrap(_raymarch.parse_scene(packed["text"], base, True), True)


def _staging(path: str, run: str) -> str:
    return os.path.join(os.path.dirname(os.path.abspath(path)), f".raymarch-frames-{run}")


def _render_task(scene: Any, frame: int, path: str, run: str, options: Mapping[str, Any]) -> Tuple[str, str, float]:
    """One frame, on a worker: skipped if its output exists, else rendered
    into the staging folder and renamed into place."""
    if os.path.exists(path):
        return ("exists", socket.gethostname(), 0.0)
    if isinstance(scene, dict):
        scene = _unpack(scene)
    start = time.perf_counter()
    image = scene.render(frame=frame, **options)
    staging = _staging(path, run)
    os.makedirs(staging, exist_ok=True)
    ext = os.path.splitext(path)[1] or ".png"
    tmp = os.path.join(staging, f"{frame}.{uuid.uuid4().hex}{ext}")
    image.save(tmp)
    os.replace(tmp, path)
    try:
        from distributed import get_worker

        who = get_worker().address
    except (ImportError, ValueError):
        who = socket.gethostname()
    return ("rendered", who, time.perf_counter() - start)


def render_frames(scene_or_path: Union[Scene, str, os.PathLike], frames: Union[str, int, Iterable[int]],
                  out_pattern: str, client: Any, *, fps: float = 24.0, width: Optional[int] = None,
                  height: Optional[int] = None, samples: Optional[int] = None, backend: str = "cpu",
                  threads: int = 0, overwrite: bool = False, retries: int = 2,
                  files: str = "shared") -> FramesReport:
    """Renders frames of an animation as Dask tasks on ``client``.

    ``frames`` is ``"A..B"`` (both included, as ``--frames``), a frame
    number, or any iterable of them; frame i is at time i / ``fps``.
    ``out_pattern`` holds ``%d`` or ``%04d`` (``"out/frame_%04d.png"``).
    ``width``, ``height``, ``samples``, ``backend`` and ``threads`` are
    those of ``Scene.render`` (the workers' backend: ``"cpu"`` by default).

    A frame whose output exists is not rendered (it is reported as
    skipped) unless ``overwrite``, which removes those outputs first.
    ``retries`` is how often a task that raised is tried again; a task on a
    worker that died is run again by Dask (its scheduler's
    ``allowed-failures``). ``files="shared"`` reads meshes from the scene's
    directory on the workers; ``files="ship"`` sends them with each task.

    Returns a :class:`FramesReport`; it raises only for bad arguments.
    """
    from distributed import as_completed

    start = time.perf_counter()
    scene = scene_or_path if isinstance(scene_or_path, Scene) else load(scene_or_path)
    frame_list = _frame_list(frames)
    if backend not in ("cpu", "gpu", "auto"):
        raise ValueError(f'backend: expected "cpu", "gpu" or "auto", got {backend!r}')
    if files not in ("shared", "ship"):
        raise ValueError(f'files: expected "shared" or "ship", got {files!r}')
    paths = {i: os.path.abspath(_raymarch.frame_path(os.fspath(out_pattern), i)) for i in frame_list}
    for p in set(os.path.dirname(p) for p in paths.values()):
        if not os.path.isdir(p):
            raise ValueError(f"cannot write {out_pattern}: directory {p} does not exist")
    options = {"fps": fps, "width": width, "height": height, "samples": samples,
               "backend": backend, "threads": threads}
    # Bad settings fail here, once, not in every task.
    scene._data.settings(width, height, samples, None, frame_list[0], fps)
    report = FramesReport()
    todo = []
    for i in frame_list:
        if os.path.exists(paths[i]):
            if overwrite:
                os.remove(paths[i])
            else:
                report.skipped[i] = paths[i]
                continue
        todo.append(i)
    run = uuid.uuid4().hex[:12]
    payload: Any = _pack(scene) if files == "ship" else scene
    futures = {}
    for i in todo:
        f = client.submit(_render_task, payload, i, paths[i], run, options,
                          key=f"raymarch-frame-{run}-{i}", retries=retries, pure=False)
        futures[f.key] = (i, f)
    try:
        for f in as_completed([f for _, f in futures.values()]):
            i = futures[f.key][0]
            if f.status == "finished":
                _, who, seconds = f.result()
                report.rendered[i] = paths[i]
                report.workers[i] = (who, seconds)
            else:
                try:
                    e = f.exception()
                    report.failed[i] = f"{type(e).__name__}: {e}"
                except Exception as e:  # the future was cancelled or lost
                    report.failed[i] = f"{type(e).__name__}: {e}"
    finally:
        for d in set(_staging(p, run) for p in paths.values()):
            shutil.rmtree(d, ignore_errors=True)
    report.seconds = time.perf_counter() - start
    return report
