"""`kinrec describe` through the CLI entry point, against PCL's reference numbers."""

from __future__ import annotations

import json

import numpy as np
import pytest

from kinrec.cli.main import main

VIEW = "000.580.67/1258250240333_cluster_0_nxyz.pcd"


@pytest.fixture(scope="module")
def reference(reference_dir):
    line = (reference_dir / "vfh_views" / "000.580.67.jsonl").read_text().splitlines()[0]
    rec = json.loads(line)
    assert rec["file"] == VIEW.split("/")[1]
    return rec


def _json_lines(capsys) -> list[dict]:
    return [json.loads(line) for line in capsys.readouterr().out.splitlines() if line.strip()]


@pytest.mark.parametrize("descriptor,field", [("vfh", "vfh_paper"), ("vfh-pcl", "vfh"), ("crh", "crh")])
def test_describe_json_matches_pcl_with_file_normals(data_dir, reference, capsys, descriptor, field):
    path = data_dir / "vfh_views" / VIEW
    assert main(["describe", str(path), "--descriptor", descriptor, "--normals", "file", "--json"]) == 0
    (rec,) = _json_lines(capsys)
    assert rec["file"] == str(path) and rec["descriptor"] == descriptor
    assert rec["n_points"] == reference["n_points"]
    ref = np.asarray(reference["file_normals"][field])
    np.testing.assert_allclose(rec["values"], ref, atol=1e-3 if field != "crh" else 1e-5)


def test_describe_estimated_normals_and_several_views(data_dir, reference, capsys):
    path = data_dir / "vfh_views" / VIEW
    bunny = data_dir / "pcl_samples" / "bun0.pcd"
    assert main(["describe", str(path), str(bunny), "-d", "vfh-pcl", "--normals", "estimate",
                 "--radius", "0.015", "--json"]) == 0
    recs = _json_lines(capsys)
    assert [r["file"] for r in recs] == [str(path), str(bunny)]
    ref = np.asarray(reference["estimated_normals"]["vfh"])
    # our normals are not PCL's bit for bit: most bins agree closely, the histogram mass nearly all
    assert np.abs(np.asarray(recs[0]["values"]) - ref).sum() < 0.1 * ref.sum()


def test_describe_colour_descriptors(samples_dir, capsys):
    milk = samples_dir / "train" / "milk" / "milk_color.pcd"
    assert main(["describe", str(milk), "-d", "fpfh-hue", "--json"]) == 0
    (rec,) = _json_lines(capsys)
    assert len(rec["values"]) == 255 and sum(rec["values"][135:]) == pytest.approx(100, abs=1e-3)
    assert main(["describe", str(milk), "-d", "hs-hist", "--json"]) == 0
    (rec,) = _json_lines(capsys)
    assert len(rec["values"]) == 960 and sum(rec["values"]) == pytest.approx(1.0, abs=1e-4)


def test_describe_table_on_a_sample(samples_dir, capsys):
    view = samples_dir / "train" / "vfh_100.919.00" / "1258146320333_cluster_0.pcd"
    assert main(["describe", str(view), "-d", "crh", "--json"]) == 0
    (rec,) = _json_lines(capsys)
    assert len(rec["values"]) == 90 and rec["normals"] == "r=0.015"  # the sample has no normals
    assert main(["describe", str(view), "-d", "crh"]) == 0
    out = capsys.readouterr().out
    assert "crh" in out and str(rec["n_points"]) in out and "r=0.015" in out


def test_describe_table(data_dir, capsys):
    path = data_dir / "vfh_views" / VIEW
    assert main(["describe", str(path), "-d", "crh"]) == 0
    out = capsys.readouterr().out
    assert "crh" in out and "3484" in out and "90" in out


def test_describe_errors(samples_dir, tmp_path, capsys):
    bunny = samples_dir / "bun0.pcd"
    assert main(["describe", str(tmp_path / "missing.pcd")]) == 2
    assert "missing.pcd" in capsys.readouterr().err
    assert main(["describe", str(bunny), "-d", "hs-hist"]) == 2  # bun0 has no colour
    err = capsys.readouterr().err
    assert err.startswith("kinrec: error:") and "colour" in err
    assert main(["describe", str(samples_dir / "train" / "milk" / "milk_color.pcd"), "--normals", "file"]) == 2
    assert "normal" in capsys.readouterr().err
    assert main(["describe", str(bunny), "-d", "sift"]) == 2
    assert main(["describe", str(bunny), "--radius", "-1"]) == 2
    bad = tmp_path / "bad.pcd"
    bad.write_text("not a pcd\n")
    assert main(["describe", str(bad)]) == 2
    assert "bad.pcd" in capsys.readouterr().err
