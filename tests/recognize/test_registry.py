"""The pipeline registry: names, lookup errors, config loading from each method's TOML table,
calibration through ``Method.calibrate``."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from kinrec.errors import InputError
from kinrec.recognize import (
    FpfhHueConfig,
    Method,
    VerificationConfig,
    VfhConfig,
    get_method,
    load_method_configs,
    make_recognizer,
    method_names,
    register,
    unregister,
)
from kinrec.recognize.calibration import names_and_descriptors
from kinrec.recognize.registry import calibrate_all


def test_built_in_methods_default_first() -> None:
    assert method_names()[:2] == ("vfh", "fpfh-hue")
    vfh = get_method("vfh")
    assert vfh.config is VfhConfig and vfh.table == "vfh" and {"vfh", "crh"} <= set(vfh.descriptors)
    with pytest.raises(InputError, match="unknown method 'no-such'; choose one of vfh, fpfh-hue, "):
        get_method("no-such")


def test_verification_sits_inside_the_vfh_config(tmp_path: Path) -> None:
    assert VfhConfig().verification == VerificationConfig()
    assert not hasattr(VerificationConfig(), "inlier_distance")  # defined once, in VfhConfig
    toml = tmp_path / "c.toml"
    toml.write_text("[vfh]\nk = 7\ninlier_distance = 0.008\n[vfh.verification]\noutlier_weight = 1.5\n"
                    "[fpfh_hue]\nunknown_distance = 60\n[describe]\nnormal_radius = 0.02\n[segment]\nz_max = 1.2\n")
    vfh = load_method_configs("vfh", toml, {"describe_binning": "pcl"}, {"k": 9})
    assert vfh.pipeline.k == 9 and vfh.pipeline.inlier_distance == 0.008  # the override wins over TOML
    assert vfh.pipeline.verification == VerificationConfig(outlier_weight=1.5)
    assert vfh.describe.binning == "pcl" and vfh.describe.normal_radius == 0.02  # the database's binning
    assert vfh.segment is not None and vfh.segment.z_max == 1.2
    fh = load_method_configs("fpfh-hue", toml)
    assert fh.pipeline == FpfhHueConfig(unknown_distance=60.0) and fh.method.name == "fpfh-hue"
    assert load_method_configs("vfh").segment is None
    toml.write_text("[vfh.verification]\nlambda = 2\n")
    with pytest.raises(InputError, match="lambda"):
        load_method_configs("vfh", toml)


def test_calibration_runs_each_method_whose_descriptors_exist() -> None:
    rng = np.random.default_rng(0)
    names = np.repeat(["a", "b", "c"], 4)
    fh = rng.random((12, 255)).astype(np.float32) * 10
    stats = calibrate_all(names_and_descriptors({"fpfh_hue": fh}, names))
    assert "fpfh_hue_unknown" in stats and not any(k.startswith("vfh") for k in stats)
    assert stats == get_method("fpfh-hue").calibrate(names_and_descriptors({"fpfh_hue": fh}, names))


class _Echo:
    """A pipeline that keeps its config and names nothing."""

    def __init__(self, models, config, describe) -> None:
        self.config = config

    def recognize(self, objects, scene):
        return []


def test_register_a_method_and_check_its_needs(samples_dir: Path) -> None:
    from kinrec.recognize.training import build_models, describe_jobs, jobs_from_folders

    jobs, _ = jobs_from_folders(samples_dir / "train")
    models = build_models(describe_jobs(jobs[:3]).records)
    register(Method(name="echo", pipeline=_Echo, config=VfhConfig, table="echo", descriptors=("not_stored",),
                    calibrate=None, summary="test"))
    try:
        assert "echo" in method_names()
        with pytest.raises(InputError, match="no not_stored descriptors"):
            make_recognizer("echo", models)
        register(Method(name="echo", pipeline=_Echo, config=VfhConfig, table="echo", descriptors=(),
                        calibrate=None, summary="test"))
        rec = make_recognizer("echo", models, VfhConfig(k=2))
        assert rec.pipeline.config == VfhConfig(k=2)
        with pytest.raises(TypeError, match="VfhConfig"):
            make_recognizer("echo", models, FpfhHueConfig())
    finally:
        unregister("echo")
    assert "echo" not in method_names()


def test_a_config_option_adds_the_descriptors_it_reads(samples_dir: Path) -> None:
    """color-hist's ``keypoints`` option reads the views' keypoints: train, recognize and evaluate's
    folds ask ``Method.needs`` for them, so they are stored and loaded (they were not)."""
    from kinrec.evaluate.runner import EvalOptions, describe_training_view
    from kinrec.io import load_frame
    from kinrec.recognize.color_hist import ColorHistConfig
    from kinrec.recognize.registry import method_descriptors

    method = get_method("color-hist")
    assert method.needs() == method.needs(ColorHistConfig()) == ("hs_hist",)
    assert method.needs(ColorHistConfig(keypoints="orb")) == ("hs_hist", "orb")
    assert method_descriptors(("color-hist",), {"color-hist": ColorHistConfig(keypoints="sift")}) == ("hs_hist", "sift")
    assert method_descriptors(("color-hist",)) == ("hs_hist",)
    assert get_method("vfh").needs(VfhConfig()) == get_method("vfh").descriptors  # no option adds any

    frame = load_frame(samples_dir / "train" / "milk" / "milk_color.pcd")
    for config, keys in ((None, {"hs_hist"}), (ColorHistConfig(keypoints="orb"), {"hs_hist", "orb"})):
        rec = describe_training_view(frame, name="milk", category="milk", color="", source="milk", table=None,
                                     options=EvalOptions(method="color-hist", config=config))
        assert set(rec.descriptors) == keys
