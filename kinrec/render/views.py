"""Training views of one object: a turntable (rings of cameras at given elevations) or a viewing sphere.

``render_views(mesh, out)`` writes a folder that ``kinrec train`` reads as one object's views::

    out/<name>/view_000_rgb.png     colour (8-bit RGB)
    out/<name>/view_000_depth.png   depth (16-bit, millimetres, 0 = no reading), registered to colour
    out/<name>/view_000_mask.png    the object's pixels (8-bit, 255 = object)
    out/<name>/view_000_pose.json   the object's pose in this camera (BOP cam_R_m2c / cam_t_m2c, 4x4 pose)
    out/<name>/camera.json          the intrinsics (kinrec.io.rgbd format)
    out/<name>/object.json          name, category, colour (kinrec.io.datasets format)

By default the object stands on a grey turntable disc (0.3 m radius, nothing beyond it), so that
``kinrec train``'s table-top segmentation finds it in each view as in a real turntable capture;
``table=False`` renders it floating (depth only on the object).
"""

from __future__ import annotations

import contextlib
import os
import pickle
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from kinrec.errors import InputError
from kinrec.frame import Intrinsics
from kinrec.geometry import rigid_inverse
from kinrec.render.mesh import MeshModel
from kinrec.render.models import turntable
from kinrec.render.noise import KinectNoise, apply_kinect_noise
from kinrec.render.output import bop_pose, write_camera, write_json, write_rgbd_view
from kinrec.render.raycast import MeshScene, PlacedMesh, look_at


@dataclass(frozen=True)
class Viewpoint:
    """One camera of a view set: angles about the object (degrees), distance (m), camera -> world pose."""

    azimuth_deg: float
    elevation_deg: float
    distance: float
    cam_pose: np.ndarray = field(compare=False)


def ring_viewpoints(n_views: int, elevations_deg: tuple[float, ...] = (30.0, 45.0, 60.0),
                    distance: float = 0.8, target: np.ndarray = (0.0, 0.0, 0.0)) -> list[Viewpoint]:
    """Turntable rings: ``n_views`` cameras split evenly over the elevations (the first rings get
    the remainder), evenly spaced in azimuth on each ring, each ring offset by half a step from the
    previous one; all at ``distance`` from ``target`` and looking at it."""
    if n_views < 1 or not elevations_deg:
        raise ValueError("need at least one view and one elevation")
    target = np.asarray(target, dtype=np.float64)
    k = len(elevations_deg)
    counts = [n_views // k + (1 if i < n_views % k else 0) for i in range(k)]
    out = []
    for ring, (elev, count) in enumerate(zip(elevations_deg, counts)):
        for j in range(count):
            az = (360.0 * (j + 0.5 * (ring % 2)) / count) % 360.0 if count else 0.0
            a, e = np.deg2rad(az), np.deg2rad(elev)
            eye = target + distance * np.array([np.cos(e) * np.cos(a), np.cos(e) * np.sin(a), np.sin(e)])
            out.append(Viewpoint(az, float(elev), distance, look_at(eye, target)))
    return out


def sphere_viewpoints(n_views: int, distance: float = 0.8, target: np.ndarray = (0.0, 0.0, 0.0)
                      ) -> list[Viewpoint]:
    """``n_views`` cameras spread evenly over the whole sphere (Fibonacci lattice), as PCL's
    ``RenderViewsTesselatedSphere`` spreads them over an icosphere."""
    target = np.asarray(target, dtype=np.float64)
    out = []
    golden = np.pi * (3.0 - np.sqrt(5.0))
    for i in range(n_views):
        zc = 1.0 - 2.0 * (i + 0.5) / n_views
        a = (golden * i) % (2 * np.pi)
        e = np.arcsin(zc)
        eye = target + distance * np.array([np.cos(e) * np.cos(a), np.cos(e) * np.sin(a), zc])
        out.append(Viewpoint(float(np.rad2deg(a)), float(np.rad2deg(e)), distance, look_at(eye, target)))
    return out


@dataclass
class ViewSet:
    """What ``render_views`` wrote: the object folder, one stem per view, and the seconds spent:
    rendering (ray casting + noise) and writing summed over the views (views run side by side), and
    the wall-clock time of the whole set."""

    folder: Path
    stems: list[str]
    render_seconds: float
    write_seconds: float
    wall_seconds: float = 0.0


def default_render_jobs() -> int:
    """Views rendered at once: one per core, at most 4."""
    return max(1, min(4, os.cpu_count() or 1))


# From this many views on, ``jobs - 1`` worker processes share the views with this process; fewer
# views go to threads. Processes, because Open3D's ray casting and most of the noise model's numpy
# indexing hold the GIL, so threads barely overlap. A worker is a fresh interpreter
# (``kinrec.render.view_worker``; Embree's TBB state does not survive a fork): its start-up (~1-2 s
# of CPU, mostly importing Open3D) is hidden because this process renders meanwhile and every process
# takes the next free view.
PROCESS_MIN_VIEWS = 24


@dataclass(frozen=True)
class ViewJob:
    """Everything a view needs, picklable (a worker process gets it once)."""

    placed: list[PlacedMesh]
    cams: list[Viewpoint]
    intrinsics: Intrinsics
    noise: str
    noise_model: KinectNoise | None
    seed: int
    folder: Path
    ray_threads: int = 1
    """Embree threads per view (``MeshScene.render``): 1 when views run side by side, 0 (every
    core) when one view is rendered at a time."""


def render_view(job: ViewJob, scene: MeshScene, i: int) -> tuple[str, float, float]:
    """Render, add noise to and write view i of ``job`` (``scene`` built from ``job.placed``).
    Returns (stem, seconds rendering, seconds writing)."""
    cam = job.cams[i]
    t0 = time.perf_counter()
    r = scene.render(cam.cam_pose, job.intrinsics, ray_threads=job.ray_threads)
    depth, rgb = r.depth, r.rgb
    if job.noise == "kinect":
        rng = np.random.default_rng([job.seed, i])
        depth, rgb = apply_kinect_noise(depth, rgb, r.cos_incidence, rng, job.noise_model)
    t1 = time.perf_counter()
    stem = f"view_{i:03d}"
    write_rgbd_view(job.folder / stem, rgb, depth, r.instance == 1)
    pose = bop_pose(rigid_inverse(cam.cam_pose))
    pose.update(azimuth_deg=round(cam.azimuth_deg, 6), elevation_deg=cam.elevation_deg, distance=cam.distance)
    write_json(job.folder / f"{stem}_pose.json", pose)
    return stem, t1 - t0, time.perf_counter() - t1


def take_view(fd: int) -> int | None:
    """The next view number from the shared pipe ``fd`` (4-byte little-endian integers), None when
    it is empty. A pipe read of 4 bytes is atomic, so every view is taken by exactly one process."""
    data = os.read(fd, 4)
    return int.from_bytes(data, "little") if len(data) == 4 else None


def _feed_views(fd: int, n: int) -> None:
    try:  # a thread: more than a pipe's buffer (16,384 views) blocks until readers take some
        for start in range(0, n, 1024):
            os.write(fd, np.arange(start, min(n, start + 1024), dtype="<u4").tobytes())
    except OSError:
        pass  # the readers are gone (an error): nothing more to hand out
    finally:
        os.close(fd)


class _Worker:
    """One ``kinrec.render.view_worker`` process and the result lines it has printed so far."""

    def __init__(self, fd: int, log: Path) -> None:
        self.log = log
        with open(log, "wb") as err:
            self.proc = subprocess.Popen([sys.executable, "-m", "kinrec.render.view_worker", str(fd)],
                                         pass_fds=(fd,), stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=err)
        self.stdout = self.proc.stdout
        os.set_blocking(self.stdout.fileno(), False)
        self.buffer = b""
        self.results: list[tuple[int, str, float, float]] = []
        self.error: str | None = None

    def send(self, job: bytes) -> None:
        """Hand the pickled job over (a thread: the worker reads it once its imports are done)."""
        def write() -> None:
            with contextlib.suppress(OSError):  # the worker is gone: finish() says why
                self.proc.stdin.write(job)
            with contextlib.suppress(OSError):
                self.proc.stdin.close()
        threading.Thread(target=write, daemon=True).start()

    def poll(self) -> int:
        """Read what the worker printed; returns the number of views it finished since the last call."""
        before = len(self.results)
        while chunk := self.stdout.read() or b"":
            self.buffer += chunk
        *lines, self.buffer = self.buffer.split(b"\n")
        for line in lines:  # other lines (a library's message on stdout) are not ours
            text = line.decode(errors="replace")
            if text.startswith("kinrec-error "):
                self.error = text.split(" ", 1)[1]
            elif text.startswith("kinrec-view "):
                _, i, stem, t_render, t_write = text.split()
                self.results.append((int(i), stem, float(t_render), float(t_write)))
        return len(self.results) - before

    def finish(self) -> int:
        """Wait for the worker to end; raises what went wrong in it. Returns views finished since the last poll."""
        os.set_blocking(self.stdout.fileno(), True)
        self.buffer += self.stdout.read()
        self.buffer += b"\n"
        code = self.proc.wait()
        done = self.poll()
        if self.error is not None:
            raise InputError(self.error)
        if code != 0:
            tail = self.log.read_text(errors="replace").strip().splitlines()[-1:] or [f"exit code {code}"]
            raise RuntimeError(f"a render worker process failed: {tail[0]}")
        return done

    def stop(self) -> None:
        if self.proc.poll() is None:
            self.proc.kill()
        self.proc.wait()
        self.stdout.close()
        with contextlib.suppress(OSError):
            self.proc.stdin.close()


class ViewWorkers:
    """``n`` worker processes for one ``render_views`` call, startable ahead of it: a worker's
    interpreter and Open3D start-up (~1-2 s) then overlaps the caller's own (``kinrec render``
    starts them before it loads the mesh). Use as a context manager; each set serves one call."""

    def __init__(self, n: int) -> None:
        self.read_fd, self._write_fd = os.pipe()  # the view numbers, shared by every process
        self._tmp = tempfile.TemporaryDirectory(prefix="kinrec-render-")
        self.workers: list[_Worker] = []
        try:
            self.workers = [_Worker(self.read_fd, Path(self._tmp.name) / f"worker{k}.log") for k in range(n)]
        except BaseException:
            self.close()
            raise
        self.used = False

    def __enter__(self) -> ViewWorkers:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def start(self, job: ViewJob) -> None:
        """Give every worker ``job`` and put its view numbers in the pipe."""
        if self.used:
            raise RuntimeError("a ViewWorkers set serves one render_views call")
        self.used = True
        data = pickle.dumps(job, protocol=pickle.HIGHEST_PROTOCOL)
        for w in self.workers:
            w.send(data)
        write_fd, self._write_fd = self._write_fd, None
        threading.Thread(target=_feed_views, args=(write_fd, len(job.cams)), daemon=True).start()

    def close(self) -> None:
        """Stop the workers (killed if still running) and release the pipe and their logs."""
        for w in self.workers:
            w.stop()
        for fd in (self.read_fd, self._write_fd):
            if fd is not None:
                with contextlib.suppress(OSError):
                    os.close(fd)
        self.read_fd = self._write_fd = None
        self._tmp.cleanup()


def _render_in_processes(job: ViewJob, scene: MeshScene, pool: ViewWorkers,
                         progress: Callable[[int], None] | None) -> list[tuple[int, str, float, float]]:
    """Views shared by this process and the worker processes of ``pool`` through one pipe of view
    numbers: each takes the next when it is free, so the workers' start-up costs no time here. The
    caller closes ``pool``."""
    results: list[tuple[int, str, float, float]] = []
    pool.start(job)
    while (i := take_view(pool.read_fd)) is not None:
        results.append((i, *render_view(job, scene, i)))
        done = 1 + sum(w.poll() for w in pool.workers)
        if progress:
            progress(done)
    for w in pool.workers:
        done = w.finish()
        if progress and done:
            progress(done)
        results += w.results
    return sorted(results)


def _views_at_once(views: int, jobs: int) -> int:
    return min(jobs if jobs > 0 else default_render_jobs(), views)


def view_workers_for(views: int, jobs: int = 0) -> ViewWorkers | None:
    """The worker processes ``render_views(views=views, jobs=jobs)`` would use, started now (None when
    it renders in this process alone or on threads): for a caller that has other start-up to do."""
    n_jobs = _views_at_once(views, jobs)
    return ViewWorkers(n_jobs - 1) if n_jobs > 1 and views >= PROCESS_MIN_VIEWS else None


def render_views(mesh: MeshModel, out: str | Path, *, views: int = 80,
                 elevations: tuple[float, ...] | str = (30.0, 45.0, 60.0), distance: float = 0.8,
                 intrinsics: Intrinsics | None = None, noise: str = "kinect", seed: int = 0,
                 table: bool = True, noise_model: KinectNoise | None = None,
                 progress: Callable[[int], None] | None = None, jobs: int = 0,
                 workers: ViewWorkers | None = None) -> ViewSet:
    """Render a mesh's views into ``out/<mesh.name>/`` (layout: module doc), a ``kinrec train`` dataset.

    Args:
        mesh: the object (model frame: +z up, standing on z = 0).
        out: the dataset folder; the object's folder is created in it.
        views: number of views.
        elevations: ring elevations in degrees, or ``"sphere"`` for a whole viewing sphere (no table).
        distance: camera distance from the object's centre (m).
        intrinsics: the camera (default Kinect v1, 640 x 480).
        noise: ``"kinect"`` (``kinrec.render.noise``) or ``"none"`` (exact depth, rounded to mm).
        seed: the noise's random seed (view i uses seed + i): the same files on every run.
        table: stand the object on a turntable disc (``kinrec.render.models.turntable``).
        progress: called with k after k more views are written.
        jobs: views rendered at once (0: ``default_render_jobs()``): by ``jobs - 1`` worker processes
            beside this one from ``PROCESS_MIN_VIEWS`` views on, else by threads. Every view has its
            own random generator (seed, i), so the files are the same for any ``jobs``.
        workers: worker processes started ahead (``view_workers_for``), used instead of ``jobs``'
            (and closed here).

    Raises ``InputError`` for an unknown noise name or bad counts.
    """
    if noise not in ("kinect", "none"):
        raise InputError(f"--noise must be kinect or none, not {noise!r}")
    if views < 1:
        raise InputError(f"--views must be at least 1, got {views}")
    if not distance > 0:
        raise InputError(f"--distance must be positive, got {distance}")
    intr = intrinsics or Intrinsics()
    center = np.array([0.0, 0.0, mesh.height / 2])
    if isinstance(elevations, str):
        if elevations != "sphere":
            raise InputError(f"elevations must be degrees or 'sphere', not {elevations!r}")
        cams, table = sphere_viewpoints(views, distance, center), False
    else:
        cams = ring_viewpoints(views, tuple(elevations), distance, center)
    placed = [PlacedMesh(mesh, np.eye(4))]
    if table:
        placed.append(PlacedMesh(turntable(), np.eye(4)))
    scene = MeshScene(placed)
    folder = Path(out) / mesh.name
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError(f"cannot create folder ({exc.strerror or exc})", folder) from None
    write_camera(folder, intr)
    write_json(folder / "object.json", {"category": mesh.category or mesh.name, "color": mesh.color,
                                        "meta": {"rendered": "kinrec render", "noise": noise}})
    wall0 = time.perf_counter()
    if workers is None:  # started before the BVH build (and the Open3D import), which they overlap
        workers = view_workers_for(len(cams), jobs)
    n_jobs = len(workers.workers) + 1 if workers is not None else _views_at_once(len(cams), jobs)
    job = ViewJob(placed, cams, intr, noise, noise_model, seed, folder, ray_threads=1 if n_jobs > 1 else 0)
    # the workers close on any way out (after an error a feeder still writing stops, a worker still
    # running is killed)
    with workers if workers is not None else contextlib.nullcontext():
        scene.build()  # the BVH once, before the threads share it
        if workers is not None:
            results = _render_in_processes(job, scene, workers, progress)
        else:
            results = []
            with ThreadPoolExecutor(max_workers=n_jobs) as pool:
                # map keeps view order; at most a few views are in flight, each holding its own images
                for i, r in enumerate(pool.map(lambda i: render_view(job, scene, i), range(len(cams)))):
                    results.append((i, *r))
                    if progress:
                        progress(1)
    return ViewSet(folder=folder, stems=[r[1] for r in results], render_seconds=sum(r[2] for r in results),
                   write_seconds=sum(r[3] for r in results), wall_seconds=time.perf_counter() - wall0)
