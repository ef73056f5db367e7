"""kinrec.db.store.ModelDB: round trips, append-only growth, removal, refusal of bad files, atomicity."""

from __future__ import annotations

import hashlib
import io
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import h5py
import numpy as np
import pytest
from db_synthetic import make_view
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from kinrec.db import SCHEMA_VERSION, ModelDB, ModelViews, ViewRecord
from kinrec.db import lock as lock_module
from kinrec.db import store as store_module
from kinrec.errors import DatabaseError

ROOT = Path(__file__).resolve().parents[2]


def sha(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def assert_same_record(got: ViewRecord, want: ViewRecord) -> None:
    assert (got.name, got.category, got.color) == (want.name, want.category, want.color)
    assert (got.source, got.time, got.meta) == (want.source, want.time, want.meta)
    assert got.n_points == want.n_points
    assert sorted(got.descriptors) == sorted(want.descriptors)
    for k, v in want.descriptors.items():
        assert got.descriptors[k].dtype == np.float32
        np.testing.assert_array_equal(got.descriptors[k], v)
    assert got.cloud.dtype == np.float32
    np.testing.assert_array_equal(got.cloud, want.cloud)
    if want.cloud_normals is None:
        assert got.cloud_normals is None
    else:
        np.testing.assert_array_equal(got.cloud_normals, want.cloud_normals)
    np.testing.assert_array_equal(got.centroid, want.centroid)
    np.testing.assert_array_equal(got.size, want.size)
    if want.pose is None:
        assert got.pose is None
    else:
        np.testing.assert_array_equal(got.pose, want.pose)


def assert_same_views(got: ModelViews, want: ModelViews) -> None:
    assert len(got) == len(want)
    for attr in ("names", "categories", "colors", "sources"):
        assert getattr(got, attr).tolist() == getattr(want, attr).tolist(), attr
    for attr in ("centroids", "sizes", "n_points", "cloud_points", "cloud_offsets", "poses"):
        np.testing.assert_array_equal(getattr(got, attr), getattr(want, attr), err_msg=attr)
    assert got.cloud_points.dtype == np.float32
    assert sorted(got.descriptors) == sorted(want.descriptors)
    for k in want.descriptors:
        np.testing.assert_array_equal(got.descriptors[k], want.descriptors[k], err_msg=k)
    if want.cloud_normals is None:
        assert got.cloud_normals is None
    else:
        np.testing.assert_array_equal(got.cloud_normals, want.cloud_normals)


def raw_rows(path: Path) -> dict[str, bytes]:
    """Every dataset's bytes, read with h5py directly."""
    out: dict[str, bytes] = {}
    with h5py.File(path, "r") as f:
        def visit(name: str, obj: object) -> None:
            if isinstance(obj, h5py.Dataset):
                data = obj.asstr()[()] if h5py.check_string_dtype(obj.dtype) else obj[()]
                out[name] = repr(data.tolist()).encode() if data.dtype == object else data.tobytes()
        f.visititems(visit)
    return out


@pytest.fixture
def db_path(tmp_path: Path) -> Path:
    return tmp_path / "models" / "test.h5"


# -- create / round trip ----------------------------------------------------------------------

def test_create_empty_database(db_path: Path) -> None:
    db = ModelDB.create(db_path)
    info = db.info()
    assert info["n_views"] == 0 and info["n_objects"] == 0 and info["descriptors"] == {}
    assert info["schema_version"] == SCHEMA_VERSION and info["size_bytes"] == db_path.stat().st_size
    views = db.load()
    assert len(views) == 0 and views.cloud_offsets.tolist() == [0] and views.cloud_normals is None
    assert db.list_objects() == [] and db.views_of("x") == [] and db.stats == {}
    with h5py.File(db_path, "r") as f:
        assert f.attrs["format"] == "kinrec-model-db"
        assert int(f.attrs["schema_version"]) == SCHEMA_VERSION


def test_create_refuses_existing_file_unless_overwrite(db_path: Path, views) -> None:
    db = ModelDB.create(db_path)
    db.append(views(n=2))
    with pytest.raises(DatabaseError, match="already exists") as err:
        ModelDB.create(db_path)
    assert err.value.path == str(db_path)
    assert len(ModelDB(db_path).load()) == 2
    assert len(ModelDB.create(db_path, overwrite=True).load()) == 0


@pytest.mark.parametrize("kind", ["text", "foreign-hdf5", "truncated"])
def test_overwrite_replaces_only_a_model_database(tmp_path: Path, kind: str) -> None:
    path = tmp_path / "scene.pcd"
    _write_file(path, kind)
    digest = sha(path)
    with pytest.raises(DatabaseError, match="not overwriting"):
        ModelDB.create(path, overwrite=True)
    assert sha(path) == digest
    empty = tmp_path / "empty.h5"
    empty.touch()
    assert len(ModelDB.create(empty, overwrite=True).load()) == 0


def test_overwrite_refuses_a_newer_schema_but_replaces_an_older_one(db_path: Path) -> None:
    ModelDB.create(db_path)
    with h5py.File(db_path, "r+") as f:
        f.attrs["schema_version"] = np.int64(SCHEMA_VERSION + 1)
    with pytest.raises(DatabaseError, match="newer than this kinrec writes"):
        ModelDB.create(db_path, overwrite=True)
    with h5py.File(db_path, "r+") as f:
        f.attrs["schema_version"] = np.int64(1)
    assert ModelDB.create(db_path, overwrite=True).info()["schema_version"] == SCHEMA_VERSION


def test_open_or_create(db_path: Path, views) -> None:
    db = ModelDB.open_or_create(db_path)
    db.append(views(n=2))
    assert len(ModelDB.open_or_create(db_path).load()) == 2
    db_path.write_text("not hdf5")
    with pytest.raises(DatabaseError, match="not an HDF5 file"):
        ModelDB.open_or_create(db_path)  # an existing bad file is refused, not replaced


def test_round_trip_every_field(db_path: Path, views, rng) -> None:
    records = views("coke_can_1", 3) + views("milk_carton", 2, color="", pose=False, normals=False)
    db = ModelDB.create(db_path)
    ids = db.append(records)
    assert ids == list(range(5))
    for name in ("coke_can_1", "milk_carton"):
        got = ModelDB(db_path).views_of(name)
        want = [r for r in records if r.name == name]
        assert len(got) == len(want)
        for g, w in zip(got, want):
            assert_same_record(g, w)
    loaded = ModelDB(db_path).load()
    assert_same_views(loaded, ModelViews.from_records(records))
    assert loaded.view_ids.tolist() == ids
    assert loaded.cloud_normals is None  # some views have none
    assert np.isnan(loaded.poses[3:]).all() and not np.isnan(loaded.poses[:3]).any()
    assert db.list_objects() == [("coke_can_1", "soda_can", "cola", 3), ("milk_carton", "soda_can", "", 2)]


def test_load_keeps_normals_when_every_view_has_them(db_path: Path, views) -> None:
    records = views("a", 2) + views("b", 2)
    db = ModelDB.create(db_path)
    db.append(records)
    np.testing.assert_array_equal(db.load().cloud_normals, ModelViews.from_records(records).cloud_normals)


def test_empty_time_is_filled_with_training_time(db_path: Path, views) -> None:
    record = views(n=1)[0]
    record.time = ""
    db = ModelDB.create(db_path)
    db.append([record])
    stamp = db.views_of(record.name)[0].time
    assert stamp.startswith(time.strftime("%Y-", time.gmtime())) and stamp.endswith("+00:00")


def test_empty_cloud_round_trips(db_path: Path, rng) -> None:
    record = make_view(rng, n_cloud=0)
    db = ModelDB.create(db_path)
    db.append([record, make_view(rng, name="other", index=1)])
    assert_same_record(db.views_of(record.name)[0], record)
    assert len(db.load().cloud(0)) == 0


# -- append ------------------------------------------------------------------------------------

def test_append_keeps_existing_rows_byte_identical(db_path: Path, views) -> None:
    db = ModelDB.create(db_path)
    first = views("coke_can_1", 4)
    db.append(first)
    before = raw_rows(db_path)
    ids = db.append(views("pringles", 3))
    assert ids == [4, 5, 6]
    after = raw_rows(db_path)
    assert sorted(after) == sorted(before)
    with h5py.File(db_path, "r") as f:
        for name, old in before.items():
            ds = f[name]
            n_old = 5 if name == "clouds/offsets" else (
                int(f["clouds/offsets"][4]) if name.startswith("clouds/") else 4)
            rows = ds.asstr()[:n_old] if h5py.check_string_dtype(ds.dtype) else ds[:n_old]
            new = np.asarray(rows).tobytes() if rows.dtype != object else repr(rows.tolist()).encode()
            assert new == old, name
    assert len(db.load()) == 7


def test_append_nothing_writes_nothing(db_path: Path) -> None:
    db = ModelDB.create(db_path)
    digest = sha(db_path)
    assert db.append([]) == []
    assert sha(db_path) == digest


def test_new_descriptor_key_needs_no_schema_change(db_path: Path, rng) -> None:
    db = ModelDB.create(db_path)
    old = make_view(rng, name="a", descriptors={"vfh": 308})
    new = make_view(rng, name="b", descriptors={"vfh": 308, "hough_spectrum": 64}, index=1)
    lacking = make_view(rng, name="c", descriptors={"hough_spectrum": 64}, index=2)
    db.append([old])
    db.append([new, lacking])
    assert db.info()["descriptors"] == {"hough_spectrum": 64, "vfh": 308}
    assert db.info()["schema_version"] == SCHEMA_VERSION
    loaded = db.load()
    assert loaded.descriptors["hough_spectrum"].shape == (3, 64)
    assert np.isnan(loaded.descriptors["hough_spectrum"][0]).all()   # stored before the key existed
    assert np.isnan(loaded.descriptors["vfh"][2]).all()              # a view without vfh
    np.testing.assert_array_equal(loaded.descriptors["hough_spectrum"][1], new.descriptors["hough_spectrum"])
    assert sorted(db.views_of("a")[0].descriptors) == ["vfh"]
    assert sorted(db.views_of("c")[0].descriptors) == ["hough_spectrum"]
    assert_same_record(db.views_of("b")[0], new)
    db.remove("c")
    assert db.info()["descriptors"] == {"hough_spectrum": 64, "vfh": 308}
    db.remove("b")  # the last view with a Hough spectrum
    assert db.info()["descriptors"] == {"vfh": 308}
    assert_same_record(db.views_of("a")[0], old)


@pytest.mark.parametrize("descriptors, match", [
    ({"vfh": 307}, "expected 308"),
    ({"x": 5, "y": 0}, None),
])
def test_bad_record_is_refused_and_file_untouched(db_path: Path, rng, descriptors, match) -> None:
    db = ModelDB.create(db_path)
    db.append([make_view(rng, descriptors={"x": 4})])
    digest = sha(db_path)
    bad = make_view(rng, descriptors=descriptors)
    with pytest.raises(ValueError, match=match):
        db.append([bad])
    assert sha(db_path) == digest
    assert list(db_path.parent.iterdir()) == [db_path]


def test_bad_shapes_are_refused(db_path: Path, rng) -> None:
    db = ModelDB.create(db_path)
    for change in ({"cloud": np.zeros((4, 2))}, {"centroid": np.zeros(4)}, {"pose": np.eye(3)},
                   {"name": ""}, {"cloud_normals": np.zeros((1, 3))}):
        record = make_view(rng, n_cloud=5)
        for k, v in change.items():
            setattr(record, k, v)
        with pytest.raises(ValueError):
            db.append([record])
    assert db.info()["n_views"] == 0


def test_contradicting_labels_are_refused(db_path: Path, rng) -> None:
    db = ModelDB.create(db_path)
    db.append([make_view(rng, name="coke", category="soda_can", color="cola")])
    with pytest.raises(DatabaseError, match="stored as category 'soda_can'"):
        db.append([make_view(rng, name="coke", category="bottle", color="cola")])
    with pytest.raises(DatabaseError, match="colour"):
        db.append([make_view(rng, name="new", color="red"), make_view(rng, name="new", color="blue")])
    assert db.info()["n_views"] == 1
    assert list(db_path.parent.iterdir()) == [db_path]


def test_failure_midway_leaves_original_and_no_temp(db_path: Path, views, monkeypatch) -> None:
    db = ModelDB.create(db_path)
    db.append(views(n=2))
    digest = sha(db_path)
    real = store_module._extend
    calls = {"n": 0}

    def failing_extend(ds, values):
        calls["n"] += 1
        if calls["n"] == 5:
            raise RuntimeError("simulated crash")
        real(ds, values)

    monkeypatch.setattr(store_module, "_extend", failing_extend)
    with pytest.raises(RuntimeError, match="simulated"):
        db.append(views("other", 2))
    assert sha(db_path) == digest
    assert list(db_path.parent.iterdir()) == [db_path]


# -- remove ------------------------------------------------------------------------------------

def test_remove_object(db_path: Path, views) -> None:
    a, b, c = views("a", 2), views("b", 3, normals=False), views("c", 1)
    db = ModelDB.create(db_path)
    db.append(a + b)
    db.append(c)
    db.set_stats({"accept": 40.0})
    created = db.info()["created"]
    assert db.remove("b") == 3
    assert db.remove("b") == 0
    assert db.list_objects() == [("a", "soda_can", "cola", 2), ("c", "soda_can", "cola", 1)]
    loaded = db.load()
    assert_same_views(loaded, ModelViews.from_records(a + c))
    assert loaded.view_ids.tolist() == [0, 1, 5]
    assert db.stats == {"accept": 40.0} and db.info()["created"] == created
    assert db.append(views("d", 1)) == [6]  # ids are never reused
    assert db.remove("a") + db.remove("c") + db.remove("d") == 4
    assert len(db.load()) == 0 and db.load().cloud_offsets.tolist() == [0]


def test_remove_missing_object_does_not_write(db_path: Path, views) -> None:
    db = ModelDB.create(db_path)
    db.append(views(n=1))
    digest = sha(db_path)
    assert db.remove("nothing") == 0
    assert sha(db_path) == digest


def test_remove_gives_space_back(db_path: Path, rng) -> None:
    db = ModelDB.create(db_path)
    db.append([make_view(rng, name="small", n_cloud=10)])
    small = db_path.stat().st_size
    db.append([make_view(rng, name="big", n_cloud=200_000, index=i) for i in range(2)])
    assert db_path.stat().st_size > small + 4_000_000
    db.remove("big")
    assert db_path.stat().st_size < small + 500_000


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(ops=st.lists(st.tuples(st.sampled_from(["append", "remove"]), st.sampled_from("abc"),
                              st.integers(1, 3)), min_size=1, max_size=6))
def test_append_remove_sequences_match_in_memory_model(tmp_path: Path, ops) -> None:
    path = tmp_path / f"prop-{abs(hash(tuple(ops)))}.h5"
    rng = np.random.default_rng(len(ops))
    db = ModelDB.create(path, overwrite=True)
    model: list[ViewRecord] = []
    for op, name, n in ops:
        if op == "append":
            batch = [make_view(rng, name=name, index=i, n_cloud=int(rng.integers(0, 5))) for i in range(n)]
            db.append(batch)
            model += batch
        else:
            assert db.remove(name) == sum(r.name == name for r in model)
            model = [r for r in model if r.name != name]
    assert_same_views(db.load(), ModelViews.from_records(model))
    path.unlink()


# -- stats -------------------------------------------------------------------------------------

def test_stats_round_trip(db_path: Path, views) -> None:
    db = ModelDB.create(db_path)
    stats = {"accept": 40.0, "reject": 200.0, "unknown": 63.9, "odd": 0.1 + 0.2,
             "lovo_mean": {"coke_can_1": 21.25, "milk": np.float64(1 / 3)}, "k": 5, "labels": ["a", "b"]}
    db.set_stats(stats)
    want = dict(stats, lovo_mean={"coke_can_1": 21.25, "milk": 1 / 3})
    assert ModelDB(db_path).stats == want
    db.append(views(n=1))
    assert db.load().stats == want
    db.set_stats({"accept": 1.0, "vfh_unknown": float("inf")})
    assert db.stats == {"accept": 1.0, "vfh_unknown": float("inf")}
    with pytest.raises(ValueError, match="JSON"):
        db.set_stats({"bad": object()})


# -- text export -------------------------------------------------------------------------------

def test_export_text_has_every_value_one_field_per_line(db_path: Path, rng, tmp_path: Path) -> None:
    record = make_view(rng, name="coke", descriptors={"vfh": 308, "hough_spectrum": 7})
    record.meta = {"note": "two\nlines", "angle": "30"}
    plain = make_view(rng, name="milk", descriptors={"vfh": 308}, pose=False, index=1)
    db = ModelDB.create(db_path)
    db.append([record, plain])
    db.set_stats({"accept": 40.0})
    stream = io.StringIO()
    db.export_text(stream)
    db.export_text(tmp_path / "dump.txt")
    text = stream.getvalue()
    assert (tmp_path / "dump.txt").read_text(encoding="utf-8") == text
    header, *blocks = text.split("\n\n")
    assert str(db_path) in header and '"accept": 40.0' in header and len(blocks) == 2
    fields = [dict(line.split(": ", 1) for line in b.splitlines()[1:]) for b in blocks]
    assert fields[0]["meta.note"] == "two\\nlines" and fields[0]["meta.angle"] == "30"
    assert fields[0]["source"] == record.source and int(fields[0]["n_points"]) == record.n_points
    for key in ("vfh", "hough_spectrum"):
        got = np.array(fields[0][f"{key} ({len(record.descriptors[key])})"].split(), dtype=np.float32)
        np.testing.assert_array_equal(got, record.descriptors[key])
    np.testing.assert_array_equal(np.array(fields[0]["pose"].split(), float).reshape(4, 4), record.pose)
    assert fields[1]["pose"] == "unknown" and fields[1]["hough_spectrum (7)"] == "absent"


# -- refusing bad files --------------------------------------------------------------------------

def _write_file(path: Path, kind: str) -> None:
    if kind == "text":
        path.write_text("name coke_can\nvfh 0.1 0.2\n")
    elif kind == "empty":
        path.write_bytes(b"")
    elif kind == "foreign-hdf5":
        with h5py.File(path, "w") as f:
            f["data"] = np.arange(10)
            f.attrs["format"] = "something-else"
    elif kind == "no-format-hdf5":
        with h5py.File(path, "w") as f:
            f.create_group("views")
    elif kind == "truncated":
        db = ModelDB.create(path)
        db.append([make_view(np.random.default_rng(1), n_cloud=5000)])
        data = path.read_bytes()
        path.write_bytes(data[: len(data) // 2])
    elif kind == "missing-group":
        ModelDB.create(path)
        with h5py.File(path, "r+") as f:
            del f["clouds"]
    elif kind == "ragged-counts":
        db = ModelDB.create(path)
        db.append([make_view(np.random.default_rng(1))])
        with h5py.File(path, "r+") as f:
            f["views/centroid"].resize(3, axis=0)
    elif kind == "bad-offsets":
        db = ModelDB.create(path)
        db.append([make_view(np.random.default_rng(1), n_cloud=5)])
        with h5py.File(path, "r+") as f:
            f["clouds/offsets"][1] = 7
    elif kind == "bad-schema":
        ModelDB.create(path)
        with h5py.File(path, "r+") as f:
            f.attrs["schema_version"] = "one"
    elif kind == "directory":
        path.mkdir()


@pytest.mark.parametrize("kind, match", [
    ("text", "not an HDF5 file"),
    ("empty", "not an HDF5 file"),
    ("foreign-hdf5", "not a kinrec model database"),
    ("no-format-hdf5", "not a kinrec model database"),
    ("truncated", "truncated or corrupt"),
    ("missing-group", "corrupt"),
    ("ragged-counts", "corrupt"),
    ("bad-offsets", "offsets"),
    ("bad-schema", "schema_version"),
    ("directory", "directory"),
])
def test_bad_files_are_refused_naming_the_file(tmp_path: Path, kind: str, match: str) -> None:
    path = tmp_path / "bad.h5"
    _write_file(path, kind)
    with pytest.raises(DatabaseError, match=match) as err:
        ModelDB(path).load()
    assert err.value.path == str(path)
    assert str(path) in str(err.value) and "\n" not in str(err.value)


def test_missing_file(tmp_path: Path) -> None:
    with pytest.raises(DatabaseError, match="no such model database"):
        ModelDB(tmp_path / "absent.h5")


def test_newer_schema_is_refused(db_path: Path, views) -> None:
    db = ModelDB.create(db_path)
    db.append(views(n=1))
    with h5py.File(db_path, "r+") as f:
        f.attrs["schema_version"] = np.int64(SCHEMA_VERSION + 1)
    with pytest.raises(DatabaseError, match=f"schema version {SCHEMA_VERSION + 1} is newer") as err:
        ModelDB(db_path)
    assert err.value.path == str(db_path)
    with pytest.raises(DatabaseError, match="newer"):
        db.append(views(n=1))  # nor written to


def test_corrupt_data_in_a_dataset_is_a_database_error(db_path: Path, views) -> None:
    db = ModelDB.create(db_path)
    db.append(views(n=2))
    with h5py.File(db_path, "r+") as f:
        f["views/meta"][0] = "{not json"
    for read in (db.load, lambda: db.views_of("coke_can_1")):  # checked on open (issue 14)
        with pytest.raises(DatabaseError, match="corrupt"):
            read()


# -- atomic writes -----------------------------------------------------------------------------

_KILL_WRITER = textwrap.dedent("""
    import sys
    import numpy as np
    from kinrec.db import ModelDB, ViewRecord

    rng = np.random.default_rng(0)
    n = 250_000
    vfh = {"vfh": np.zeros(308, np.float32)}
    batch = [ViewRecord(name=f"big_{i}", category="c", color="", descriptors=vfh,
                        cloud=rng.random((n, 3), dtype=np.float32),
                        cloud_normals=rng.random((n, 3), dtype=np.float32),
                        centroid=np.zeros(3), size=np.ones(3), n_points=n) for i in range(20)]
    print("appending", flush=True)
    ModelDB(sys.argv[1]).append(batch)
    print("done", flush=True)
""")


def test_killed_writer_leaves_previous_file_intact(db_path: Path, views) -> None:
    db = ModelDB.create(db_path)
    old = views("coke_can_1", 3)
    db.append(old)
    digest, size = sha(db_path), db_path.stat().st_size
    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    proc = subprocess.Popen([sys.executable, "-c", _KILL_WRITER, str(db_path)], stdout=subprocess.PIPE,
                            env=env, text=True)
    try:
        assert proc.stdout.readline().strip() == "appending"
        tmp = db_path.with_name(f"{db_path.name}.tmp-{proc.pid}")
        deadline = time.monotonic() + 60
        # Kill once the copy is being modified: the temp file has grown past the original.
        while not (tmp.exists() and tmp.stat().st_size > size + 2**20):
            assert proc.poll() is None, "writer finished before it could be killed"
            assert time.monotonic() < deadline, "writer never started writing"
            time.sleep(0.002)
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        proc.stdout.close()
    assert proc.returncode == -signal.SIGKILL
    assert tmp.exists(), "killed after the rename: not a mid-write kill"
    assert sha(db_path) == digest
    reopened = ModelDB(db_path)
    assert_same_views(reopened.load(), ModelViews.from_records(old))
    assert sorted(p.name for p in db_path.parent.glob("*.h5")) == [db_path.name]  # temp is not a *.h5
    # The next write removes the dead writer's temp file.
    reopened.append(views("pringles", 1))
    assert not tmp.exists()
    assert list(db_path.parent.iterdir()) == [db_path]
    assert [o[0] for o in reopened.list_objects()] == ["coke_can_1", "pringles"]


def test_stale_temp_of_live_process_is_kept(db_path: Path, views) -> None:
    db = ModelDB.create(db_path)
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True,
                          text=True, check=True)
    stale = db_path.with_name(f"{db_path.name}.tmp-{int(dead.stdout)}")
    live = db_path.with_name(f"{db_path.name}.tmp-{os.getppid()}")
    other = db_path.with_name("other.h5.tmp-1")
    for p in (stale, live, other):
        p.write_bytes(b"partial")
    db.append(views(n=1))
    assert not stale.exists()
    assert live.exists() and other.exists()  # a live writer's file, another database's file
    assert ModelDB(db_path).info()["n_views"] == 1


def test_write_through_symlink_keeps_the_link(tmp_path: Path, views) -> None:
    real = tmp_path / "store" / "real.h5"
    ModelDB.create(real)
    link = tmp_path / "link.h5"
    link.symlink_to(real)
    ModelDB(link).append(views(n=2))
    assert link.is_symlink() and ModelDB(real).info()["n_views"] == 2
    assert sorted(p.name for p in tmp_path.rglob("*") if p.is_file() and not p.is_symlink()) == ["real.h5"]


def test_write_keeps_file_mode(db_path: Path, views) -> None:
    ModelDB.create(db_path)
    db_path.chmod(0o640)
    ModelDB(db_path).append(views(n=1))
    assert db_path.stat().st_mode & 0o777 == 0o640


# A writer that says when it holds the lock ("locked") and, told to, waits for a line on stdin
# before writing; and says when it finds the lock taken ("blocked", once).
_WRITER = textwrap.dedent("""
    import sys
    import numpy as np
    from kinrec.db import ModelDB, ViewRecord, lock, store

    path, who, hold = sys.argv[1], sys.argv[2], sys.argv[3] == "hold"
    append_into = store.ModelDB._append_into
    def announced(self, f, records):
        print("locked", flush=True)
        if hold:
            sys.stdin.readline()
        return append_into(self, f, records)
    store.ModelDB._append_into = announced
    wait_busy, said = lock._wait_busy, []
    def busy(path):
        if not said:
            print("blocked", flush=True)
            said.append(path)
        wait_busy(path)
    lock._wait_busy = busy
    rng = np.random.default_rng(len(who))
    ModelDB(path).append([ViewRecord(name=who, category="c", color="",
                                     descriptors={"vfh": rng.random(308, dtype=np.float32)},
                                     cloud=rng.random((2_000, 3), dtype=np.float32),
                                     centroid=np.zeros(3), size=np.ones(3), n_points=2_000)])
    print("done", flush=True)
""")


def test_second_writer_waits_for_the_first_and_both_land(db_path: Path, views) -> None:
    """Writer B starts while A provably holds the lock (A said so and waits for us), B says it is
    blocked, only then A goes on: both views land, A's first (without the lock B's rename, made
    from the file before A's, would drop A's view)."""
    ModelDB.create(db_path).append(views("seed", 1))
    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))

    def writer(who: str, hold: str) -> subprocess.Popen:
        return subprocess.Popen([sys.executable, "-c", _WRITER, str(db_path), who, hold], env=env,
                                stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                text=True)

    a = writer("a", "hold")
    b = None
    try:
        assert a.stdout.readline().strip() == "locked", a.stderr.read()
        b = writer("b", "go")
        assert b.stdout.readline().strip() == "blocked", b.stderr.read()  # A holds it, B waits
        a.stdin.write("go\n")
        a.stdin.flush()
        assert a.stdout.readline().strip() == "done", a.stderr.read()
        assert b.stdout.read().split() == ["locked", "done"]  # B took the lock after A let it go
        for proc in (a, b):
            assert proc.wait(timeout=60) == 0, proc.stderr.read()
    finally:
        for proc in (a, b):
            if proc is not None and proc.poll() is None:
                proc.kill()
                proc.wait()
            if proc is not None:
                for stream in (proc.stdin, proc.stdout, proc.stderr):
                    stream.close()
    assert ModelDB(db_path).load().names.tolist() == ["seed", "a", "b"]
    assert list(db_path.parent.iterdir()) == [db_path]  # the lock file goes with the last write


def test_writer_waits_for_the_lock_then_gives_up(db_path: Path, views, monkeypatch) -> None:
    import fcntl

    db = ModelDB.create(db_path)
    lock = db_path.with_name(f".{db_path.name}.lock")
    fd = os.open(lock, os.O_RDWR | os.O_CREAT)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX)  # another writer holds it
        monkeypatch.setattr(lock_module, "LOCK_WAIT", 0.2)
        t0 = time.monotonic()
        with pytest.raises(DatabaseError, match="another process has been writing it"):
            db.append(views("late", 1))
        assert time.monotonic() - t0 >= 0.2
    finally:
        os.close(fd)
    db.append(views("late", 1))  # released: the write goes through
    assert [o[0] for o in db.list_objects()] == ["late"]
