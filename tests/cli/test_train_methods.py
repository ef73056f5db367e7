"""`kinrec train --methods`: a database for some methods only, through the CLI entry point, in one
process or several (``--jobs``), and the one-line error (exit 2) of recognising with another method."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from kinrec.cli.main import main
from kinrec.db import ModelDB
from kinrec.recognize.registry import method_descriptors

SCENE = "milk_cartoon_all_small_clorox.pcd"


def _train(samples_dir: Path, db: Path, *extra: str) -> int:
    return main(["train", str(samples_dir / "train"), "--db", str(db), "--json", *extra])


def test_train_for_two_methods_then_recognise_with_a_third_says_what_to_retrain(
        tmp_path: Path, samples_dir: Path, capsys) -> None:
    db = tmp_path / "two.h5"
    assert _train(samples_dir, db, "--methods", "fpfh-hue,vfh") == 0
    summary = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert summary["methods"] == ["vfh", "fpfh-hue"]
    assert set(ModelDB(db).load().descriptors) == set(method_descriptors(("vfh", "fpfh-hue")))

    assert main(["recognize", str(samples_dir / SCENE), "--db", str(db), "--method", "fpfh-hue", "--json"]) == 0
    capsys.readouterr()
    rc = main(["recognize", str(samples_dir / SCENE), "--db", str(db), "--method", "orb"])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1, err
    assert "no orb descriptors" in err[0] and "--methods vfh,fpfh-hue,orb" in err[0] and str(db) in err[0]


def test_an_unknown_method_name_is_one_line_exit_2(tmp_path: Path, samples_dir: Path, capsys) -> None:
    rc = _train(samples_dir, tmp_path / "x.h5", "--methods", "vfh,nope")
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and "unknown method 'nope'" in err[0]
    assert not (tmp_path / "x.h5").exists()


def test_methods_with_worker_processes_train_the_same_database(tmp_path: Path, samples_dir: Path) -> None:
    """The per-view work is picklable with --methods: workers store what this process would."""
    methods = ("vfh", "hough", "sift", "orb")
    assert _train(samples_dir, tmp_path / "one.h5", "--methods", ",".join(methods), "--jobs", "1") == 0
    assert _train(samples_dir, tmp_path / "two.h5", "--methods", ",".join(methods), "--jobs", "2") == 0
    one, two = ModelDB(tmp_path / "one.h5").load(), ModelDB(tmp_path / "two.h5").load()
    assert sorted(one.descriptors) == sorted(two.descriptors) == sorted(method_descriptors(methods))
    for key in one.descriptors:
        np.testing.assert_array_equal(one.descriptors[key], two.descriptors[key], err_msg=key)
    np.testing.assert_array_equal(one.names, two.names)
    assert one.stats == two.stats


def test_a_method_table_that_reads_keypoints_trains_recognises_and_appends_with_them(
        tmp_path: Path, samples_dir: Path, capsys) -> None:
    """``[color_hist] keypoints = "orb"``: train --methods color-hist stores the ORB keypoints, recognize
    loads them (it said "the database has no orb keypoints", exit 2, because it loaded only the
    method's default descriptors), and an append gives the new views the keys the old ones have."""
    from kinrec.recognize import make_recognizer
    from kinrec.recognize.color_hist import ColorHistConfig

    config = tmp_path / "kp.toml"
    config.write_text('[color_hist]\nkeypoints = "orb"\n')
    db = tmp_path / "ch.h5"
    assert _train(samples_dir, db, "--methods", "color-hist", "--config", str(config)) == 0
    models = ModelDB(db).load()
    assert set(models.descriptors) == {"hs_hist", "orb"}
    capsys.readouterr()

    rc = main(["recognize", str(samples_dir / SCENE), "--db", str(db), "--method", "color-hist",
               "--config", str(config), "--json"])
    out = capsys.readouterr()
    assert rc == 0 and "error" not in out.err, out.err
    got = [json.loads(line) for line in out.out.splitlines()]
    from kinrec.io import load_frame

    want = make_recognizer("color-hist", models, ColorHistConfig(keypoints="orb")).recognize(
        load_frame(samples_dir / SCENE))
    assert [d["name"] for d in got] == [d.name for d in want.detections]
    np.testing.assert_allclose([d["distance"] for d in got], [d.distance for d in want.detections])

    # appended without the config: the new views still get their ORB keypoints
    assert main(["train", str(samples_dir / "train" / "milk"), "--db", str(db), "--append", "--methods",
                 "color-hist", "--json"]) == 0
    grown = ModelDB(db).load()
    assert len(grown.names) == len(models.names) + 1
    assert set(grown.descriptors) == {"hs_hist", "orb"} and np.abs(grown.descriptors["orb"][-1]).sum() > 0
