"""Scale: kNN index and database growth from 10^3 to 2.5*10^5 views (issue 15).

1. **Approximate kNN** (``kinrec.db.index``): synthetic VFH databases made from PCL's reference VFHs
   of the 8 ``vfh_views`` objects (``kinrec.db.synthetic``, 300 synthetic objects as the Washington
   dataset has); queries are 200 new views of the same objects (100 above 10^4 views, where each
   exact answer costs a full scan). Recall@5 of the exact chi-square neighbours, query time (one
   thread), build time (``--threads``) and size, against the exact scan; hnswlib, faiss-cpu and usearch
   compared at ``COMPARE_AT`` views with the same HNSW settings.
2. **Appends**: 1,000 whole views (every descriptor, 600-point clouds with normals: ~22 kB a view)
   appended to a stored database of each size, three ways — the store's atomic copy + rename, HDF5
   resizable datasets extended in place, and one shard file per append batch listed in a small main
   file — and 30 SIGKILLs at random moments of each of the last two, checking that the database
   read afterwards is the old or the new complete version.
3. **Training throughput**: ``train --jobs 1`` against ``--jobs 2`` on the real ``vfh_views``.
4. **Memory**: peak RSS of training 1x-8x those views, streamed (the staging file of
   ``kinrec.db.store.StagedViews``) against every record in memory; the memory ``load`` adds for a
   database of 10^4 / 10^5 views with clouds read on demand (``kinrec.db.clouds``) against read whole.

5. **Calibration** (``kinrec.recognize.thresholds.calibration_queries``): the leave-one-view-out
   calibrations of the methods the synthetic database has descriptors for (``vfh``, ``fpfh-hue``:
   ``calibrate_vfh``, ``calibrate_fpfh_hue``) at 10^3, 10^4, 10^5 views with the default query bound,
   and at 10^3 / 10^4 the sampled thresholds against the exact ones (every view a query) with the
   accept/reject decisions they make on held-out views (new views of the stored objects, and views of
   300 other synthetic objects) with those views' identity F1. About 16 min wall, 10 min CPU on
   2 loaded cores (10^5 views: ~5 min CPU).

``KINREC_SCALE_PARTS=memory`` measures one part (index, append, train, memory, calibrate; the others' rows are
kept in ``results/scale_parts.json``). ``KINREC_SCALE_SIZES=1000,10000`` runs a subset (a quick
look); the report is written either way.
"""

from __future__ import annotations

import contextlib
import json
import os
import random
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from functools import partial
from pathlib import Path

import h5py
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import REFERENCE, RESULTS, load_average, median_p90, now, write_section  # noqa: E402

from kinrec.db import ModelDB  # noqa: E402
from kinrec.db.index import HistogramIndex, IndexConfig, nearest  # noqa: E402
from kinrec.db.store import LAZY_CLOUDS_ABOVE_BYTES, STAGE_BATCH  # noqa: E402
from kinrec.db.synthetic import SyntheticViews, load_reference_seeds  # noqa: E402
from kinrec.features import chi_square_many  # noqa: E402
from kinrec.io import atomic  # noqa: E402
from kinrec.recognize.thresholds import CALIBRATION_QUERY_VIEWS  # noqa: E402

SIZES = tuple(int(s) for s in os.environ.get("KINREC_SCALE_SIZES", "1000,10000,100000,250000").split(","))
N_OBJECTS = 300
BUILD_THREADS = 2
COMPARE_AT = 20_000
APPEND = 1000
KILLS = 30
CONFIG = IndexConfig(min_views=0, threads=BUILD_THREADS)


_load = load_average

CALIBRATE_SIZES = (1000, 10_000, 100_000)
CALIBRATE_COMPARE = ((1000, 250), (1000, 500), (10_000, 2000))
"""(views, query bound) pairs whose sampled thresholds are compared with the exact ones (the default
bound is exact at 10^3 views, so smaller bounds show how the error grows as the sample shrinks)."""
CALIBRATE_SEEDS = (0, 1, 2)
HELD_OUT = 1000


# -- 1. the index ------------------------------------------------------------------------------

def _queries(gen: SyntheticViews, n: int) -> np.ndarray:
    return gen.batch(10_000_000, 10_000_000 + n)["vfh"]  # views no database holds


def _index_rows(gen: SyntheticViews, tmp: Path) -> list[str]:
    rows = []
    matrix = np.zeros((0, 308), np.float32)
    for n in SIZES:
        matrix = np.concatenate([matrix, gen.batch(len(matrix), n)["vfh"]])
        queries = _queries(gen, 200 if n <= 10_000 else 100)
        t0 = time.perf_counter()
        truth = [np.argsort(chi_square_many(q, matrix), kind="stable")[:5] for q in queries]
        scan_ms = 1e3 * (time.perf_counter() - t0) / len(queries)
        ids = np.arange(n, dtype=np.int64)
        t0 = time.perf_counter()
        index = HistogramIndex.build(matrix, ids, CONFIG)
        build_s = time.perf_counter() - t0
        path = tmp / f"index_{n}.hnsw"
        index.save(path)
        size = path.stat().st_size
        path.unlink()
        times, hits = [], 0
        for q, exact in zip(queries, truth):
            t0 = time.perf_counter()
            found, _ = nearest(q, matrix, index, ids, k=5)
            times.append(time.perf_counter() - t0)
            hits += len(set(found[:5].tolist()) & set(exact.tolist()))
        med, p90 = median_p90(times)
        rows.append(f"| {n:,} | {hits / (5 * len(queries)):.4f} | {1e3 * med:.2f} | {1e3 * p90:.2f} | "
                    f"{scan_ms:.1f} | {build_s:.1f} | {size / 2**20:.0f} |")
        print(rows[-1], flush=True)
    return rows


def _compare_libraries(gen: SyntheticViews, tmp: Path) -> list[str]:
    """hnswlib, faiss-cpu and usearch, HNSW M = 16, ef_construction 200, ef_search 64, on one set."""
    n = COMPARE_AT
    matrix = gen.batch(0, n)["vfh"]
    x = np.sqrt(matrix)
    queries = _queries(gen, 200)
    truth = [set(np.argsort(chi_square_many(q, matrix), kind="stable")[:5].tolist()) for q in queries]
    cfg = IndexConfig()
    rows = []

    def hnswlib_index():
        import hnswlib

        idx = hnswlib.Index(space="l2", dim=x.shape[1])
        idx.init_index(max_elements=n, ef_construction=cfg.ef_construction, M=cfg.m, random_seed=0)
        idx.add_items(x, np.arange(n), num_threads=BUILD_THREADS)
        idx.set_ef(cfg.ef_search)
        idx.save_index(str(tmp / "lib.bin"))
        return lambda v: idx.knn_query(v[None], k=cfg.candidates, num_threads=1)[0][0].astype(np.int64)

    def faiss_index():
        import faiss

        faiss.omp_set_num_threads(BUILD_THREADS)
        idx = faiss.IndexHNSWFlat(x.shape[1], cfg.m)
        idx.hnsw.efConstruction = cfg.ef_construction
        idx.add(x)
        faiss.omp_set_num_threads(1)
        idx.hnsw.efSearch = cfg.ef_search
        faiss.write_index(idx, str(tmp / "lib.bin"))
        return lambda v: idx.search(v[None], cfg.candidates)[1][0].astype(np.int64)

    def usearch_index():
        from usearch.index import Index

        idx = Index(ndim=x.shape[1], metric="l2sq", dtype="f32", connectivity=cfg.m,
                    expansion_add=cfg.ef_construction, expansion_search=cfg.ef_search)
        idx.add(np.arange(n), x, threads=BUILD_THREADS)
        idx.save(str(tmp / "lib.bin"))
        return lambda v: np.asarray(idx.search(v, cfg.candidates, threads=1).keys, np.int64)

    for name, make in (("hnswlib 0.8", hnswlib_index), ("faiss-cpu (IndexHNSWFlat)", faiss_index),
                       ("usearch", usearch_index)):
        try:
            t0 = time.perf_counter()
            search = make()
            build_s = time.perf_counter() - t0
        except ImportError:
            rows.append(f"| {name} | not installed | | | |")
            continue
        size = (tmp / "lib.bin").stat().st_size
        times, hits = [], 0
        for q, exact in zip(queries, truth):
            t0 = time.perf_counter()
            cand = search(np.sqrt(q))
            cand = cand[cand >= 0]
            top = cand[np.argsort(chi_square_many(q, matrix[cand]), kind="stable")[:5]]
            times.append(time.perf_counter() - t0)
            hits += len(set(top.tolist()) & exact)
        rows.append(f"| {name} | {hits / (5 * len(queries)):.4f} | {1e3 * median_p90(times)[0]:.2f} | "
                    f"{build_s:.1f} | {size / 2**20:.0f} |")
        print(rows[-1], flush=True)
    return rows


# -- 2. appends --------------------------------------------------------------------------------

def _bulk_grow(path: Path, n_new: int, rng: np.random.Generator) -> None:
    """Extend a database file in place by ``n_new`` rows of random data (fast set-up of the stored
    part; the appends that are measured go through real ``ViewRecord``s)."""
    from kinrec.db import DESCRIPTOR_SIZES, store

    points = 600
    if n_new <= 0:
        return
    with h5py.File(path, "r+") as f:
        n_old = f["views/view_id"].shape[0]
        new_ids = np.arange(n_old, n_old + n_new, dtype=np.int64)

        def extend(name: str, values: np.ndarray) -> None:
            ds = f[name]
            ds.resize(ds.shape[0] + len(values), axis=0)
            ds[-len(values):] = values

        extend("views/view_id", new_ids)
        for col in ("name", "category", "color", "source", "time", "meta"):
            value = {"name": "object_bulk", "category": "kind_bulk", "color": "", "meta": "{}",
                     "time": "2026-12-17T00:00:00+00:00"}.get(col, "synthetic/bulk.pcd")
            extend(f"views/{col}", np.array([value] * n_new, dtype=object))
        extend("views/centroid", rng.random((n_new, 3)))
        extend("views/size", rng.random((n_new, 3)))
        extend("views/n_points", np.full(n_new, 5000, np.int64))
        extend("views/pose", np.tile(np.eye(4), (n_new, 1, 1)))
        extend("views/has_normals", np.ones(n_new, bool))
        for key, width in DESCRIPTOR_SIZES.items():
            extend(f"descriptors/{key}", rng.random((n_new, width), dtype=np.float32))
        offsets = f["clouds/offsets"]
        last = int(offsets[-1])
        extend("clouds/offsets", last + points * np.arange(1, n_new + 1, dtype=np.int64))
        block = rng.random((points * 64, 3), dtype=np.float32)
        for name in ("clouds/points", "clouds/normals"):
            ds = f[name]
            start = ds.shape[0]
            ds.resize(start + points * n_new, axis=0)
            for lo in range(0, points * n_new, len(block)):
                hi = min(points * n_new, lo + len(block))
                ds[start + lo:start + hi] = block[:hi - lo]
        f.attrs["next_view_id"] = np.int64(n_old + n_new)
        store._seal_text(f)  # the text columns' checksums, as every writer leaves them


def append_in_place(path: Path, records: list) -> None:
    """Prototype A: extend the resizable datasets of the file itself (no copy), flush, fsync."""
    from kinrec.db import store

    db = ModelDB(path)
    with h5py.File(path, "r+") as f:
        db._append_into(f, records)
        store._seal_text(f)  # the text columns' checksums cover the new rows (hashes every row)
    atomic.fsync_path(path)


def append_store(path: Path, records: list) -> None:
    """B, as the store does it (``kinrec.db.shards``): the batch as a new shard file, then the small
    main file of virtual datasets replaced; forced on for any size here. Through
    ``ModelDB.write_views(mode="append")``, the call ``kinrec train --append`` makes (the lock, the
    header and structure checks, the labels check, the shard, the main file)."""
    from kinrec.db import store

    store.SHARD_ABOVE_BYTES = 0
    ModelDB.write_views(path, records, mode="append")


_CHILD = """
import sys, time
sys.path.insert(0, {bench!r})
import bench_scale as b
from kinrec.db.synthetic import SyntheticViews, load_reference_seeds
gen = SyntheticViews(load_reference_seeds({seeds!r}), n_objects=30, seed=9)
records = gen.records(0, {n})
print("ready", flush=True)
sys.stdin.readline()
getattr(b, {fn!r})(b.Path({path!r}), records)
print("done", flush=True)
"""


def _kill_trials(strategy: str, base: Path, tmp: Path, expected_ms: float) -> tuple[int, int, int]:
    """SIGKILL an append at a random moment ``KILLS`` times; (old, new, broken) outcomes, the
    database read back by ``ModelDB.load`` (header and structure checks, every row)."""
    rng = random.Random(15)
    outcomes = [0, 0, 0]
    n_old = ModelDB(base).info()["n_views"]
    for _ in range(KILLS):
        work = tmp / "kill"
        shutil.rmtree(work, ignore_errors=True)
        work.mkdir()
        target = work / "db.h5"
        shutil.copyfile(base, target)
        code = _CHILD.format(bench=str(Path(__file__).resolve().parent), seeds=str(REFERENCE / "vfh_views"),
                             n=APPEND, fn=strategy, path=str(target))
        child = subprocess.Popen([sys.executable, "-c", code], stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                 text=True)
        assert child.stdout is not None and child.stdin is not None
        child.stdout.readline()  # ready: records made, kinrec imported
        child.stdin.write("go\n")
        child.stdin.flush()
        time.sleep(rng.uniform(0, 1.2 * expected_ms / 1e3))
        with contextlib.suppress(ProcessLookupError):
            child.send_signal(signal.SIGKILL)
        child.wait()
        try:
            n = len(ModelDB(target).load())
            outcomes[0 if n == n_old else 1 if n == n_old + APPEND else 2] += 1
        except Exception:  # noqa: BLE001 - any failure to read back is a broken database
            outcomes[2] += 1
    return tuple(outcomes)  # type: ignore[return-value]


def _median_seconds(fn, repeat: int = 3) -> float:  # noqa: ANN001
    """Median wall seconds of ``repeat`` calls of ``fn`` (each on what the previous one left)."""
    runs = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        runs.append(time.perf_counter() - t0)
    return float(np.median(runs))


def _append_rows(gen: SyntheticViews, tmp: Path) -> tuple[list[str], list[str]]:
    base = tmp / "base.h5"
    batch = gen.records(0, APPEND)
    ModelDB.create(base).append(batch)  # every dataset exists; the rest of the stored part is bulk data
    rng = np.random.default_rng(0)
    stored = APPEND
    rows = []
    kill_rows: list[str] = []
    for n in SIZES:
        _bulk_grow(base, n - stored, rng)
        stored = n
        size_gb = base.stat().st_size / 2**30
        times = {}
        # The store before: copy the file aside, append, fsync, rename (once: it copies n views).
        work = tmp / "copy.h5"
        shutil.copyfile(base, work)
        t0 = time.perf_counter()
        with ModelDB(work)._writing() as f:
            ModelDB(work)._append_into(f, batch)
        times["copy"] = time.perf_counter() - t0
        work.unlink()
        # A: in place (3 runs on one copy, each on the grown file).
        shutil.copyfile(base, work)
        times["inplace"] = _median_seconds(partial(append_in_place, work, batch))
        work.unlink()
        # B: the store's shards (3 runs; the first links the stored file in as shard 0).
        real = tmp / "real.h5"
        os.link(base, real)
        times["shard"] = _median_seconds(partial(append_store, real, batch))
        t0 = time.perf_counter()
        assert ModelDB(real).info()["n_views"] == n + 3 * APPEND
        open_s = time.perf_counter() - t0
        shutil.rmtree(real.with_name(real.name + ".shards"))
        real.unlink()
        rows.append(f"| {n:,} | {size_gb:.2f} | {times['copy']:.2f} | {times['inplace']:.2f} | "
                    f"{times['shard']:.2f} | {1e3 * open_s:.0f} |")
        print(rows[-1], flush=True)
        if n == SIZES[0]:
            for strategy, label, t in (("append_in_place", "in place (A)", times["inplace"]),
                                       ("append_store", "shard per batch (B, the store)", times["shard"])):
                old, new, broken = _kill_trials(strategy, base, tmp, 1e3 * t)
                kill_rows.append(f"| {label} | {KILLS} | {old} | {new} | {broken} |")
                print(kill_rows[-1], flush=True)
    return rows, kill_rows


def _train_rows(tmp: Path) -> list[str]:
    """``train --jobs 1`` and ``--jobs 2`` on the 134 real views of ``vfh_views`` (describe throughput)."""
    from _common import DATA

    from kinrec.recognize.training import train_database

    def in_process(jobs: int) -> tuple[float, int]:
        done = train_database(DATA / "vfh_views", tmp / f"train_{jobs}.h5", n_jobs=jobs, overwrite=True)
        return done.describe_seconds, done.views_added

    # The command as a user runs it: a fresh process each time (its first-call costs included, in
    # every worker too), the views/s it prints.
    kinrec = Path(sys.executable).with_name("kinrec")

    def command(jobs: int) -> tuple[float, int]:
        out = subprocess.run([str(kinrec), "train", str(DATA / "vfh_views"), "--db", str(tmp / f"cli_{jobs}.h5"),
                              "--overwrite", "--jobs", str(jobs), "--json"], capture_output=True, text=True,
                             check=True).stdout
        summary = json.loads(out.strip().splitlines()[-1])
        views = int(summary["views_added"])
        return views / float(summary["views_per_second"]), views

    # One untimed run first (first-call costs: OpenCV, Open3D and SciPy set-up, file cache); then each
    # way with jobs 1 / 2 alternated twice, the faster run of each kept.
    train_database(DATA / "vfh_views", tmp / "warm.h5", n_jobs=1)
    rows = []
    for label, measure in (("`train_database(n_jobs={})`, warm process", in_process),
                           ("`kinrec train --jobs {}`, fresh process", command)):
        best: dict[int, tuple[float, int, str]] = {}
        for jobs in (1, 2, 1, 2):
            before = _load()
            seconds, views = measure(jobs)
            if jobs not in best or seconds < best[jobs][0]:
                best[jobs] = (seconds, views, before)
        for jobs in (1, 2):
            seconds, views, before = best[jobs]
            rows.append(f"| {label.format(jobs)} | {jobs} | {views} | {seconds:.1f} | {views / seconds:.1f} | "
                        f"{best[1][0] / seconds:.2f} | {before} |")
            print(rows[-1], flush=True)
    return rows


# -- 4. memory: streamed training, clouds read on demand -------------------------------------------

TRAIN_COPIES = (1, 2, 4, 8)  # the 134 vfh_views views, repeated (file names made distinct)
LOAD_VIEWS = (10_000, 100_000)
CANDIDATES = 200  # clouds asked for after a lazy load (a scene's ICP / verification candidates)

# A fresh process per run: its own peak RSS (getrusage), CPU and wall time.
_TRAIN_RSS = """
import json, resource, sys, time
from pathlib import Path
from kinrec.recognize.training import train_database
t0, c0 = time.perf_counter(), time.process_time()
done = train_database(Path(sys.argv[1]), Path(sys.argv[2]), n_jobs=1, overwrite=True, stream=sys.argv[3] == "1")
print(json.dumps({"views": done.views_added, "wall": time.perf_counter() - t0, "cpu": time.process_time() - c0,
                  "describe": done.describe_seconds, "write": done.seconds - done.describe_seconds,
                  "peak_mib": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 2**10}))
"""

_LOAD_RSS = """
import json, os, sys, time
import numpy as np
from kinrec.db import ModelDB
def rss():
    return int(open("/proc/self/statm").read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 2**20
db = ModelDB(sys.argv[1])
before = rss()
t0, c0 = time.perf_counter(), time.process_time()
models = db.load(descriptors=("vfh",), clouds=sys.argv[2])
wall, cpu = time.perf_counter() - t0, time.process_time() - c0
after = rss()
rows = np.random.default_rng(0).choice(len(models), int(sys.argv[3]), replace=False)
t0 = time.perf_counter()
points = sum(len(models.cloud(int(i))) + len(models.normals(int(i))) for i in rows)
per_view = 1e3 * (time.perf_counter() - t0) / len(rows)
print(json.dumps({"views": len(models), "before": before, "after": after, "wall": wall, "cpu": cpu,
                  "per_view_ms": per_view, "points": points}))
"""


def _repeated_dataset(source: Path, copies: int, out: Path) -> Path:
    """``source`` (a folder per object) with every file linked ``copies`` times under distinct names."""
    for obj in sorted(p for p in source.iterdir() if p.is_dir()):
        folder = out / obj.name
        folder.mkdir(parents=True)
        for f in sorted(obj.iterdir()):
            for c in range(copies):
                (folder / f"r{c}_{f.name}").symlink_to(f)
    return out


def _child_json(code: str, *args: str) -> dict:
    out = subprocess.run([sys.executable, "-c", code, *args], capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def _memory_rows(gen: SyntheticViews, tmp: Path) -> tuple[list[str], list[str]]:
    """Peak RSS of training 1x..8x the vfh_views views, streamed and in memory; RSS after ``load``
    of 10^4 / 10^5-view databases, clouds lazily and whole."""
    from _common import DATA

    train_rows = []
    for copies in TRAIN_COPIES:
        dataset = _repeated_dataset(DATA / "vfh_views", copies, tmp / f"views_x{copies}")
        for stream, label in ((True, "streamed (default)"), (False, "in memory (before)")):
            before = _load()
            r = _child_json(_TRAIN_RSS, str(dataset), str(tmp / "train_rss.h5"), "1" if stream else "0")
            train_rows.append(f"| {copies}x | {r['views']} | {label} | {r['peak_mib']:.0f} | {r['wall']:.1f} | "
                              f"{r['cpu']:.1f} | {r['describe']:.1f} | {r['write']:.1f} | {before} |")
            print(train_rows[-1], flush=True)
        shutil.rmtree(dataset)
    load_rows = []
    base = tmp / "load.h5"
    ModelDB.create(base).append(gen.records(0, 1000))
    stored = 1000
    rng = np.random.default_rng(0)
    for n in LOAD_VIEWS:
        _bulk_grow(base, n - stored, rng)
        stored = n
        with h5py.File(base, "r") as f:
            cloud_gib = 12 * 2 * f["clouds/points"].shape[0] / 2**30
        for clouds in ("lazy", "memory"):
            before = _load()
            r = _child_json(_LOAD_RSS, str(base), clouds, str(CANDIDATES))
            load_rows.append(f"| {n:,} | {cloud_gib:.2f} | {clouds} | {r['after'] - r['before']:.0f} | "
                             f"{r['wall']:.2f} | {r['cpu']:.2f} | {r['per_view_ms']:.3f} | {before} |")
            print(load_rows[-1], flush=True)
    base.unlink()
    return train_rows, load_rows


# -- 5. calibration ----------------------------------------------------------------------------

_THRESHOLD_KEYS = ("vfh_unknown", "vfh_accept", "vfh_reject", "fpfh_hue_unknown", "fpfh_hue_unknown_balanced")


def _calibrate(descs: dict[str, np.ndarray], names: np.ndarray, limit: float, seed: int = 0
               ) -> tuple[dict, float, float]:
    """``calibrate_vfh`` + ``calibrate_fpfh_hue`` with ``limit`` query views (inf: exact) and sample
    ``seed``: (stats, wall s, CPU s)."""
    from kinrec.recognize import thresholds
    from kinrec.recognize.calibration import calibrate_fpfh_hue, calibrate_vfh, names_and_descriptors

    models = names_and_descriptors(descs, names)
    saved = thresholds.CALIBRATION_QUERY_VIEWS, thresholds.CALIBRATION_SEED
    thresholds.CALIBRATION_QUERY_VIEWS = int(min(limit, 10**12))
    thresholds.CALIBRATION_SEED = seed
    try:
        t0, c0 = time.perf_counter(), time.process_time()
        stats = {**calibrate_vfh(models), **calibrate_fpfh_hue(models)}
        return stats, time.perf_counter() - t0, time.process_time() - c0
    finally:
        thresholds.CALIBRATION_QUERY_VIEWS, thresholds.CALIBRATION_SEED = saved


def _nearest(queries: np.ndarray, matrix: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(Q,) nearest chi-square distance and (Q,) its row, per query."""
    rows = np.array([int(np.argmin(chi_square_many(q, matrix))) for q in queries])
    return np.array([chi_square_many(q, matrix[r:r + 1])[0] for q, r in zip(queries, rows)]), rows


def _held_out_f1(d: np.ndarray, correct: np.ndarray, n_known: int, threshold: float) -> float:
    """Identity F1 of naming held-out views by their nearest view, accepted at d <= threshold."""
    from kinrec.recognize.thresholds import precision_recall_f1

    accepted = d <= threshold
    tp = int((accepted & correct).sum())
    return precision_recall_f1(tp, int((accepted & ~correct).sum()), n_known - tp)[2]


def _calibrate_rows(gen: SyntheticViews) -> tuple[list[str], list[str]]:
    """Time rows (views, queries, wall, CPU, load) and sampled-vs-exact rows."""
    from kinrec.recognize.thresholds import calibration_queries

    time_rows = []
    for n in CALIBRATE_SIZES:
        descs = gen.batch(0, n)
        names = np.array([f"object_{j:04d}" for j in gen.objects_of(0, n)])
        before = _load()
        _, wall, cpu = _calibrate(descs, names, CALIBRATION_QUERY_VIEWS)
        q = len(calibration_queries(names))
        time_rows.append(f"| {n:,} | {q:,} | {wall:.1f} | {cpu:.1f} | {1e3 * cpu / q / 2:.1f} | {before} |")
        print(time_rows[-1], flush=True)
    others = SyntheticViews(gen.seeds, n_objects=N_OBJECTS, seed=2)  # objects the database lacks
    known_views, unknown_views = gen.batch(20_000_000, 20_000_000 + HELD_OUT), others.batch(0, HELD_OUT)
    compare_rows = []
    exact_cache: dict[int, tuple[dict, float]] = {}
    for n, limit in CALIBRATE_COMPARE:
        descs = gen.batch(0, n)
        names = np.array([f"object_{j:04d}" for j in gen.objects_of(0, n)])
        if n not in exact_cache:
            exact, wall, cpu = _calibrate(descs, names, float("inf"))
            exact_cache[n] = (exact, cpu)
        exact, exact_cpu = exact_cache[n]
        known_names = np.array([f"object_{j:04d}" for j in gen.objects_of(20_000_000, 20_000_000 + HELD_OUT)])
        held: dict[str, tuple[np.ndarray, np.ndarray]] = {}
        for key in ("vfh", "fpfh_hue"):
            (dk, rk), (du, _) = _nearest(known_views[key], descs[key]), _nearest(unknown_views[key], descs[key])
            held[key] = np.r_[dk, du], np.r_[names[rk] == known_names, np.zeros(HELD_OUT, bool)]
        for seed in CALIBRATE_SEEDS:
            sampled, wall, cpu = _calibrate(descs, names, limit, seed)
            errs = " | ".join(f"{100 * (sampled[k] - exact[k]) / exact[k]:+.2f}" for k in _THRESHOLD_KEYS)
            cells = []
            for key, t in (("vfh", "vfh_unknown"), ("fpfh_hue", "fpfh_hue_unknown")):
                d, correct = held[key]
                flips = int(((d <= exact[t]) != (d <= sampled[t])).sum())
                f1 = (_held_out_f1(d, correct, HELD_OUT, exact[t]), _held_out_f1(d, correct, HELD_OUT, sampled[t]))
                cells.append(f"{flips} | {f1[0]:.3f} -> {f1[1]:.3f}")
            q = len(calibration_queries(names, limit=limit, seed=seed))
            compare_rows.append(f"| {n:,} | {q:,} | {seed} | {errs} | {' | '.join(cells)} | "
                                f"{cpu:.1f} / {exact_cpu:.1f} |")
            print(compare_rows[-1], flush=True)
    return time_rows, compare_rows


def main() -> None:
    seeds = load_reference_seeds(REFERENCE / "vfh_views")
    gen = SyntheticViews(seeds, n_objects=N_OBJECTS, seed=1)
    # Each part's rows are kept in results/scale_parts.json, so one part can be re-measured alone
    # (KINREC_SCALE_PARTS=train, e.g. on a quiet machine) and the section re-assembled from all.
    parts_file = RESULTS / "scale_parts.json"
    parts = json.loads(parts_file.read_text()) if parts_file.exists() else {}
    wanted = os.environ.get("KINREC_SCALE_PARTS", "index,append,train,memory,calibrate").split(",")
    with tempfile.TemporaryDirectory(dir=os.environ.get("KINREC_SCALE_TMP")) as tmp_name:
        tmp = Path(tmp_name)
        for part in wanted:
            start = _load()
            if part == "index":
                rows = {"libs": _compare_libraries(gen, tmp), "index_rows": _index_rows(gen, tmp)}
            elif part == "append":
                append_rows, kill_rows = _append_rows(gen, tmp)
                rows = {"append_rows": append_rows, "kill_rows": kill_rows}
            elif part == "train":
                rows = {"train_rows": _train_rows(tmp)}
            elif part == "memory":
                t0, c0 = time.perf_counter(), time.process_time()
                train_rss, load_rss = _memory_rows(gen, tmp)
                rows = {"train_rss": train_rss, "load_rss": load_rss,
                        "took": f"{time.perf_counter() - t0:.0f} s wall, {time.process_time() - c0:.0f} s CPU "
                                "in the bench process (the runs are child processes)"}
            elif part == "calibrate":
                t0, c0 = time.perf_counter(), time.process_time()
                time_rows, compare_rows = _calibrate_rows(gen)
                rows = {"time_rows": time_rows, "compare_rows": compare_rows,
                        "took": f"{time.perf_counter() - t0:.0f} s wall, {time.process_time() - c0:.0f} s CPU"}
            else:
                raise SystemExit(f"KINREC_SCALE_PARTS: unknown part {part!r} "
                                 "(index, append, train, memory, calibrate)")
            parts[part] = {**rows, "load": f"{start} at the start, {_load()} at the end", "measured": now()}
            parts_file.write_text(json.dumps(parts, indent=1))
    missing = [p for p in ("index", "append", "train", "memory", "calibrate") if p not in parts]
    if missing:
        raise SystemExit(f"bench_scale: parts {missing} never measured (KINREC_SCALE_PARTS)")
    libs, index_rows = parts["index"]["libs"], parts["index"]["index_rows"]
    append_rows, kill_rows = parts["append"]["append_rows"], parts["append"]["kill_rows"]
    train_rows = parts["train"]["train_rows"]

    def measured(part: str) -> str:
        return f"_This part measured {parts[part]['measured']}; machine load {parts[part]['load']}._"
    cfg = IndexConfig()
    lines = [
        "## Scale: approximate kNN and database growth",
        "",
        f"Synthetic databases from PCL's reference VFHs of the 8 `vfh_views` objects ({N_OBJECTS} synthetic "
        "objects: real objects through smooth bin fields, views interpolated between turntable neighbours, "
        "re-sampled as finite clouds; `kinrec.db.synthetic`). The index settings are `IndexConfig`'s "
        f"defaults (M {cfg.m}, ef_construction {cfg.ef_construction}, ef_search {cfg.ef_search}, "
        f"{cfg.candidates} Hellinger candidates re-ranked by exact chi-square), chosen on the "
        f"{COMPARE_AT:,}-view set below; queries are new synthetic views. Each part below gives its date "
        "and the machine's load while it ran.",
        "",
        f"### Libraries ({COMPARE_AT:,} views, same HNSW settings, build with {BUILD_THREADS} threads)",
        "",
        "| library | recall@5 | query (ms) | build (s) | size (MiB) |",
        "|---|---:|---:|---:|---:|",
        *libs,
        "",
        f"### kinrec.db.index (hnswlib) by database size (build with {BUILD_THREADS} threads)",
        "",
        "recall@5: of the exact chi-square 5 nearest; query: index search + re-ranking, one thread, median "
        "and p90; exact scan: `chi_square_many` + argsort per query.",
        "",
        "| views | recall@5 | query median (ms) | query p90 (ms) | exact scan (ms) | build (s) | index (MiB) |",
        "|---:|---:|---:|---:|---:|---:|---:|",
        *index_rows,
        "",
        measured("index"),
        "",
        f"### Appending {APPEND:,} views (~22 kB each: every descriptor, 600-point clouds with normals)",
        "",
        "copy: the store below `SHARD_ABOVE_BYTES` and every write before (copy the file, append, fsync, "
        "rename), one run; in place (A): HDF5 "
        "resizable datasets extended in the file itself, median of 3; shard (B, what the store does "
        "above `SHARD_ABOVE_BYTES`): `ModelDB.write_views(mode=\"append\")`, the call of `kinrec train "
        "--append` (lock, header and structure checks, labels, the batch as a new shard file, a rewritten "
        "small main file of virtual datasets), median of 3 (the first links the stored file in as shard 0); "
        "open: `ModelDB(path).info()` on the result (every check a reader makes, the text checksums of "
        "each of the 1 + 3 shards included).",
        "",
        "| stored views | file (GiB) | copy (s) | in place A (s) | shard B (s) | open B (ms) |",
        "|---:|---:|---:|---:|---:|---:|",
        *append_rows,
        "",
        f"SIGKILL at a random moment of an append of {APPEND:,} views to {SIZES[0]:,} (then the database "
        "is read back as the store reads it; broken: it no longer opens — for A that is mostly a kill between "
        "extending the rows and re-hashing the text columns, which the open then reports as damage, so A "
        "would need a journal; B never rewrites what is stored):",
        "",
        "| strategy | kills | old version | new version | broken |",
        "|---|---:|---:|---:|---:|",
        *kill_rows,
        "",
        measured("append"),
        "",
        "### Training throughput (`train --jobs N`, the 134 real views of `vfh_views`)",
        "",
        "Views described per second (loading and every registered descriptor: normals, VFH, CRH, FPFH+hue, "
        "colour histograms, Hough and colour spectra, SIFT, ORB), the faster of two runs each (alternated): "
        "in one warm process (after one untimed run), and as the command a user runs (a fresh process "
        "each time, its first-call costs in every worker included; the views/s it prints). The load "
        "average is the machine's before the kept run.",
        "",
        "| run | jobs | views | describe (s) | views/s | speed-up | load before |",
        "|---|---:|---:|---:|---:|---:|---|",
        *train_rows,
        "",
        measured("train"),
        "",
        "### Memory: streamed training and clouds read on demand",
        "",
        "Peak resident set (`getrusage`) of `train_database(..., n_jobs=1, overwrite=True)` (what `kinrec "
        "train` runs) in a fresh process, on the 134 real views of `vfh_views` repeated 1x-8x (the files "
        "linked under new names): streamed (`stream=True`, the default: views written to a staging file "
        f"in batches of {STAGE_BATCH}, clouds and descriptors not kept) against the in-memory path "
        "(`stream=False`: every `ViewRecord` held until the write, as before). No parameter was chosen on "
        "this data. wall / CPU: the whole call (CPU of the process); describe: finding and describing "
        "the views (streamed: staging them too); write: calibration on every view and the database write.",
        "",
        "| views | n | path | peak RSS (MiB) | wall (s) | CPU (s) | describe (s) | write (s) | load before |",
        "|---|---:|---|---:|---:|---:|---:|---:|---|",
        *parts["memory"]["train_rss"],
        "",
        "Resident memory that `ModelDB(path).load(descriptors=(\"vfh\",), clouds=...)` adds (from "
        "`/proc/self/statm`, in a fresh process after `ModelDB(path)`), on a one-file database of "
        "synthetic rows (600-point clouds with normals, every descriptor stored; only `vfh` loaded, as "
        f"the vfh pipeline does): `lazy` (above `LAZY_CLOUDS_ABOVE_BYTES` = {LAZY_CLOUDS_ABOVE_BYTES / 2**20:.0f} "
        "MiB of points and normals, what `auto` does) against `memory` (every cloud read, as before); "
        f"then the time to get {CANDIDATES} random views' clouds and normals (`ModelViews.cloud/normals`, "
        "a read from the file each when lazy).",
        "",
        "| views | clouds on disk (GiB) | clouds | RSS added by load (MiB) | load wall (s) | load CPU (s) | "
        "per cloud (ms) | load before |",
        "|---:|---:|---|---:|---:|---:|---:|---|",
        *parts["memory"]["load_rss"],
        "",
        measured("memory") + f" The part took {parts['memory']['took']}.",
        "",
        "### Calibration: leave-one-view-out thresholds with a bounded query sample",
        "",
        "At the end of `kinrec train` every method calibrates its thresholds from the database (each view "
        "a query against every other view: V^2 comparisons). Above `CALIBRATION_QUERY_VIEWS` "
        f"({CALIBRATION_QUERY_VIEWS:,}, chosen as a round figure, no data fitted) views the queries are a "
        "seeded per-object stratified sample (`calibration_queries`), each still compared with every view; "
        "at or below it every view is a query and the figures are exactly the former ones "
        "(`tests/recognize/test_calibration_sampling.py`). Measured: `calibrate_vfh` + "
        "`calibrate_fpfh_hue` (the methods whose descriptors the synthetic database has: `vfh`, "
        f"`fpfh_hue`) on synthetic databases of {N_OBJECTS} objects; one process, one thread of numpy.",
        "",
        "| views | query views | wall (s) | CPU (s) | CPU per query and descriptor (ms) | load before |",
        "|---:|---:|---:|---:|---:|---|",
        *parts["calibrate"]["time_rows"],
        "",
        "Sampled against exact (every view a query) thresholds, relative error in %, three sample seeds; "
        f"decisions: of {2 * HELD_OUT:,} held-out views ({HELD_OUT:,} new views of the stored objects, "
        f"{HELD_OUT:,} of {N_OBJECTS} objects the database lacks), how many the sampled `vfh_unknown` / "
        "`fpfh_hue_unknown` accepts where the exact one rejects or the reverse (accept: nearest "
        "chi-square distance <= threshold), and the identity F1 of those views named by their nearest "
        "view with the exact -> the sampled threshold (a flip on a flat stretch of the F1 curve costs little).",
        "",
        "| views | query views | seed | vfh_unknown | vfh_accept | vfh_reject | fpfh_hue_unknown | "
        "fpfh_hue_balanced | vfh flips | vfh held-out F1 | fpfh_hue flips | fpfh_hue held-out F1 | "
        "CPU sampled / exact (s) |",
        "|---:|---:|---:|---:|---:|---:|---:|---:|---:|---|---:|---|---|",
        *parts["calibrate"]["compare_rows"],
        "",
        measured("calibrate") + f" The part took {parts['calibrate']['took']}.",
    ]
    markdown = "\n".join(lines)
    print(markdown)
    write_section("scale", markdown)


if __name__ == "__main__":
    main()
